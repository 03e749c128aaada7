"""Regions held by a standing body, blocked for a while so that the task is served elsewhere
(issue 14, live coordination; beyond the thesis, whose people never stood still).

A body that stands in a region the robot's plan needs next keeps the robot waiting, though
the task may leave the order free (``[]<> a && []<> b``: serve ``b``, come back for ``a``),
and a robot parked in a cell of another's route blocks it although a way around exists.
`Occupancy` watches the regions of the plan's next steps (``wanted``). A sensed body that
stands (speed at most `STAND_SPEED`, or untracked: its last known position) in one of them
for `STAND_TIME` (sightings of it standing in the same region add up across gaps of up to
`MEMORY` s) makes that region *held*; the caller then re-plans to serve its task
around it first (`agents.planning.planner.RobotPlanner.plan_around`: the other goals of a
task that leaves their order free, a way around on a route). A held region is freed again
(`OccupancyUpdate.unblock`) when it is seen free (its centre within the robot's view and no
sensed body in it) or after `RECHECK` s without seeing it held (the robot may then go and
look again).

Pure: positions in the world frame [m], times [s] of the agent's clock.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

from protocol.workspace import Workspace

__all__ = [
    "MEMORY",
    "RECHECK",
    "STAND_SPEED",
    "STAND_TIME",
    "Occupancy",
    "OccupancyUpdate",
    "Sensed",
]

STAND_SPEED = 0.05
"""[m/s] a body no faster than this stands."""
STAND_TIME = 1.0
"""[s] how long a body must stand in a wanted region before the region counts as held."""
RECHECK = 10.0
"""[s] a block not confirmed (seen held) for this long is lifted, to look again."""
MEMORY = 30.0
"""[s] how long a body seen standing is remembered standing where it was, out of sight."""


class Sensed(Protocol):
    """A sensed body: id, world position [m], velocity estimate [m/s], whether tracked."""

    @property
    def id(self) -> str: ...

    @property
    def x(self) -> float: ...

    @property
    def y(self) -> float: ...

    @property
    def vx(self) -> float: ...

    @property
    def vy(self) -> float: ...

    @property
    def tracked(self) -> bool: ...


@dataclass(frozen=True, slots=True)
class OccupancyUpdate:
    """What changed this tick: regions now held (by ``holders``, body ids in the same
    order) and regions freed."""

    block: tuple[str, ...] = ()
    holders: tuple[str, ...] = ()
    unblock: tuple[str, ...] = ()

    @property
    def changed(self) -> bool:
        return bool(self.block or self.unblock)


class Occupancy:
    """Which wanted regions standing bodies hold, for one robot (module docstring).
    ``view`` [m]: a region whose centre is this close is seen (a body in it would be
    sensed)."""

    def __init__(self, workspace: Workspace, view: float) -> None:
        self.ws = workspace
        self.view = float(view)
        self.blocked: dict[str, float] = {}
        """region -> when it was last seen held [s]"""
        self._standing: dict[str, tuple[str, float, float]] = {}
        """body -> (region it stands in, since [s], last seen [s])"""
        self.judging: dict[str, str] = {}
        """body -> the wanted region it stands in (seen, or out of sight for up to `MEMORY`),
        not held yet: whether it holds the region is being judged"""

    def update(
        self,
        t: float,
        own_xy: tuple[float, float],
        sensed: Iterable[Sensed],
        wanted: Iterable[str],
    ) -> OccupancyUpdate:
        """One tick at clock time ``t`` [s] with the robot at ``own_xy`` [m], the bodies it
        senses and the regions its plan needs next (its own region is never blocked)."""
        ox, oy = own_xy
        own = self.ws.region_at(ox, oy)
        held: dict[str, str] = {}  # region -> a body standing there long enough
        # Out of sight, a body keeps its record for `MEMORY` s: a robot that backs away from
        # a person standing in its goal and comes back (after a `RECHECK`, say) finds it
        # standing there still at one look.
        standing = {b: rec for b, rec in self._standing.items() if t - rec[2] <= MEMORY}
        present: set[str] = set()
        for body in sensed:
            region = self.ws.region_at(body.x, body.y)
            if region is None:
                continue
            present.add(region)
            still = not body.tracked or math.hypot(body.vx, body.vy) <= STAND_SPEED
            if not still:
                standing.pop(body.id, None)
                continue
            prev = standing.get(body.id)
            since = prev[1] if prev is not None and prev[0] == region else t
            standing[body.id] = (region, since, t)
            if t - since >= STAND_TIME:
                held.setdefault(region, body.id)
        self._standing = standing
        unblock = []
        for region, seen in list(self.blocked.items()):
            if region in held:
                self.blocked[region] = t
                continue
            cx, cy = self.ws.center(region)
            visible = math.hypot(cx - ox, cy - oy) <= self.view
            if (visible and region not in present) or t - seen >= RECHECK:
                del self.blocked[region]
                unblock.append(region)
        block, holders = [], []
        wanted = [r for r in dict.fromkeys(wanted) if r != own]
        for region in wanted:
            if region in held and region not in self.blocked:
                self.blocked[region] = t
                block.append(region)
                holders.append(held[region])
        self.judging = {
            body: region
            for body, (region, _, _) in standing.items()
            if region in wanted and region not in self.blocked
        }
        return OccupancyUpdate(tuple(block), tuple(holders), tuple(unblock))
