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


def test_random_walker_stays_inside_and_keeps_personal_space() -> None:
    s = scenario_with(humans=[{"id": "h", "random_walk": {"speed": 0.8, "seed": 5}}])
    world = World.from_scenario(s)
    xmin, ymin, xmax, ymax = s.workspace.bounds
    least = math.inf
    for _ in range(6000):
        world.step(DT)
        hx, hy = world.poses()[-1].x, world.poses()[-1].y
        assert xmin <= hx <= xmax and ymin <= hy <= ymax
        for rid in world.robot_ids:
            rx, ry, _ = world.true_pose(rid)
            least = min(least, math.hypot(hx - rx, hy - ry))
    assert least > 0.25 + 0.275  # never walked into a (standing) robot
    assert world.stats.collisions == 0
    assert PERSONAL_SPACE > 0


def test_same_seed_same_world_different_seed_different_walk() -> None:
    s = scenario_with(
        humans=[{"id": "h", "random_walk": {"speed": 0.8, "seed": 1}}], pose_noise=0.01
    )
    a, b, c = World.from_scenario(s), World.from_scenario(s), World.from_scenario(s, seed=9)
    for w in (a, b, c):
        run(w, 5.0)
    assert a.poses() == b.poses()
    assert a.poses() != c.poses()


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
