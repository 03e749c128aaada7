"""What an agent perceives of other bodies: positions from mocap poses and velocities
estimated from them (pure; the node feeds it from its subscription thread under a lock).

A velocity estimate is the finite difference of two poses at least ``baseline`` [s] apart,
smoothed exponentially; it is used by the local MPC's prediction and the safety filter's
"moving toward us" test, and reads zero until two poses exist.

The estimates live in arrays, one row per body: a mocap frame (every body at once, as
Qualisys sends them) is taken in a few array operations (`BodyTracker.update_frame`), not one
Python call per body, which at 50 robots was a third of a lockstep run's time; one pose at a
time (`BodyTracker.update`) gives the same estimates.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["BodyEstimate", "BodyTracker"]


@dataclass(frozen=True, slots=True)
class BodyEstimate:
    """Latest estimate of a body in the world frame: position [m], heading [rad], velocity
    [m/s], the time of the pose [s], and whether the mocap still tracks it."""

    id: str
    t: float
    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    tracked: bool


class BodyTracker:
    """Per-body position and velocity estimates from a stream of poses or frames."""

    def __init__(self, baseline: float = 0.05, smoothing: float = 0.5) -> None:
        self.baseline = baseline
        self.smoothing = smoothing
        self._index: dict[str, int] = {}
        self._ids: list[str] = []
        self._layout: tuple[tuple[str, ...], np.ndarray] | None = None
        """the last frame's bodies and their rows (frames keep their order)"""
        self._t = self._x = self._y = self._yaw = self._vx = self._vy = None
        self._tracked = self._known = self._at = self._ax = self._ay = None
        self._grow(8)

    def _grow(self, capacity: int) -> None:
        """Room for ``capacity`` bodies, the rows so far kept."""

        def grown(a: np.ndarray | None, fill: float | bool) -> np.ndarray:
            out = np.full(capacity, fill)
            if a is not None:
                out[: len(a)] = a
            return out

        self._t = grown(self._t, 0.0)  # pose time [s]
        self._x = grown(self._x, 0.0)
        self._y = grown(self._y, 0.0)
        self._yaw = grown(self._yaw, 0.0)
        self._vx = grown(self._vx, 0.0)
        self._vy = grown(self._vy, 0.0)
        self._tracked = grown(self._tracked, False)
        self._known = grown(self._known, False)  # has an estimate
        self._at = grown(self._at, math.nan)  # velocity baseline's start [s]; NaN: none
        self._ax = grown(self._ax, 0.0)  # and the position it started from [m]
        self._ay = grown(self._ay, 0.0)

    def _row(self, body: str) -> int:
        i = self._index.get(body)
        if i is None:
            i = len(self._ids)
            if i == len(self._t):
                self._grow(2 * i)
            self._index[body] = i
            self._ids.append(body)
        return i

    def _rows(self, bodies: tuple[str, ...]) -> np.ndarray:
        layout = self._layout
        if layout is not None and (layout[0] is bodies or layout[0] == bodies):
            return layout[1]
        rows = np.array([self._row(b) for b in bodies], dtype=np.intp)
        self._layout = (bodies, rows)
        return rows

    def update(self, body: str, t: float, x: float, y: float, yaw: float, tracked: bool) -> None:
        """One pose sample (world frame, [s], [m], [rad]); untracked samples keep the last
        position and mark the body untracked."""
        i = self._row(body)
        if not tracked or not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
            self._tracked[i] = False  # a body without an estimate stays without
            return
        known = bool(self._known[i])
        if known and t < self._t[i]:
            return  # out-of-order sample
        vx, vy = (float(self._vx[i]), float(self._vy[i])) if known else (0.0, 0.0)
        at = float(self._at[i])
        if math.isnan(at):
            self._at[i], self._ax[i], self._ay[i] = t, x, y
        elif t - at >= self.baseline:
            dt = t - at
            a = self.smoothing
            vx = a * (x - self._ax[i]) / dt + (1 - a) * vx
            vy = a * (y - self._ay[i]) / dt + (1 - a) * vy
            self._at[i], self._ax[i], self._ay[i] = t, x, y
        self._t[i], self._x[i], self._y[i], self._yaw[i] = t, x, y, yaw
        self._vx[i], self._vy[i] = vx, vy
        self._tracked[i] = self._known[i] = True

    def update_frame(
        self,
        bodies: tuple[str, ...],
        t: float,
        x: Sequence[float],
        y: Sequence[float],
        yaw: Sequence[float],
        tracked: Sequence[bool],
    ) -> float:
        """Every body of one frame at time ``t`` [s] (columns in the order of ``bodies``,
        each body once), as `update` of each would; returns the earliest velocity baseline
        start [s] among the frame's tracked bodies (``t`` if none)."""
        rows = self._rows(bodies)
        xs, ys, yaws = np.asarray(x, float), np.asarray(y, float), np.asarray(yaw, float)
        ok = np.asarray(tracked, bool) & np.isfinite(xs) & np.isfinite(ys) & np.isfinite(yaws)
        self._tracked[rows[~ok]] = False
        known = self._known[rows]
        ok &= ~(known & (t < self._t[rows]))  # out-of-order samples
        r = rows[ok]
        xs, ys, yaws, known = xs[ok], ys[ok], yaws[ok], known[ok]
        vx = np.where(known, self._vx[r], 0.0)
        vy = np.where(known, self._vy[r], 0.0)
        at = self._at[r]
        new = np.isnan(at)
        with np.errstate(invalid="ignore"):
            due = ~new & (t - at >= self.baseline)
        if due.any():
            a, d = self.smoothing, r[due]
            dt = t - at[due]
            vx[due] = a * (xs[due] - self._ax[d]) / dt + (1 - a) * vx[due]
            vy[due] = a * (ys[due] - self._ay[d]) / dt + (1 - a) * vy[due]
        start = new | due
        s = r[start]
        self._at[s], self._ax[s], self._ay[s] = t, xs[start], ys[start]
        self._t[r], self._x[r], self._y[r], self._yaw[r] = t, xs, ys, yaws
        self._vx[r], self._vy[r] = vx, vy
        self._tracked[r] = True
        self._known[r] = True
        tracked_rows = rows[np.asarray(tracked, bool)]
        anchors = self._at[tracked_rows]
        anchors = anchors[~np.isnan(anchors)]
        return float(anchors.min()) if len(anchors) else t

    def anchor_time(self, body: str) -> float | None:
        """[s] when ``body``'s velocity baseline started (None: no pose yet): the next
        sample at least ``baseline`` later updates its velocity."""
        i = self._index.get(body)
        if i is None or math.isnan(self._at[i]):
            return None
        return float(self._at[i])

    def _estimate(self, i: int) -> BodyEstimate:
        return BodyEstimate(
            self._ids[i],
            float(self._t[i]),
            float(self._x[i]),
            float(self._y[i]),
            float(self._yaw[i]),
            float(self._vx[i]),
            float(self._vy[i]),
            bool(self._tracked[i]),
        )

    def get(self, body: str) -> BodyEstimate | None:
        i = self._index.get(body)
        return None if i is None or not self._known[i] else self._estimate(i)

    def snapshot(self) -> dict[str, BodyEstimate]:
        return {e[0]: BodyEstimate(*e) for e in zip(*self.columns(), strict=True)}

    def columns(self) -> tuple[list, ...]:
        """The estimates of every body with a pose so far, as the columns of `BodyEstimate`
        (id, t, x, y, yaw, vx, vy, tracked), plain Python values: what `snapshot` holds,
        without an object per body (an agent reads every body at every tick)."""
        n = len(self._ids)
        known = self._known[:n]
        cols = (self._t, self._x, self._y, self._yaw, self._vx, self._vy, self._tracked)
        if known.all():
            return (list(self._ids), *(c[:n].tolist() for c in cols))
        ids = [b for b, k in zip(self._ids, known.tolist(), strict=True) if k]
        return (ids, *(c[:n][known].tolist() for c in cols))
