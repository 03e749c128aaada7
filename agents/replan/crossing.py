"""Giving way in place to a body that crosses the robot's way (an intersection's rule): hold
while driving on would come closer than a clearance to a body moving across, and holding
would not; drive on once driving on is clear. A sidestep there costs the distance out and
back and often lands in the crossing body's own way (the four-way crossing: the lowest-
priority robot danced between two cells of the junction for 11 s while a train of two robots
passed); holding costs only the time the crossing body takes to pass.

Pure: positions and velocities in the world frame [m, m/s], bodies predicted at constant
velocity over a horizon [s], closest approach in closed form.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

__all__ = ["PASSING_SPEED", "CrossingBody", "closest_approach", "crossing_verdict"]

PASSING_SPEED = 0.1
"""[m/s] a body in our way slower than this will not pass: waiting for it is waiting for
nothing (the speed at which a person counts as walking, `coordination.EVADE_SPEED`)."""


@dataclass(frozen=True, slots=True)
class CrossingBody:
    """A body as the rule sees it: position [m] and velocity [m/s], world frame."""

    x: float
    y: float
    vx: float
    vy: float


def closest_approach(rx: float, ry: float, wx: float, wy: float, horizon: float) -> float:
    """[m] the least distance over ``[0, horizon]`` s between two bodies ``(rx, ry)`` [m]
    apart (one minus the other) whose relative velocity is ``(wx, wy)`` [m/s]."""
    ww = wx * wx + wy * wy
    s = 0.0 if ww < 1e-12 else min(max(-(rx * wx + ry * wy) / ww, 0.0), horizon)
    return math.hypot(rx + wx * s, ry + wy * s)


def crossing_verdict(
    x: float,
    y: float,
    vx: float,
    vy: float,
    bodies: Iterable[CrossingBody],
    clearance: float,
    horizon: float,
) -> str:
    """``"hold"``, ``"go"`` or ``"neither"`` for a robot at ``(x, y)`` [m] that would drive
    on at ``(vx, vy)`` [m/s] among ``bodies`` it must keep ``clearance`` [m] from:

    * ``"go"``: driving on keeps the clearance to every body over ``horizon`` [s];
    * ``"hold"``: driving on does not, standing still does (every body that driving on
      comes too close to moves, so it will pass);
    * ``"neither"``: standing still is not safe either (a body comes at the robot), or the
      way is blocked by a body that stands: a detour, not a wait.
    """
    go = True
    for b in bodies:
        rx, ry = x - b.x, y - b.y
        if closest_approach(rx, ry, -b.vx, -b.vy, horizon) < clearance:
            return "neither"  # it comes at us: holding does not keep the clearance
        if closest_approach(rx, ry, vx - b.vx, vy - b.vy, horizon) < clearance:
            if math.hypot(b.vx, b.vy) < PASSING_SPEED:
                return "neither"  # it stands in our way: it will not pass
            go = False
    return "go" if go else "hold"
