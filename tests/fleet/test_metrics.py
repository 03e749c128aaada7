"""Run metrics from messages: visits, violations (the robot's own automaton), collisions,
least distances, conflicts and re-planning latencies."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.metrics import PAIR_WINDOW, Proximity, RobotMetrics, RunMetrics, percentiles
from fleet.task_monitor import TaskMonitor
from protocol import keys
from protocol.messages import Clock, Event, Pose, RobotState
from protocol.scenario import load_scenario


def feed_path(
    metrics: RunMetrics, robot: str, points: list[tuple[float, float]], t0: float = 0.0
) -> float:
    t = t0
    for x, y in points:
        metrics.feed(keys.mocap("fleet", robot), Pose(t, robot, x, y, 0.0), t)
        t += 0.1
    return t


def test_visits_count_entries_not_the_start() -> None:
    m = RunMetrics(load_scenario("exp1_local"))
    # rosie0 starts in R7 (-2,-1), goes to R8 (-1,-1), R14 (-1,0), back to R8.
    feed_path(m, "rosie0", [(-2, -1), (-1.6, -1), (-1, -1), (-1, -0.4), (-1, 0), (-1, -1)])
    assert dict(m.robots["rosie0"].visits) == {"R8": 2, "R14": 1}
    assert m.robots["rosie0"].region == "R8"


def test_goal_entries_count_a_goal_served_anew_not_a_re_entry() -> None:
    m = RunMetrics(load_scenario("exp1_local"))
    # rosie0 ([]<> R8 && []<> R20) starts in R7 (-2,-1): into R8 (-1,-1), out to R14 (-1,0)
    # and back into R8 (pushed out and back: serves nothing), over to R20 (-1,1), back to R8.
    path = [(-2, -1), (-1, -1), (-1, 0), (-1, -1), (-1, 0), (-1, 1), (-1, 0), (-1, -1)]
    feed_path(m, "rosie0", path)
    robot = m.robots["rosie0"].as_dict()
    assert robot["visits"] == {"R8": 3, "R14": 3, "R20": 1}
    assert robot["goal_entries"] == 3
    # Starting in a goal: coming back into it before the other goal is no goal served.
    m = RunMetrics(load_scenario("exp1_local"))
    feed_path(m, "rosie0", [(-1, -1), (-1, 0), (-1, -1), (-1, 0), (-1, 1)])
    assert m.robots["rosie0"].as_dict()["goal_entries"] == 1


def test_goal_entries_of_a_single_goal_count_every_entry() -> None:
    m = RunMetrics(load_scenario("encounters/swap4"))
    # r0 (<> R46) from R39 (0,2) into R46 (0,3), out and in again.
    feed_path(m, "r0", [(0, 2), (0, 3), (0, 2), (0, 3)])
    assert m.robots["r0"].as_dict()["goal_entries"] == 2


def test_dwell_is_the_time_in_each_region_without_dropout_gaps() -> None:
    m = RunMetrics(load_scenario("exp2_local"))
    # rosie1 starts in R13 (-2, 0), drives into R19 (-2, 1) and parks there.
    t = feed_path(m, "rosie1", [(-2, 0), (-2, 0.2), (-2, 1), (-2, 1), (-2, 1)])
    untracked = Pose(t, "rosie1", float("nan"), 0, 0, tracked=False)
    m.feed(keys.mocap("fleet", "rosie1"), untracked, t)
    feed_path(m, "rosie1", [(-2, 1), (-2, 1.1)], t0=t + 2.0)  # 2 s untracked: not counted
    dwell = m.summary()["robots"]["rosie1"]["dwell_s"]
    assert dwell == {"R13": 0.2, "R19": 0.3}


def test_entering_a_forbidden_region_counts_violations() -> None:
    scenario = load_scenario("exp2_local")
    m = RunMetrics(scenario, TaskMonitor.for_robot)
    # rosie1: [] !R20, starts in R13 (-2, 0); R19 (-2, 1) is fine, R20 (-1, 1) is not.
    feed_path(m, "rosie1", [(-2, 0), (-2, 1), (-1, 1), (-2, 1), (-1, 1)])
    assert m.robots["rosie1"].violations == 2
    assert m.violations == 2
    m2 = RunMetrics(scenario, TaskMonitor.for_robot)
    feed_path(m2, "rosie1", [(-2, 0), (-2, -1), (-1, -1), (-1, 0)])
    assert m2.violations == 0


def test_task_monitor_judges_goals_reachable() -> None:
    """`[]<> R26 && [] !R20`: walking into a corner is fine, into R20 is not."""
    mon = TaskMonitor.for_robot(load_scenario("exp2_local"), "rosie1")
    mon.start("R13")
    assert not mon.enter("R19")
    assert not mon.enter("R25")
    assert mon.enter("R20")  # diagonal from R25: through R19 or R26, then R20 either way
    assert mon.untrackable == 0
    mon2 = TaskMonitor.for_robot(load_scenario("exp2_local"), "rosie1")
    mon2.start("R13")
    assert mon2.enter("R14") is False
    assert mon2.enter("R20") is True


def test_least_distances_and_collisions() -> None:
    s = load_scenario("exp1_commfree_human")
    m = RunMetrics(s)
    m.feed(keys.mocap("fleet", "rosie0"), Pose(1.0, "rosie0", 0.0, 0.0, 0.0), 1.0)
    m.feed(keys.mocap("fleet", "rosie1"), Pose(1.0, "rosie1", 0.7, 0.0, 0.0), 1.0)
    m.feed(keys.mocap("fleet", "human0"), Pose(1.0, "human0", 0.0, 1.2, 0.0), 1.0)
    m.feed(keys.mocap("fleet", "human0"), Pose(5.0, "human0", 0.0, 0.1, 0.0), 5.0)  # too late
    assert m.min_robot_robot == pytest.approx(0.7)
    assert m.min_robot_human == pytest.approx(1.2)
    assert m.robots["rosie1"].least_distance == pytest.approx(0.7)
    # The simulator reports a collision on both robots' keys: one collision.
    for me, other in (("rosie0", "rosie1"), ("rosie1", "rosie0")):
        m.feed(
            keys.event("fleet", me),
            Event(2.0, "sim", "collision", {"other": other, "distance": 0.5}),
            2.0,
        )
    assert m.collisions == 1
    assert m.summary()["collisions"] == 1


def test_events_count_conflicts_replans_and_cycles() -> None:
    m = RunMetrics(load_scenario("exp1_local"))
    k = keys.event("fleet", "rosie1")
    for i in range(3):
        m.feed(k, Event(float(i), "rosie1", "conflict", {"with": "rosie0"}), float(i))
    for ms in (1.0, 2.0, 30.0):
        m.feed(k, Event(5.0, "rosie1", "replan", {"latency_ms": ms}), 5.0)
    m.feed(k, Event(6.0, "rosie1", "task", {"reached": "R17", "suffix_cycles": 4}), 6.0)
    m.feed(k, Event(7.0, "rosie1", "deadlock", {"with": "rosie0"}), 7.0)
    r = m.summary()["robots"]["rosie1"]
    assert (r["conflicts"], r["replans"], r["suffix_cycles"], r["deadlocks"]) == (3, 3, 4, 1)
    assert r["replan_ms"] == {"p50": 2.0, "p99": pytest.approx(29.44), "max": 30.0}


def test_percentiles_of_nothing() -> None:
    assert percentiles([]) == {"p50": None, "p99": None, "max": None}


def test_forged_samples_change_no_figure() -> None:
    """Issue 13: a garbage flood's forged messages are in the recording, not in the figures:
    a clock 10^5 s ahead, a pose of another body on a robot's key, a pose stamped far from
    when it arrived, an out-of-order replay, a collision claimed by nobody."""
    m = RunMetrics(load_scenario("exp1_local"))
    feed_path(m, "rosie0", [(-2, -1), (-1.6, -1)])
    t = 0.2
    forged = [
        (keys.clock("fleet"), Clock(t + 1e5, 1.0)),
        (keys.mocap("fleet", "rosie0"), Pose(t, "rosie1", -1.6, -1.0, 0.0)),  # body != key
        (keys.mocap("fleet", "rosie1"), Pose(t + 500.0, "rosie1", -1.6, -1.0, 0.0)),
        (keys.mocap("fleet", "rosie1"), Pose(t - 50.0, "rosie1", -1.6, -1.0, 0.0)),
        (keys.mocap("fleet", "ghost"), Pose(t, "ghost", -1.6, -1.0, 0.0)),  # no such body
        (keys.event("fleet", "rosie0"), Event(t, "rosie1", "collision", {"other": "rosie1"})),
        (keys.event("fleet", "rosie0"), Event(t, "rosie0", "conflict", {"other": "x"})),
        ("other/mocap/rosie1", Pose(t, "rosie1", -1.6, -1.0, 0.0)),  # another namespace
    ]
    for key, msg in forged:
        m.feed(key, msg, t)
    feed_path(m, "rosie0", [(-1.0, -1.0)], t0=0.3)
    m.feed(keys.mocap("fleet", "rosie0"), Pose(0.05, "rosie0", 3.0, 2.0, 0.0), 0.35)  # replay
    s = m.summary()
    assert s["duration"] == 0.3
    assert s["collisions"] == 0 and s["min_distance"]["robot_robot"] is None
    assert s["robots"]["rosie0"]["visits"] == {"R8": 1}
    assert s["robots"]["rosie0"]["conflicts"] == 1  # the one well-formed event is believed
    # every forged sample but the well-formed event, and the replay, were refused
    assert sum(m.provenance.refused.values()) == len(forged) - 1 + 1  # 7 + the replay


def test_stalls_count_only_held_modes_with_nobody_in_reach() -> None:
    """``longest_stall_s``: time in a holding mode (wait, yield, stop ...) while no other body
    is within the sensing radius plus its radius; ``stops`` counts entries by reason."""
    m = RunMetrics(load_scenario("exp1_local"))  # R = 0.8 m, radii 0.275 m: reach 1.075 m
    r0, r1 = keys.mocap("fleet", "rosie0"), keys.mocap("fleet", "rosie1")
    state = keys.state("fleet", "rosie0")
    event = keys.event("fleet", "rosie0")

    def tick(t: float, mode: str, other_x: float) -> None:
        m.feed(r0, Pose(t, "rosie0", 0.0, 0.0, 0.0), t)
        m.feed(r1, Pose(t, "rosie1", other_x, 0.0, 0.0), t)
        m.feed(state, RobotState(t, 1, "rosie0", 0, 0, 0, "R15", mode, 0), t)

    m.feed(event, Event(0.0, "rosie0", "mode", {"to": "yield", "reason": "to rosie1"}), 0.0)
    for k in range(31):  # 3 s yielding with rosie1 at 1.0 m: in reach, no stall
        tick(0.1 * k, "yield", 1.0)
    for k in range(31, 52):  # 2 s more with rosie1 at 1.2 m: out of reach, a stall
        tick(0.1 * k, "yield", 1.2)
    for k in range(52, 70):  # navigating: never a stall
        tick(0.1 * k, "navigate", 3.0)
    m.feed(event, Event(7.0, "rosie0", "mode", {"to": "stop", "reason": "no fresh pose"}), 7.0)
    # the simulator's watchdog stopping the base (as a bridge reports it); other faults no stop
    stale = {"what": "cmd_vel_stale", "age_ms": 310.0, "last_command": 6.7}
    m.feed(event, Event(7.0, "sim", "fault", stale), 7.0)
    m.feed(event, Event(7.0, "rosie0", "fault", {"what": "neighbour lost"}), 7.0)
    r = m.summary()["robots"]["rosie0"]
    assert r["longest_stall_s"] == pytest.approx(2.1, abs=0.11)  # 21 periods of 0.1 s
    assert r["stops"] == {
        "stop: no fresh pose": 1,
        "watchdog: cmd_vel stale": 1,
        "yield: to rosie1": 1,
    }
    assert r["modes_s"]["yield"] == pytest.approx(5.1, abs=0.11)


def test_timing_reports_what_the_run_achieved() -> None:
    from fleet.launcher import speed_warning

    m = RunMetrics(load_scenario("exp1_local"))
    sim = keys.node_event("fleet", "sim", "sim")
    for k, rtf in enumerate((4.0, 2.0, 4.0)):
        m.feed(sim, Event(k + 1.0, "sim", "timing", {"speed": 4.0, "rtf": rtf}), k + 1.0)
    for rid, late in (("rosie0", 30), ("rosie1", 2)):
        e = Event(3.0, rid, "timing", {"ticks": 100, "late": late})
        m.feed(keys.event("fleet", rid), e, 3.0)
    timing = m.summary()["timing"]
    assert timing["real_time_factor"] == pytest.approx(3.0)  # 3 sim s in 1/4 + 1/2 + 1/4 s
    assert timing["slowest_second"] == 2.0 and (timing["ticks"], timing["late_ticks"]) == (200, 32)
    assert "not held" in speed_warning(timing) and "32 of 200" in speed_warning(timing)
    held = dict(timing, real_time_factor=3.9, late_ticks=4)
    assert speed_warning(held) == ""
    assert RunMetrics(load_scenario("exp1_local")).summary()["timing"] is None  # lockstep


@pytest.mark.parametrize("n_bodies", [3, 12, 60])
def test_least_distances_are_those_of_every_pair_close_in_time(n_bodies: int) -> None:
    """`Proximity` against the definition, brute force: over every two poses of a robot and
    another body stamped at most PAIR_WINDOW apart (the latest of each when compared), the
    least distance per robot, robot-robot and robot-person; frames and single late poses,
    in small fleets (plain floats) and large ones (arrays)."""
    rng = np.random.default_rng(n_bodies)
    n_robots = n_bodies // 3 * 2
    bodies = [f"b{i}" for i in range(n_bodies)]
    near = Proximity(bodies, [0.25] * n_bodies, n_robots)
    latest: dict[int, tuple[float, float, float]] = {}
    least = [math.inf] * n_bodies
    rr = rh = math.inf
    for k in range(40):
        t = k * 0.01
        frame = range(n_bodies) if k % 7 else rng.choice(n_bodies, 2, replace=False)
        for i in frame:
            x, y = rng.uniform(-3, 3, 2)
            near.add(bodies[i], t, float(x), float(y))
            latest[int(i)] = (t, float(x), float(y))
        for i, (ti, xi, yi) in latest.items():  # the pairs as they stand after this stamp
            for j, (tj, xj, yj) in latest.items():
                if i >= j or abs(ti - tj) > PAIR_WINDOW or (i >= n_robots and j >= n_robots):
                    continue
                d = math.hypot(xi - xj, yi - yj)
                if i < n_robots and j < n_robots:
                    rr = min(rr, d)
                else:
                    rh = min(rh, d)
                least[i], least[j] = min(least[i], d), min(least[j], d)
    robots = {b: RobotMetrics() for b in bodies[:n_robots]}
    near.flush(robots)
    assert near.robot_robot == pytest.approx(rr) and near.robot_human == pytest.approx(rh)
    for i, b in enumerate(bodies[:n_robots]):
        assert robots[b].least_distance == pytest.approx(least[i]), b
