"""A priority chain of three robots on an open floor (thesis 5.1): A (priority 0), B (1) and
C (2). A robot waits for the broadcasts of the higher-priority robots it senses, and only
those, then plans its local path around their committed trajectories, clear of them at
matching times. Driven through the agent core, as a node would."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.control import FilterStatus
from agents.core import AgentCore, Observation, Other
from protocol.messages import RobotState
from protocol.scenario import parse_scenario

T0 = 10.0  # [s] the clock at the first tick
DT = 0.1  # [s] one control tick


def open_floor():
    """A 5 x 7 free grid, origin R18 at its centre; C (R18) goes east to R20, A and B pass
    across its way."""
    return parse_scenario(
        {
            "name": "priority-chain",
            "coordination": "priority",
            "workspace": {"rows": 5, "cols": 7, "cell": 1.0, "origin": "R18"},
            "robots": [
                {"id": "a", "start": "R26", "task": "<> R12", "priority": 0},
                {"id": "b", "start": "R10", "task": "<> R12", "priority": 1},
                {"id": "c", "start": "R18", "task": "<> R20", "priority": 2},
            ],
        },
        "priority-chain",
    )


def walk(start: tuple[float, float], velocity: tuple[float, float], seconds: float = 4.0):
    """Timed points ``(t, x, y)`` every 0.1 s from `T0` at constant velocity [m/s]."""
    return tuple(
        (T0 + k * DT, start[0] + velocity[0] * k * DT, start[1] + velocity[1] * k * DT)
        for k in range(round(seconds / DT) + 1)
    )


A_WALK = walk((0.7, 0.6), (0.0, -0.3))  # south across C's way east, 0.7 m ahead of it
B_WALK = walk((-0.6, -0.7), (0.3, 0.0))  # east, below C's way


def broadcast(robot: str, priority: int, points, t: float) -> RobotState:
    """``robot``'s fresh state at ``t`` [s]: where its committed trajectory has it."""
    _, x, y = min(points, key=lambda p: abs(p[0] - t))
    return RobotState(t, round(t / DT), robot, x, y, 0.0, "R18", "local", priority, points)


def at(points, t: np.ndarray) -> np.ndarray:
    """Positions ``(n, 2)`` along timed points at times ``t``, held before and after them
    (how a committed trajectory is read, `protocol.messages.RobotState`)."""
    p = np.asarray(points)
    return np.column_stack((np.interp(t, p[:, 0], p[:, 1]), np.interp(t, p[:, 0], p[:, 2])))


def least_gap(core: AgentCore, points) -> float:
    """Least centre distance [m] between the core's local path and the timed points, at
    matching times every 10 ms over the path."""
    path = core.coord.path
    assert path is not None
    t = path.t0 + np.linspace(0.0, path.duration, round(path.duration / 0.01) + 1)
    mine = np.array([path.pose_at(float(s))[:2] for s in t])
    other = at(points, t)
    return float(np.min(np.hypot(mine[:, 0] - other[:, 0], mine[:, 1] - other[:, 1])))


def test_the_lowest_robot_waits_for_both_higher_ones_then_plans_clear_of_them() -> None:
    scenario = open_floor()
    safe = scenario.robot("c").params.safe_distance
    c = AgentCore(scenario, "c", timer=lambda: 0.0)
    pose = (0.0, 0.0, 0.0)
    a, b = Other("a", *A_WALK[0][1:]), Other("b", *B_WALK[0][1:])
    assert c.coord.sensed(Observation(T0, pose, (a, b))) == [a, b]  # both in range
    # Going straight on east at full speed would meet A's committed trajectory.
    straight = np.column_stack((0.35 * np.arange(0, 40) * DT, np.zeros(40)))
    ahead = at(A_WALK, T0 + np.arange(0, 40) * DT)
    assert np.min(np.hypot(*(straight - ahead).T)) < safe

    out = c.step(Observation(T0, pose, (a, b)))
    assert out.mode == "wait" and (out.vx, out.vy) == (0.0, 0.0)  # nobody has broadcast
    t = T0 + DT
    out = c.step(Observation(t, pose, (a, b), {"a": broadcast("a", 0, A_WALK, t)}))
    assert out.mode == "wait" and (out.vx, out.vy) == (0.0, 0.0)  # B has not broadcast yet
    t += DT
    states = {"a": broadcast("a", 0, A_WALK, t), "b": broadcast("b", 1, B_WALK, t)}
    out = c.step(Observation(t, pose, (a, b), states))
    assert out.mode == "local" and out.trajectory  # planned, and broadcasting its path
    assert any(e.kind == "replan" and e.data["reason"] == "conflict" for e in out.events)
    assert least_gap(c, A_WALK) >= safe - 1e-9
    assert least_gap(c, B_WALK) >= safe - 1e-9
    # What C broadcasts is that path, at the same times.
    path = c.coord.path
    for tk, x, y in out.trajectory:
        assert (x, y) == pytest.approx(path.pose_at(tk)[:2], abs=1e-9)


def test_a_higher_robot_out_of_sensing_range_is_not_waited_for() -> None:
    scenario = open_floor()
    c = AgentCore(scenario, "c", timer=lambda: 0.0)
    pose = (0.0, 0.0, 0.0)
    a = Other("a", *A_WALK[0][1:])
    b = Other("b", -1.6, -0.7)  # 1.75 m away: beyond the sensing radius (edge rule)
    assert c.coord.sensed(Observation(T0, pose, (a, b))) == [a]
    out = c.step(Observation(T0, pose, (a, b)))
    assert out.mode == "wait"  # for A
    t = T0 + DT
    out = c.step(Observation(t, pose, (a, b), {"a": broadcast("a", 0, A_WALK, t)}))
    assert out.mode == "local" and out.trajectory  # B's broadcast never came: not needed
    assert least_gap(c, A_WALK) >= scenario.robot("c").params.safe_distance - 1e-9


def test_the_middle_robot_waits_for_the_highest_only_and_plans_clear_of_it() -> None:
    """B senses A (higher) and C (lower): it waits for A alone, and C, broadcasting and so
    cooperating, gives way to it rather than being an obstacle of its path."""
    scenario = open_floor()
    b = AgentCore(scenario, "b", timer=lambda: 0.0)
    pose = (-0.6, -0.7, 0.0)
    a, c = Other("a", -0.1, 0.1), Other("c", 0.0, 0.0)
    a_walk = walk((-0.1, 0.1), (-0.3, -0.1))  # A heads toward B
    assert {o.id for o in b.coord.sensed(Observation(T0, pose, (a, c)))} == {"a", "c"}
    c_state = RobotState(T0, 1, "c", 0.0, 0.0, 0.0, "R18", "wait", 2)
    out = b.step(Observation(T0, pose, (a, c), {"c": c_state}))
    assert out.mode == "wait"  # C's broadcast is not what it waits for
    t = T0 + DT
    states = {"a": broadcast("a", 0, a_walk, t), "c": c_state}
    out = b.step(Observation(t, pose, (a, c), states))
    assert out.mode == "local" and out.trajectory
    assert least_gap(b, a_walk) >= scenario.robot("b").params.safe_distance - 1e-9
    obstacles = b.coord._obstacles(Observation(t, pose, (a, c), states), [a, c])
    assert [o.id for o in obstacles] == ["a"]
    assert math.isclose(obstacles[0].clearance, scenario.robot("b").params.safe_distance)


def test_the_robot_with_the_right_of_way_is_not_held_back_by_one_that_yields_to_it() -> None:
    """A (priority 0, in R26 on its way south to R12) senses C (priority 2) 0.75 m to its
    east, beside its way. With C's fresh broadcast, A's safety filter assumes that C does not
    come at it (C yields and its own filter keeps its half of the barrier, with the full
    assumed speed): A drives on south unchanged, and may even close in on C. Without the
    broadcast C is an uncooperative body and A must back off; C straight ahead on A's way
    keeps the assumed speed too (it may have nowhere to go). C always assumes that A may
    come at it."""
    scenario = open_floor()
    a, c = AgentCore(scenario, "a", timer=lambda: 0.0), AgentCore(scenario, "c")
    pose_a, pose_c = (1.0, 1.0, -math.pi / 2), (1.75, 1.0, 0.0)  # A faces south
    c_state = RobotState(T0, 100, "c", *pose_c, "R27", "navigate", 2, ())
    a_state = RobotState(T0, 100, "a", *pose_a, "R26", "navigate", 0, ())
    beside, ahead = Other("c", 1.75, 1.0), Other("c", 1.0, 0.25)
    [yielding] = a.bodies_in_range(pose_a, (beside,), {"c": c_state})
    [silent] = a.bodies_in_range(pose_a, (beside,), {})
    [in_the_way] = a.bodies_in_range(pose_a, (ahead,), {"c": c_state})
    [right_of_way] = c.bodies_in_range(pose_c, (Other("a", 1.0, 1.0),), {"a": a_state})
    assert yielding.max_speed == 0.0
    assert silent.max_speed is None and in_the_way.max_speed is None
    assert right_of_way.max_speed is None
    south, toward_c = (0.35, 0.0, 0.0), (0.0, 0.35, 0.0)  # body frame: +y is east
    assert a.shield.solve(pose_a, south, [yielding]).status is FilterStatus.PASS
    assert a.shield.solve(pose_a, south, [silent]).status is FilterStatus.FILTERED
    assert a.shield.solve(pose_a, toward_c, [yielding]).command.vy >= 0.25
    assert a.shield.solve(pose_a, toward_c, [silent]).command.vy < 0.0
    assert c.shield.solve(pose_c, (-0.35, 0.0, 0.0), [right_of_way]).command.vx > 0.0
