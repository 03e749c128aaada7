"""The thesis experiments of chapter 6 in closed loop (lockstep, as long as it takes): what
the thesis shows them doing, through the whole pipeline (planner, executive, re-planning,
mixing, safety filter, the simulated world).

* experiment 1.1 (6.3): as many conflicts as the thesis' order (4), only rosie1 giving way;
* experiment 2 (6.4): every goal visited, the forbidden R20 never entered, conflicts
  detected and resolved (the thesis counts 9 in 2.1);
* experiment 1.2 (6.3) under the centre sensing rule: a person walking at random at 0.5 m/s,
  faster than the robots, is never touched (it once was, by a robot fleeing ahead of them);
* experiment 3 (6.5): the driven robot's goals visited and its heading restored after the
  operator's spin; in the trap variant the driven robot never enters the forbidden R24,
  however the operator pushes; with two robots driven, every goal still visited.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import pytest

from fleet.lockstep import LockstepRun
from fleet.metrics import RunMetrics
from fleet.report import task_monitor_factory
from protocol.messages import Event
from protocol.scenario import load_scenario


@functools.cache
def run(
    name: str, seconds: float, watch: str | None = None, sensing: str | None = None
) -> tuple[dict, list[Event], list[tuple]]:
    """Lockstep for ``seconds`` of sim time (``sensing``: the rule instead of the
    scenario's): the summary, every event, and the true pose (t, x, y, yaw) of robot
    ``watch`` each step."""
    scenario = load_scenario(name)
    if sensing is not None:
        replan = dataclasses.replace(scenario.replan, sensing=sensing)
        scenario = dataclasses.replace(scenario, replan=replan)
    lock = LockstepRun(scenario)
    metrics = RunMetrics(scenario, task_monitor_factory())
    events: list[Event] = []
    poses: list[tuple] = []

    def sink(key, message):
        metrics.feed(key, message, lock.world.t)
        if isinstance(message, Event):
            events.append(message)

    while lock.world.t < seconds - 1e-9:
        lock.step(sink)
        if watch is not None:
            poses.append((lock.world.t, *lock.world.true_pose(watch)))
    return metrics.summary(), events, poses


TOURS = {
    "rosie0": [("R8",), ("R20",)],
    "rosie1": [("R22",), ("R28",)],
    "rosie2": [("R10",), ("R11",)],
}
GOALS = {
    "exp2_local": {
        "rosie0": [("R14", "R15")],
        "rosie1": [("R26",)],
        "rosie2": [("R11",), ("R27",)],
    },
    "exp3_hil_one": TOURS,
    "exp3_hil_two": TOURS,
}
"""each robot's goals, as alternatives: ``([]<> R14 || []<> R15)`` is served by either"""
GOALS["exp2_commfree"] = GOALS["exp2_local"]
GOALS["exp3_hil_one_trap"] = GOALS["exp3_hil_one"]


def assert_safe_and_served(name: str, summary: dict) -> None:
    assert summary["collisions"] == 0, summary
    for rid, r in summary["robots"].items():
        assert r["violations"] == 0, (rid, r)
        for alternatives in GOALS[name][rid]:
            assert any(r["visits"].get(g, 0) >= 1 for g in alternatives), (rid, r["visits"])


@pytest.mark.slow
def test_experiment_1_1_meets_as_often_as_the_thesis_and_only_rosie1_gives_way() -> None:
    """The thesis counts 4 conflicts in 140 s. The two robots pass each other abreast on
    neighbouring columns at 1.0-1.1 m, about the 1.075 m reach: with wheels that drive
    exactly their commands, rosie1 (off its column by its turn at R15) passed outside it
    all but once (1 encounter); with the Rosies' wheel slip (``sim.slip`` 0.05) some passes
    come within it (5 here; 3-10 at 11 of seeds 0-11, 1 at seed 11)."""
    summary, events, _ = run("exp1_local", 140.0)
    assert summary["collisions"] == 0, summary
    assert 4 / 3 <= summary["encounters"] <= 4 * 3, summary["encounters"]
    r0, r1 = summary["robots"]["rosie0"], summary["robots"]["rosie1"]
    for r in (r0, r1):
        assert r["violations"] == 0 and r["goal_entries"] >= 10, r
    # rosie1 re-plans around rosie0's broadcast trajectory; rosie0 never waits (6.3)
    replans = {e.data.get("reason") for e in events if e.kind == "replan"}
    assert r1["replans"] >= 1 and "conflict" in replans, r1
    assert r0["stops"] == {}, r0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["exp2_local", "exp2_commfree"])
def test_experiment_2_serves_every_goal_and_never_enters_r20(name: str) -> None:
    summary, _, _ = run(name, 60.0)
    assert_safe_and_served(name, summary)
    for rid, r in summary["robots"].items():
        assert r["visits"].get("R20", 0) == 0, (rid, r["visits"])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["exp2_local", "exp2_commfree"])
def test_experiment_2_detects_and_resolves_conflicts(name: str) -> None:
    summary, events, _ = run(name, 60.0)
    assert summary["encounters"] >= 1  # the thesis: 9 in 185 s ...
    replans = [e for e in events if e.kind == "replan" and e.data.get("reason") == "conflict"]
    assert replans  # ... each resolved by a local trajectory


@pytest.mark.slow
def test_experiment_1_2_under_the_centre_rule_the_walking_person_is_never_touched() -> None:
    """Before the safety filter judged its pass rule on the command it sends (not the
    request) and looked for commands that get out of a faster person's line, rosie0 fled
    straight ahead of the person at 0.49 m/s, was turned by rosie1's row and touched at
    t = 103.7 s (least distance 0.516 m, the radii sum to 0.525 m)."""
    summary, _, _ = run("exp1_commfree_human", 120.0, sensing="centre")
    assert summary["collisions"] == 0, summary
    assert summary["min_distance"]["robot_human"] > 0.525
    assert summary["encounters"] >= 5  # the thesis: 14 in 120 s
    for rid, r in summary["robots"].items():
        assert r["violations"] == 0, (rid, r)
        assert r["goal_entries"] >= 10, (rid, r)


@pytest.mark.slow
def test_experiment_3_1_the_heading_is_restored_after_the_spin() -> None:
    summary, _, poses = run("exp3_hil_one", 80.0, watch="rosie1")
    assert_safe_and_served("exp3_hil_one", summary)
    assert summary["encounters"] >= 1
    # the operator spins rosie1 from 60 s to 68.95 s (teleop/exp3_rosie1.txt) ...
    spun = max(abs(_wrap(yaw)) for t, _, _, yaw in poses if 60.0 <= t <= 70.0)
    assert spun > 1.0  # the MPC resists: the mixed command turns it by about 1.4 rad
    # ... and before the next input at 80 s the MPC has turned it back to face +x
    before = [yaw for t, _, _, yaw in poses if 78.0 <= t <= 80.0]
    assert max(abs(_wrap(yaw)) for yaw in before) < 0.1


@pytest.mark.slow
def test_experiment_3_1_trap_the_driven_robot_never_enters_r24() -> None:
    summary, _, poses = run("exp3_hil_one_trap", 150.0, watch="rosie1")
    assert_safe_and_served("exp3_hil_one_trap", summary)
    assert summary["robots"]["rosie1"]["visits"].get("R24", 0) == 0
    # the operator pushes toward it (100-112 s and 138-145 s, world +x): never in
    ws = load_scenario("exp3_hil_one_trap").workspace
    assert "R24" not in {ws.region_at(x, y) for _, x, y, _ in poses}


@pytest.mark.slow
def test_experiment_3_2_two_driven_robots_still_serve_every_goal() -> None:
    summary, _, _ = run("exp3_hil_two", 60.0)
    assert_safe_and_served("exp3_hil_two", summary)


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))
