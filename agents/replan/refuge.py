"""Refuges: where a robot gives way in a deadlock, and which of two robots should (issue 14).

A refuge is a region out of the blocker's way, reached region by region without heading
toward the blocker: in another row than the robot's when the blocker is mostly along x of
it, in another column when it is mostly along y (a side bay off a corridor, the next lane of
an open floor), free of other bodies. `refuge_route` finds the shortest such route within
`REFUGE_DEPTH` regions by breadth-first search. The search threads a state through the
regions it walks (``step``): the robot's own search passes its task belief, so that every
region on the way stays live for its task; a search on the other robot's behalf passes
none (its task is not known to us), which is geometry alone.

`who_yields` decides a deadlock between two robots so that both, deciding alone from what
each of them senses, agree: the one with the shorter geometric refuge route gives way
(the other is cornered, or further from any side region; measured from the centres of the
two robots' regions, so where in its region a robot stands does not decide), a tie goes by
priority (then id, `agents.replan.deadlock.yields`); a person never yields. The chosen one
may still find its own route not live for its task; it then holds, and the deadlock's
escalation (the next detection with the same body) makes the other give way.

Pure: region names of `protocol.workspace.Workspace`, positions [m] in the world frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from typing import Any

from agents.replan.deadlock import yields
from protocol.workspace import Workspace

__all__ = ["REFUGE_DEPTH", "REFUGE_TOWARD", "refuge_route", "who_yields"]

REFUGE_DEPTH = 4
"""regions searched around the robot for a refuge."""
REFUGE_TOWARD = 0.3
"""[m] regions on the way to a refuge are at most this much closer to the blocker."""

Step = Callable[[Any, str], Any]
"""``step(state, region)``: the state after entering ``region``, or None where the robot may
not go (e.g. a region that makes its task unsatisfiable)."""


def refuge_route(
    ws: Workspace,
    xy: tuple[float, float],
    blocker_xy: tuple[float, float],
    taken: Collection[str] = (),
    state: Any = None,
    step: Step | None = None,
    depth: int = REFUGE_DEPTH,
    avoid: Collection[str] = (),
    from_centre: bool = False,
) -> list[str]:
    """The shortest route of regions from the robot at ``xy`` to a refuge from a blocker at
    ``blocker_xy`` (module docstring), through none of the ``taken`` regions and ending in
    none of the ``avoid`` ones (the blocker's way ahead: passing through it to reach a bay
    is fine, stopping in it is not); empty when there is none within ``depth`` regions.
    ``step`` threads ``state`` through the route. ``from_centre``: how much closer to the
    blocker a region is, is measured from the centre of the robot's region rather than from
    the robot itself (`who_yields`)."""
    here = ws.region_at(*xy)
    if here is None:
        return []
    ux, uy = blocker_xy[0] - xy[0], blocker_xy[1] - xy[1]
    gap = math.hypot(ux, uy) or 1.0
    ux, uy = ux / gap, uy / gap
    along_x = abs(ux) >= abs(uy)  # the blocker is along x of us: the refuge is in another row
    row, col = ws.cell_of(here)
    ox, oy = ws.center(here) if from_centre else xy
    frontier: list[tuple[str, Any, list[str]]] = [(here, state, [])]
    seen = {here}
    for _ in range(depth):
        nxt = []
        for region, st, route in frontier:
            for nb in ws.neighbours(region):
                if nb in seen or nb in taken:
                    continue
                seen.add(nb)
                cx, cy = ws.center(nb)
                if (cx - ox) * ux + (cy - oy) * uy > REFUGE_TOWARD:
                    continue  # that way lies the blocker
                after = st if step is None else step(st, nb)
                if step is not None and after is None:
                    continue
                r, c = ws.cell_of(nb)
                if ((r != row) if along_x else (c != col)) and nb not in avoid:
                    return [*route, nb]
                nxt.append((nb, after, [*route, nb]))
        frontier = nxt
    return []


def who_yields(
    ws: Workspace,
    me: tuple[str, int, tuple[float, float]],
    other: tuple[str, int | None, tuple[float, float]],
    taken: Collection[str] = (),
) -> bool:
    """Whether the robot ``me = (id, priority, xy)`` gives way to ``other = (id, priority or
    None for a person, xy)`` in a deadlock (module docstring): the shorter geometric refuge
    route yields (no route counts as infinitely long), a tie goes by `yields`. ``taken``:
    regions of the bodies other than these two."""
    my_id, my_priority, my_xy = me
    other_id, other_priority, other_xy = other
    if other_priority is None:
        return True  # people never yield
    # Measured from the centres of their regions: which of the two has a side region next to
    # its own, not how far through its region each has come (a robot 0.39 m short of its
    # cell's centre, coming at the other, finds the region beside it 0.39 m "toward" the
    # other and passes for cornered: the crossing's top-priority robot gave way to one for
    # 12.5 s).
    mine = len(refuge_route(ws, my_xy, other_xy, taken, from_centre=True)) or math.inf
    theirs = len(refuge_route(ws, other_xy, my_xy, taken, from_centre=True)) or math.inf
    if mine != theirs:
        return mine < theirs
    return yields(my_priority, my_id, other_priority, other_id)
