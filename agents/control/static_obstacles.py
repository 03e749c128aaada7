"""Static obstacles as the safety filter sees them: the workspace boundary, blocked regions
and the task's forbidden (trap) regions, each as its nearest point to the robot (pure).

The filter keeps a centre distance from each: ``footprint / 2`` from the boundary and from
blocked regions (the base never touches a wall or a static obstacle, as the navigation MPC's
box constraint does, Eq. 4.4), and ``trap_clearance`` from a trap region (its centre never
enters it, so an avoidance manoeuvre never violates the task). The nearest point of a convex
set (half-plane, box) moves as the robot moves, but the distance to a convex set is convex,
so the filter's barrier argument still holds (`agents.control.safety_filter`).
"""

from __future__ import annotations

from collections.abc import Iterable

from agents.control.safety_filter import Body
from protocol.workspace import Box, Workspace

__all__ = ["TRAP_CLEARANCE", "boundary_bodies", "box_body", "static_bodies"]

TRAP_CLEARANCE = 0.05
"""[m] how far the robot's centre stays outside a trap region."""


def box_body(box: Box, x: float, y: float, clearance: float, ident: str) -> Body | None:
    """The nearest point of ``box`` to ``(x, y)`` as a static body; None when the point is
    inside the box (nothing to keep away from: already in)."""
    xmin, ymin, xmax, ymax = box
    nx, ny = min(max(x, xmin), xmax), min(max(y, ymin), ymax)
    if nx == x and ny == y:
        return None
    return Body(nx, ny, 0.0, (0.0, 0.0), 0.0, False, ident, clearance)


def boundary_bodies(workspace: Workspace, x: float, y: float, clearance: float) -> list[Body]:
    """The workspace's four edges, as the nearest point of each outside half-plane."""
    xmin, ymin, xmax, ymax = workspace.bounds
    points = (
        (xmin, y, "wall:xmin"),
        (xmax, y, "wall:xmax"),
        (x, ymin, "wall:ymin"),
        (x, ymax, "wall:ymax"),
    )
    return [Body(px, py, 0.0, (0.0, 0.0), 0.0, False, ident, clearance) for px, py, ident in points]


def static_bodies(
    workspace: Workspace,
    x: float,
    y: float,
    reach: float,
    footprint: float,
    traps: Iterable[str] = (),
    trap_clearance: float = TRAP_CLEARANCE,
) -> tuple[list[Body], list[Body]]:
    """``(hard, soft)`` static bodies within ``reach`` [m] of the robot at ``(x, y)``:
    hard = boundary and blocked regions (physical), soft = trap regions (the task: given up
    before a collision, `agents.core`)."""
    half = 0.5 * footprint
    hard = [b for b in boundary_bodies(workspace, x, y, half) if _near(b, x, y, reach)]
    for name in workspace.blocked:
        b = box_body(workspace.box(name), x, y, half, f"blocked:{name}")
        if b is not None and _near(b, x, y, reach):
            hard.append(b)
    soft = []
    for name in traps:
        b = box_body(workspace.box(name), x, y, trap_clearance, f"trap:{name}")
        if b is not None and _near(b, x, y, reach):
            soft.append(b)
    return hard, soft


def _near(b: Body, x: float, y: float, reach: float) -> bool:
    return (b.x - x) ** 2 + (b.y - y) ** 2 <= reach * reach
