"""The body tracker: a frame of every body at once estimates what one pose at a time does."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.perception import BodyTracker


def _stream(rng: np.random.Generator, steps: int):
    """Frames of bodies moving at random, some untracked or NaN now and then, a body that
    appears late, and a frame now and then from the past (out of order)."""
    t = 0.0
    xy = rng.uniform(-2, 2, (12, 2))
    for k in range(steps):
        t += 0.01
        xy += rng.normal(0, 0.01, xy.shape)
        bodies = tuple(f"b{i}" for i in range(12 if k > 40 else 11))
        n = len(bodies)
        x, y = xy[:n, 0].copy(), xy[:n, 1].copy()
        yaw = rng.uniform(-math.pi, math.pi, n)
        tracked = rng.random(n) > 0.1
        x[rng.random(n) < 0.03] = math.nan  # a tracked body with a bad column: kept out
        stamp = t - 0.05 if k % 17 == 5 else t
        yield bodies, stamp, x.tolist(), y.tolist(), yaw.tolist(), tracked.tolist()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_frame_estimates_what_its_bodies_one_at_a_time_estimate(seed: int) -> None:
    by_frame, by_pose = BodyTracker(), BodyTracker()
    for bodies, t, x, y, yaw, tracked in _stream(np.random.default_rng(seed), 300):
        earliest = by_frame.update_frame(bodies, t, x, y, yaw, tracked)
        for i, b in enumerate(bodies):
            by_pose.update(b, t, x[i], y[i], yaw[i], tracked[i])
        assert by_frame.snapshot() == by_pose.snapshot()
        anchors = [by_pose.anchor_time(b) for b, ok in zip(bodies, tracked, strict=True) if ok]
        assert earliest == min((a for a in anchors if a is not None), default=t)
    snap = by_frame.snapshot()
    assert len(snap) == 12 and any(e.vx != 0.0 for e in snap.values())


def test_velocity_is_the_smoothed_difference_over_the_baseline() -> None:
    tracker = BodyTracker(baseline=0.05, smoothing=0.5)
    for k in range(11):  # 0.2 m/s along x, a pose every 10 ms
        tracker.update_frame(("a",), k * 0.01, [0.002 * k], [0.0], [0.0], [True])
    e = tracker.get("a")
    # two baselines (0-0.05 s, 0.05-0.10 s) at 0.2 m/s: 0.5 * 0.2, then 0.5 * 0.2 + 0.5 * 0.1
    assert e is not None and e.vx == pytest.approx(0.15) and e.vy == 0.0
    tracker.update_frame(("a",), 0.11, [math.nan], [0.0], [0.0], [True])
    lost = tracker.get("a")
    assert lost is not None and not lost.tracked and lost.x == pytest.approx(0.02)
    assert tracker.get("nobody") is None
