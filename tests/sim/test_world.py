"""The simulated world: kinematics, saturation, watchdog, e-stop, people, collisions."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from protocol.scenario import load_scenario, parse_scenario
from sim.humans import PERSONAL_SPACE, PathFollower
from sim.world import World

DT = 0.01


def scenario_with(humans: list | None = None, robots: list | None = None, **sim):
    doc = {
        "name": "w",
        "workspace": {"rows": 5, "cols": 6, "origin": "R15"},
        "robots": robots
        or [
            {"id": "rosie0", "start": "R13", "task": "[]<> R8"},
            {"id": "rosie1", "start": "R17", "task": "[]<> R8"},
        ],
    }
    if humans:
        doc["humans"] = humans
    if sim:
        doc["sim"] = sim
    return parse_scenario(yaml.safe_load(yaml.safe_dump(doc)), "w.yaml")


def run(world: World, seconds: float, command=None) -> None:
    for _ in range(round(seconds / DT)):
        if command is not None:
            world.set_command(*command, t=world.t)
        world.step(DT)


def test_robots_start_at_region_centres_facing_x() -> None:
    world = World.from_scenario(load_scenario("exp1_local"))
    assert world.true_pose("rosie0") == (-2.0, -1.0, 0.0)
    assert world.true_pose("rosie1") == (2.0, 1.0, 0.0)


def test_command_integrates_and_saturates() -> None:
    world = World.from_scenario(scenario_with())
    run(world, 1.0, ("rosie0", 1.0, 0.0, 0.0))  # asks for 1 m/s, gets v_max
    x, y, th = world.true_pose("rosie0")
    assert x == pytest.approx(-2.0 + 0.35, abs=1e-9) and y == pytest.approx(0.0) and th == 0.0
    run(world, 2.0, ("rosie0", 0.0, 0.0, 5.0))  # rotation saturates at w_max
    assert world.true_pose("rosie0")[2] == pytest.approx(0.7, abs=1e-9)


def test_watchdog_stops_a_robot_without_fresh_commands() -> None:
    world = World.from_scenario(scenario_with())
    world.set_command("rosie0", 0.3, 0.0, 0.0, t=world.t)
    run(world, 1.0)
    x_after = world.true_pose("rosie0")[0]
    # Moves for the watchdog's 0.3 s only, then stops.
    assert x_after == pytest.approx(-2.0 + 0.3 * 0.3, abs=0.3 * DT + 1e-9)
    assert world.command_age("rosie0") > world.watchdog


def test_each_watchdog_stop_is_recorded_once_with_the_last_command_time() -> None:
    world = World.from_scenario(scenario_with())
    run(world, 0.5)
    assert world.watchdog_stops == []  # never commanded: nothing was stopped
    world.set_command("rosie0", 0.3, 0.0, 0.0, t=world.t)
    run(world, 1.0)
    [(robot, t, last)] = world.watchdog_stops
    assert robot == "rosie0" and last == pytest.approx(0.5)
    assert world.watchdog < t - last <= world.watchdog + DT + 1e-9
    world.watchdog_stops.clear()
    run(world, 1.0, ("rosie0", 0.3, 0.0, 0.0))  # commanded again: moving, no stop
    assert world.watchdog_stops == []
    run(world, 1.0)
    assert [s[0] for s in world.watchdog_stops] == ["rosie0"]


def test_estop_zeroes_every_command() -> None:
    world = World.from_scenario(scenario_with())
    world.estop = True
    run(world, 0.5, ("rosie0", 0.3, 0.3, 0.3))
    assert world.true_pose("rosie0") == (-2.0, 0.0, 0.0)
    world.estop = False
    run(world, 0.5, ("rosie0", 0.3, 0.0, 0.0))
    assert world.true_pose("rosie0")[0] > -2.0


def test_collision_onsets_are_counted_once() -> None:
    world = World.from_scenario(
        scenario_with(robots=[
            {"id": "a", "start": "R15", "task": "x"},
            {"id": "b", "start": "R16", "task": "x"},
        ])
    )  # fmt: skip
    collisions = []
    for _ in range(400):  # a drives into b and stays pressed against it
        world.set_command("a", 0.35, 0.0, 0.0, t=world.t)
        collisions += world.step(DT)
    assert len(collisions) == 1 and world.stats.collisions == 1
    c = collisions[0]
    assert {c.a, c.b} == {"a", "b"} and c.distance < 0.55
    assert world.stats.min_robot_robot < 0.55


def test_scripted_person_follows_path_blindly() -> None:
    path = [[-2.0, 0.0, 0.0], [2.0, 0.0, 4.0]]
    world = World.from_scenario(scenario_with(humans=[{"id": "h", "path": path}]))
    run(world, 2.0)
    assert world.poses()[-1].x == pytest.approx(0.0, abs=1e-6)
    run(world, 5.0)
    assert world.poses()[-1].x == pytest.approx(2.0)  # stands at the last point
    walker = PathFollower(((0.0, 0.0, 1.0), (1.0, 0.0, 2.0)), 0.25)
    assert walker.at(0.0) == (0.0, 0.0) and walker.at(1.5) == (0.5, 0.0)


def _least_gap(world: World, seconds: float, human: int = -1) -> float:
    """[m] the least gap between a person's disc and a (standing) robot's over the walk,
    checking that the person stays inside the workspace."""
    xmin, ymin, xmax, ymax = world_bounds = WORKSPACE_BOUNDS
    del world_bounds
    least = math.inf
    person = world.humans[human]
    for _ in range(round(seconds / DT)):
        world.step(DT)
        hx, hy = person.position()
        assert xmin <= hx <= xmax and ymin <= hy <= ymax
        for i, rid in enumerate(world.robot_ids):
            rx, ry, _ = world.true_pose(rid)
            gap = math.hypot(hx - rx, hy - ry) - person.radius - world.radii[i]
            least = min(least, gap)
    return least


WORKSPACE_BOUNDS = (-2.5, -2.5, 3.5, 2.5)  # scenario_with's 5 x 6 grid around R15


def test_a_polite_walker_keeps_personal_space_an_oblivious_one_does_not() -> None:
    """Issue 14: people do not stop for robots unless told to. A polite random walker
    (``yields: true``) never comes closer to a standing robot than its personal space; the
    default one walks into them (the same walk, the same seed)."""
    polite = World.from_scenario(
        scenario_with(
            humans=[{"id": "h", "random_walk": {"speed": 0.8, "seed": 5, "yields": True}}]
        )
    )
    assert _least_gap(polite, 60.0) >= PERSONAL_SPACE - 0.8 * DT  # one step of overshoot
    assert polite.stats.collisions == 0
    oblivious = World.from_scenario(
        scenario_with(humans=[{"id": "h", "random_walk": {"speed": 0.8, "seed": 5}}])
    )
    assert _least_gap(oblivious, 60.0) < 0.0  # it walked into a robot
    assert oblivious.stats.collisions > 0


def test_social_force_walkers_walk_their_goals_avoiding_each_other_not_robots() -> None:
    """Two people walking head-on along the same row between the same two regions pass each
    other without touching, reach their goals in turn, stay inside; they walk through a
    robot standing in their way unless ``avoid_robots``."""
    crowd = [
        {"id": "p0", "social_force": {"goals": ["R18", "R13"], "speed": 1.0, "start": "R13"}},
        {"id": "p1", "social_force": {"goals": ["R13", "R18"], "speed": 1.0, "start": "R18"}},
    ]
    robot_in_the_way = [{"id": "rosie0", "start": "R15", "task": "[]<> R8"}]
    world = World.from_scenario(scenario_with(humans=crowd, robots=robot_in_the_way))
    p0, p1 = world.humans
    least_people, arrivals = math.inf, 0
    goal = p0.goal
    for _ in range(round(20.0 / DT)):
        world.step(DT)
        (x0, y0), (x1, y1) = p0.position(), p1.position()
        least_people = min(least_people, math.hypot(x0 - x1, y0 - y1))
        if p0.goal != goal:
            arrivals, goal = arrivals + 1, p0.goal
    assert least_people > p0.radius + p1.radius  # they never touched
    assert arrivals >= 2  # there and back again
    assert world.stats.collisions > 0  # through the robot in R15: they do not yield to it
    careful = [dict(c, social_force={**c["social_force"], "avoid_robots": True}) for c in crowd]
    world = World.from_scenario(scenario_with(humans=careful, robots=robot_in_the_way))
    assert _least_gap(world, 20.0, 0) > 0.0 and world.stats.collisions == 0


def test_same_seed_same_world_different_seed_different_walk() -> None:
    s = scenario_with(
        humans=[{"id": "h", "random_walk": {"speed": 0.8, "seed": 1}}], pose_noise=0.01
    )
    a, b, c = World.from_scenario(s), World.from_scenario(s), World.from_scenario(s, seed=9)
    for w in (a, b, c):
        run(w, 5.0)
    assert a.poses() == b.poses()
    assert a.poses() != c.poses()


def test_slipping_wheels_err_by_the_stated_fraction_and_never_move_a_stopped_robot() -> None:
    """sim.slip 0.05: the velocity the wheels deliver errs by 5 % of the commanded speed
    (standard deviation, per axis), correlated over sim.slip_time; no command, no motion;
    the same seed, the same drive (the seed is fixed: the figures below are not by chance)."""
    s = scenario_with(slip=0.05, slip_time=1.0)
    world, again = World.from_scenario(s), World.from_scenario(s)
    v, steps = 0.3, 12_000  # 120 s at 0.3 m/s along world x (rosie0 faces +x)
    start = world.states.copy()
    track, track_again = np.empty((steps, 2)), np.empty((steps, 2))
    for k in range(steps):
        for w in (world, again):
            w.set_command("rosie0", v, 0.0, 0.0, t=w.t)
            w.step(DT)
        track[k], track_again[k] = world.states[0, :2], again.states[0, :2]
    np.testing.assert_array_equal(track, track_again)
    # the delivered velocity, step by step, minus the command: the slip error [m/s]
    err = np.diff(track, axis=0) / DT - np.array([v, 0.0])
    assert np.std(err[:, 0]) / v == pytest.approx(0.05, rel=0.25)
    assert np.std(err[:, 1]) / v == pytest.approx(0.05, rel=0.25)
    lag = round(1.0 / DT)  # one correlation time: exp(-1) = 0.37
    rho = np.corrcoef(err[:-lag, 1], err[lag:, 1])[0, 1]
    assert 0.2 < rho < 0.55, rho
    np.testing.assert_array_equal(world.states[1], start[1])  # rosie1, never commanded


def test_slip_leaves_the_people_and_the_mocap_noise_as_they_were() -> None:
    walker = [{"id": "h", "random_walk": {"speed": 0.8, "seed": 1}}]
    slipping = World.from_scenario(scenario_with(humans=walker, slip=0.05, pose_noise=0.01))
    exact = World.from_scenario(scenario_with(humans=walker, pose_noise=0.01))
    for w in (slipping, exact):
        run(w, 2.0, ("rosie0", 0.3, 0.0, 0.0))
    assert slipping.true_pose("rosie0") != exact.true_pose("rosie0")
    assert slipping.poses()[1:] == exact.poses()[1:]  # rosie1 (still) and the walker


def test_dropouts_and_outages_report_untracked_nan() -> None:
    world = World.from_scenario(scenario_with(dropout=1.0))
    assert all(not p.tracked and math.isnan(p.x) for p in world.poses())
    world = World.from_scenario(scenario_with())
    world.outages = (("rosie0", 1.0, 1.0),)
    run(world, 1.5)
    poses = {p.body: p for p in world.poses()}
    assert not poses["rosie0"].tracked and poses["rosie1"].tracked
    run(world, 1.0)
    assert world.poses()[0].tracked


def test_batch_step_is_allocation_stable() -> None:
    world = World.from_scenario(scenario_with())
    buffers = (id(world.states), id(world._next))
    world.step(DT)
    world.step(DT)
    assert {id(world.states), id(world._next)} == set(buffers)
    assert np.all(np.isfinite(world.states))
