"""Deadlocks: detection timing (once per episode), who yields, and back-off targets that
increase the distance to the blocker, stay in the workspace and keep the task live."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.planning.planner import RobotPlanner
from agents.replan import (
    BackoffStatus,
    DeadlockDetector,
    LocalTrajectory,
    MovingDisc,
    ReplanInputError,
    backoff_target,
    yields,
)
from protocol.scenario import Scenario
from tests.replan.conftest import verify_path


def _run(det: DeadlockDetector, t0: float, t1: float, step: int, dist, conflict: bool):
    out = []
    for k in range(round((t1 - t0) / 0.1)):
        t = t0 + 0.1 * k
        out.append(det.update(t, step, dist(t) if callable(dist) else dist, conflict))
    return out


def test_a_stall_in_conflict_is_a_deadlock_after_t_seconds_reported_once() -> None:
    det = DeadlockDetector(10.0, 0.1)
    ups = _run(det, 0.0, 15.0, 3, 2.0, True)
    first = next(u for u in ups if u.deadlocked)
    assert first.t == pytest.approx(10.0) and first.onset
    assert sum(u.onset for u in ups) == 1 and ups[-1].deadlocked and ups[-1].count == 1
    assert not any(u.deadlocked for u in ups if u.t < 10.0 - 1e-9)


def test_progress_resets_the_clock() -> None:
    det = DeadlockDetector(10.0, 0.1)
    _run(det, 0.0, 8.0, 0, 2.0, True)
    assert not det.update(8.0, 1, 2.0, True).deadlocked  # a step completed
    ups = _run(det, 8.1, 17.0, 1, 2.0, True)
    assert not any(u.deadlocked for u in ups)
    # Creeping toward the goal by less than the threshold is no progress ...
    det = DeadlockDetector(10.0, 0.1)
    ups = _run(det, 0.0, 12.0, 0, lambda t: 2.0 - 0.005 * t, True)  # 6 cm in 12 s
    assert any(u.onset for u in ups)
    # ... more than the threshold is.
    det = DeadlockDetector(10.0, 0.1)
    ups = _run(det, 0.0, 30.0, 0, lambda t: 5.0 - 0.05 * t, True)  # 10 cm every 2 s
    assert not any(u.deadlocked for u in ups)


def test_no_deadlock_out_of_conflict_and_a_new_episode_is_reported_again() -> None:
    det = DeadlockDetector(10.0, 0.1)
    assert not any(u.deadlocked for u in _run(det, 0.0, 20.0, 0, 2.0, False))
    ups = _run(det, 20.0, 31.0, 0, 2.0, True)
    assert sum(u.onset for u in ups) == 1
    _run(det, 31.0, 32.0, 0, 2.0, False)  # the conflict ends
    ups = _run(det, 32.0, 43.0, 0, 2.0, True)
    assert sum(u.onset for u in ups) == 1 and det.count == 2
    with pytest.raises(ReplanInputError):
        DeadlockDetector(0.0)


def test_who_yields() -> None:
    assert yields(1, "rosie1", 0, "rosie0")  # lower priority backs off
    assert not yields(0, "rosie0", 1, "rosie1")
    assert yields(0, "rosie0", None, "human")  # always to a person
    # Symmetric tie: exactly one of the two, the larger id (natural order).
    assert yields(2, "rosie10", 2, "rosie9") and not yields(2, "rosie9", 2, "rosie10")
    for a, b in (("rosie0", "rosie1"), ("a", "b"), ("r2", "r11")):
        assert yields(1, a, 1, b) != yields(1, b, 1, a)


def test_backoff_target_moves_away_and_keeps_the_task(exp2: Scenario) -> None:
    """Under ``[] !R20``, a robot in R14 just below R20 with the blocker below it: straight
    away is into R20; the target must avoid it."""
    planner = RobotPlanner.from_scenario(exp2, "rosie1")
    local = LocalTrajectory.from_scenario(exp2, "rosie1", planner)
    belief = planner.advance(planner.initial_belief(), "R14")
    pose = (-1.0, 0.2, 0.0)
    blocker = (-1.0, -0.45)
    bt = backoff_target(local, pose, belief, blocker, t=5.0)
    assert bt.ok and bt.status is BackoffStatus.FOUND
    d0 = math.hypot(pose[0] - blocker[0], pose[1] - blocker[1])
    d1 = math.hypot(bt.x - blocker[0], bt.y - blocker[1])
    assert d1 - d0 == pytest.approx(bt.gain) and bt.gain >= 0.1
    region = exp2.workspace.region_at(bt.x, bt.y)
    assert region is not None and region != "R20"
    assert planner.potential(region, bt.end_belief.states) < math.inf
    assert np.allclose(bt.path.end_pose[:2], (bt.x, bt.y))
    disc = MovingDisc(*blocker, exp2.robot("rosie1").params.safe_distance)
    verify_path(exp2, planner, local, bt.path, belief, [disc])
    # The distance to the blocker never decreases along the way.
    ts = bt.path.t0 + np.linspace(0.0, bt.path.duration, 200)
    d = [math.hypot(*(np.array(bt.path.pose_at(t)[:2]) - blocker)) for t in ts]
    assert np.all(np.diff(d) >= -1e-12)


def test_backoff_along_a_given_path_and_none_when_nothing_qualifies(exp1: Scenario) -> None:
    planner = RobotPlanner.from_scenario(exp1, "rosie0")
    local = LocalTrajectory.from_scenario(exp1, "rosie0", planner)
    belief = planner.initial_belief()
    x, y = exp1.workspace.center(belief.region)
    came = local.solve((x, y, 0.0), belief, rng=np.random.default_rng(0))
    # The robot reached the path's end and meets a blocker ahead: retracing is a candidate.
    end = came.path.end_pose
    ex, ey = end[0], end[1]
    bx, by = ex + (ex - x) * 0.7, ey + (ey - y) * 0.7
    bt = backoff_target(local, end, came.end_belief, (bx, by), path=came.path)
    assert bt.ok and math.hypot(bt.x - bx, bt.y - by) > math.hypot(ex - bx, ey - by)
    # Nothing gains a metre within the sensing radius: hold.
    bt = backoff_target(local, (x, y, 0.0), belief, (x + 0.7, y), min_gain=1.0)
    assert bt.status is BackoffStatus.NONE and not bt.ok
    assert (bt.x, bt.y) == (x, y) and bt.path.size == 1 and bt.gain == 0.0
