"""Giving way in place to a body that crosses the robot's way (`agents.replan.crossing`)."""

from __future__ import annotations

import math

import pytest

from agents.replan.crossing import CrossingBody, closest_approach, crossing_verdict

V = 0.35  # [m/s] the robot drives on east (+x) at this speed
CLEAR = 0.75  # [m] safe distance 0.6 plus the evasion margin
HORIZON = 3.0


def verdict(*bodies: CrossingBody) -> str:
    return crossing_verdict(0.0, 0.0, V, 0.0, bodies, CLEAR, HORIZON)


def test_closest_approach_of_two_bodies_passing_each_other() -> None:
    # 2 m apart along x, closing at 1 m/s, offset 0.5 m: least distance 0.5 m after 2 s
    assert closest_approach(-2.0, 0.5, 1.0, 0.0, 5.0) == pytest.approx(0.5)
    # the same within 1 s: still 1 m short of the closest point
    assert closest_approach(-2.0, 0.5, 1.0, 0.0, 1.0) == pytest.approx(math.hypot(1.0, 0.5))
    # moving apart: now is the closest
    assert closest_approach(2.0, 0.5, 1.0, 0.0, 5.0) == pytest.approx(math.hypot(2.0, 0.5))
    assert closest_approach(0.3, 0.4, 0.0, 0.0, 5.0) == pytest.approx(0.5)


def test_a_body_about_to_cross_our_way_ahead_is_waited_for() -> None:
    # It drives north across our way 1 m ahead: driving on we meet it there in about 3 s,
    # standing still it passes 1 m in front of us.
    assert verdict(CrossingBody(1.0, -1.0, 0.0, V)) == "hold"


def test_once_it_has_crossed_we_drive_on() -> None:
    assert verdict(CrossingBody(1.0, 0.8, 0.0, V)) == "go"


def test_a_body_that_comes_at_us_is_no_reason_to_stand_still() -> None:
    assert verdict(CrossingBody(1.5, 0.0, -V, 0.0)) == "neither"
    # nor one that crosses so close in front that it would brush us standing still
    assert verdict(CrossingBody(0.5, -1.0, 0.0, V)) == "neither"


def test_a_body_standing_in_our_way_needs_a_detour_not_a_wait() -> None:
    assert verdict(CrossingBody(1.2, 0.0, 0.0, 0.0)) == "neither"
    assert verdict(CrossingBody(1.2, 0.0, 0.05, 0.0)) == "neither"  # as good as standing


def test_one_body_coming_at_us_outweighs_one_crossing() -> None:
    crossing, oncoming = CrossingBody(1.0, -1.0, 0.0, V), CrossingBody(1.5, 0.0, -V, 0.0)
    assert verdict(crossing, oncoming) == "neither"
    assert verdict(crossing, CrossingBody(-2.0, 2.0, 0.0, 0.0)) == "hold"  # far off: no matter


def test_nobody_to_keep_clear_of_means_go() -> None:
    assert verdict() == "go"
