"""People moving in the workspace: scripted paths and random walks (pure, seeded).

A scripted path is piecewise linear in time through ``(x, y, t)`` waypoints: the person stands
at the first point before its time and at the last point after it. A random walker heads for
random points of the free workspace at its speed, picks a new one on arrival or after an
exponentially distributed time (mean ``turn_interval``), and behaves like a person who does
not want to be run over: it does not step closer to a robot inside its personal space (it
slides around it or turns away). Scripted paths are followed blindly: tests use them to make
people cross in front of robots on purpose.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from protocol.scenario import HumanSpec, Workspace

__all__ = ["HumanMotion", "PathFollower", "RandomWalker", "make_human"]

PERSONAL_SPACE = 0.35
"""[m] gap a random walker keeps between its disc and a robot's disc."""


class HumanMotion:
    """Interface: ``position()`` [m, world] and ``step(dt, t, robots_xy, robot_radii)``."""

    radius: float

    def position(self) -> tuple[float, float]:
        raise NotImplementedError

    def velocity(self) -> tuple[float, float]:
        raise NotImplementedError

    def step(self, dt: float, t: float, robots_xy: np.ndarray, robot_radii: np.ndarray) -> None:
        raise NotImplementedError


@dataclass
class PathFollower(HumanMotion):
    """Follows ``path`` = ``((x, y, t), ...)`` exactly, whatever is in the way."""

    path: tuple[tuple[float, float, float], ...]
    radius: float
    _x: float = 0.0
    _y: float = 0.0
    _vx: float = 0.0
    _vy: float = 0.0

    def __post_init__(self) -> None:
        self._x, self._y = self.at(0.0)

    def at(self, t: float) -> tuple[float, float]:
        """Position on the path at time ``t`` [s]."""
        pts = self.path
        if t <= pts[0][2]:
            return (pts[0][0], pts[0][1])
        for (x0, y0, t0), (x1, y1, t1) in itertools.pairwise(pts):
            if t <= t1:
                a = (t - t0) / (t1 - t0)
                return (x0 + a * (x1 - x0), y0 + a * (y1 - y0))
        return (pts[-1][0], pts[-1][1])

    def position(self) -> tuple[float, float]:
        return (self._x, self._y)

    def velocity(self) -> tuple[float, float]:
        return (self._vx, self._vy)

    def step(self, dt: float, t: float, robots_xy: np.ndarray, robot_radii: np.ndarray) -> None:
        x, y = self.at(t + dt)
        self._vx, self._vy = (x - self._x) / dt, (y - self._y) / dt
        self._x, self._y = x, y


class RandomWalker(HumanMotion):
    """A person walking at ``speed`` [m/s] between random free points (see module doc)."""

    def __init__(
        self,
        workspace: Workspace,
        radius: float,
        speed: float,
        turn_interval: float,
        rng: np.random.Generator,
        start: tuple[float, float],
    ) -> None:
        self.radius = radius
        self.speed = speed
        self.turn_interval = turn_interval
        self._ws = workspace
        self._rng = rng
        self._x, self._y = start
        self._vx = self._vy = 0.0
        self._target = self._pick_target()
        self._next_turn = self._rng.exponential(turn_interval)
        self._elapsed = 0.0

    def _free(self, x: float, y: float) -> bool:
        xmin, ymin, xmax, ymax = self._ws.bounds
        r = self.radius
        if not (xmin + r <= x <= xmax - r and ymin + r <= y <= ymax - r):
            return False
        return all(self._ws.distance_to_box(name, x, y) >= r for name in self._ws.blocked)

    def _pick_target(self) -> tuple[float, float]:
        xmin, ymin, xmax, ymax = self._ws.bounds
        r = self.radius
        for _ in range(100):
            x = self._rng.uniform(xmin + r, xmax - r)
            y = self._rng.uniform(ymin + r, ymax - r)
            if self._free(x, y):
                return (x, y)
        return (self._x, self._y)

    def position(self) -> tuple[float, float]:
        return (self._x, self._y)

    def velocity(self) -> tuple[float, float]:
        return (self._vx, self._vy)

    def step(self, dt: float, t: float, robots_xy: np.ndarray, robot_radii: np.ndarray) -> None:
        self._elapsed += dt
        dx, dy = self._target[0] - self._x, self._target[1] - self._y
        dist = math.hypot(dx, dy)
        if dist < 0.05 or self._elapsed >= self._next_turn:
            self._target = self._pick_target()
            self._elapsed = 0.0
            self._next_turn = self._rng.exponential(self.turn_interval)
            dx, dy = self._target[0] - self._x, self._target[1] - self._y
            dist = math.hypot(dx, dy)
        if dist < 1e-9:
            self._vx = self._vy = 0.0
            return
        vx, vy = self.speed * dx / dist, self.speed * dy / dist
        # Keep out of robots' personal space: drop the velocity component towards any robot
        # that is already close (sliding around it), like a person stepping aside.
        for (rx, ry), rr in zip(robots_xy, robot_radii, strict=True):
            ox, oy = rx - self._x, ry - self._y
            d = math.hypot(ox, oy)
            if d < 1e-9:
                continue
            if d < self.radius + rr + PERSONAL_SPACE:
                ux, uy = ox / d, oy / d
                towards = vx * ux + vy * uy
                if towards > 0.0:
                    vx, vy = vx - towards * ux, vy - towards * uy
        nx, ny = self._x + vx * dt, self._y + vy * dt
        if not self._free(nx, ny):
            self._target = self._pick_target()
            self._vx = self._vy = 0.0
            return
        self._vx, self._vy = vx, vy
        self._x, self._y = nx, ny


def make_human(spec: HumanSpec, workspace: Workspace, rng: np.random.Generator) -> HumanMotion:
    """The motion model of a scenario's human, with its own seeded generator."""
    if spec.path:
        return PathFollower(spec.path, spec.radius)
    walk = spec.random_walk
    walker_rng = np.random.default_rng([walk.seed, int(rng.integers(2**31))])
    if walk.start is not None:
        start = workspace.center(walk.start)
    else:
        free = workspace.free_regions
        start = workspace.center(free[int(walker_rng.integers(len(free)))])
    return RandomWalker(workspace, spec.radius, walk.speed, walk.turn_interval, walker_rng, start)
