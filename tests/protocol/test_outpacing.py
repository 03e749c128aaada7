"""Which robots a person who does not stop for robots can walk into whatever they do."""

from __future__ import annotations

from dataclasses import replace

import pytest

from protocol.outpacing import outpaced, walking_speed
from protocol.scenario import load_scenario


def with_sensing(scenario, radius: float):
    robots = tuple(
        replace(r, params=replace(r.params, sensing_radius=radius)) for r in scenario.robots
    )
    return replace(scenario, robots=robots)


def test_the_crowds_people_outpace_every_robot_at_the_shipped_sensing_radius() -> None:
    """0.5 m/s people, robots of 0.35 m/s sensing 0.8 m (edge rule) at 10 Hz: a person
    walking straight at a robot is sensed 1.05 m away, 1.05 s before contact (0.525 m, the
    two radii), and the robot steps 0.35 * 0.95 = 0.33 m aside of the 0.525 m it needs."""
    scenario = load_scenario("encounters/crowd_commfree")
    pairs = outpaced(scenario)
    assert {(p.robot, p.human) for p in pairs} == {
        (r, h) for r in ("r0", "r1", "r2", "r3") for h in ("p0", "p1")
    }
    p = pairs[0]
    assert p.speed == 0.5 and p.need == pytest.approx(0.525)
    assert p.warning == pytest.approx(1.05)
    assert p.reach == pytest.approx(0.35 * 0.95)
    # the sensing radius it names is the least that gives the robot the time
    assert p.sensing_needed == pytest.approx(0.525 + 0.5 * (0.525 / 0.35 + 0.1) - 0.25)
    assert not outpaced(with_sensing(scenario, p.sensing_needed + 1e-6))
    assert outpaced(with_sensing(scenario, p.sensing_needed - 0.01))
    assert "robot r0 cannot step out of the way of p0" in p.message()
    assert "a sensing radius of 1.08 m would give it the time" in p.message()


def test_people_who_yield_to_robots_outpace_nobody() -> None:
    scenario = load_scenario("encounters/crowd_commfree")
    polite = tuple(
        replace(h, social_force=replace(h.social_force, avoid_robots=True)) for h in scenario.humans
    )
    assert walking_speed(polite[0]) is None
    assert not outpaced(replace(scenario, humans=polite))


def test_a_scripted_walk_counts_at_its_fastest_leg() -> None:
    # the walker: 0.5 m/s at the robot, then 4 s for the last (1, 3) m leg off the floor
    person = load_scenario("encounters/walker_at_robot").humans[0]
    assert walking_speed(person) == pytest.approx((1.0 + 9.0) ** 0.5 / 4.0)
