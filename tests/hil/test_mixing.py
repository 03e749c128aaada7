"""The mixed-initiative law (hil/mixing.py) against its definition (thesis 5.3)."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.control.safety_filter import Body, SafetyFilter
from hil.errors import MixingInputError, MixingSettingsError
from hil.mixing import (
    HumanStatus,
    MixedInitiative,
    MixingSettings,
    authority,
    blend,
    obstacle_distance,
    rho,
)
from protocol.messages import Event, Teleop, decode, encode
from protocol.scenario import Scenario, ScenarioError, load_scenario
from protocol.workspace import Workspace

D_S, EPS = 0.6, 0.4  # [m] the scenario defaults (HilParams)
R = 0.275  # [m] Rosie radius
NOW = 100.0  # [s]


@pytest.fixture(scope="module")
def exp3() -> Scenario:
    return load_scenario("exp3_hil_one")


@pytest.fixture(scope="module")
def law(exp3: Scenario) -> MixedInitiative:
    return MixedInitiative.from_scenario(exp3, "rosie1")


def teleop(vx=0.4, vy=0.0, w=0.0, *, t=NOW, deadman=True, robot="rosie1") -> Teleop:
    return Teleop(t=t, seq=0, robot=robot, vx=vx, vy=vy, w=w, deadman=deadman)


def robot_at_gap(x: float, y: float, gap: float, radius: float = R) -> Body:
    """A body to the left of (x, y) whose disc is ``gap`` [m] from a Rosie's disc there."""
    return Body(x - (gap + R + radius), y, radius, id="rosie0")


# -- the scalar law --------------------------------------------------------------------------


def test_rho() -> None:
    assert rho(0.0) == 0.0 and rho(-1.0) == 0.0
    assert rho(1.0) == pytest.approx(math.exp(-1.0))
    assert rho(math.inf) == 1.0


@given(d=st.floats(-10.0, D_S))
def test_authority_is_zero_within_d_s(d: float) -> None:
    assert authority(d, D_S, EPS) == 0.0


@given(d=st.floats(D_S + EPS, 1e6))
def test_authority_is_one_beyond_d_s_plus_eps(d: float) -> None:
    assert authority(d, D_S, EPS) == 1.0


def test_authority_is_one_at_infinity_and_one_half_mid_buffer() -> None:
    assert authority(math.inf, D_S, EPS) == 1.0
    assert authority(D_S + EPS / 2, D_S, EPS) == pytest.approx(0.5)


@given(a=st.floats(D_S, D_S + EPS), b=st.floats(D_S, D_S + EPS))
def test_authority_is_monotone_in_between(a: float, b: float) -> None:
    lo, hi = min(a, b), max(a, b)
    assert 0.0 <= authority(lo, D_S, EPS) <= authority(hi, D_S, EPS) <= 1.0


def test_authority_is_strictly_increasing_inside_the_buffer() -> None:
    values = [authority(D_S + EPS * k / 100, D_S, EPS) for k in range(10, 91)]
    assert all(b > a for a, b in itertools.pairwise(values))


def test_authority_rejects_nan() -> None:
    with pytest.raises(MixingInputError):
        authority(math.nan, D_S, EPS)


def test_blend_modes() -> None:
    assert blend(0.2, 0.9) == 0.2
    assert blend(0.2, 0.9, "gmix", 0.5) == pytest.approx(0.55)
    with pytest.raises(MixingSettingsError):
        blend(0.2, 0.9, "max")


# -- kappa through the law ---------------------------------------------------------------------


@pytest.mark.parametrize("gap", [-0.2, 0.0, 0.3, D_S])
def test_kappa_is_zero_within_d_s_of_another_robot(law: MixedInitiative, gap: float) -> None:
    mix = law.step(NOW, (0.0, 0.0, 0.0), (0.1, 0.0, 0.0), teleop(), [robot_at_gap(0, 0, gap)])
    assert mix.d_o == pytest.approx(gap)
    assert mix.kappa == 0.0 and mix.kappa_o == 0.0
    assert mix.command == (0.1, 0.0, 0.0)  # the human is ignored
    assert mix.source == "auto"


@pytest.mark.parametrize("gap", [D_S + EPS, D_S + EPS + 0.01, 2.0])
def test_kappa_is_one_beyond_d_s_plus_eps_of_another_robot(
    law: MixedInitiative, gap: float
) -> None:
    mix = law.step(NOW, (0.0, 0.0, 0.0), (0.1, 0.0, 0.0), teleop(), [robot_at_gap(0, 0, gap)])
    assert mix.kappa == 1.0


def test_kappa_uses_the_gap_to_a_person(law: MixedInitiative) -> None:
    person = Body(-(R + 0.25 + 0.5), 0.0, 0.25, is_human=True, id="human0")
    mix = law.step(NOW, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), teleop(), [person])
    assert mix.d_o == pytest.approx(0.5)
    assert mix.kappa == 0.0  # a centre distance of 1.025 m: within d_s as a gap


def test_kappa_is_monotone_as_a_robot_approaches(law: MixedInitiative) -> None:
    kappas = [
        law.step(NOW, (0, 0, 0), (0, 0, 0), teleop(), [robot_at_gap(0, 0, g / 100)]).kappa
        for g in range(150, -1, -5)
    ]
    assert kappas[0] == 1.0 and kappas[-1] == 0.0
    assert all(b <= a for a, b in itertools.pairwise(kappas))


def test_kappa_is_zero_within_d_s_of_a_trap_and_one_beyond(law: MixedInitiative) -> None:
    # R17 spans x in [1.5, 2.5], y in [-0.5, 0.5]; the robot on y = 0 left of it.
    for x, expected in ((1.5 - 0.0, 0.0), (1.5 - 0.3, 0.0), (1.5 - D_S, 0.0), (0.5, 1.0)):
        mix = law.step(NOW, (x, 0.0, 0.0), (0, 0, 0), teleop(), traps=["R17"])
        assert mix.kappa_t == expected, x
        assert mix.kappa == expected
    inside = law.step(NOW, (2.0, 0.0, 0.0), (0, 0, 0), teleop(), traps=["R17"])
    assert inside.d_t == 0.0 and inside.kappa == 0.0


def test_kappa_is_zero_within_d_s_of_a_blocked_region() -> None:
    ws = Workspace(5, 6, 1.0, "R15", blocked=frozenset({"R16"}))  # R16: x in [0.5, 1.5]
    law = MixedInitiative(MixingSettings(), ws)
    near = law.step(NOW, (0.5 - R - 0.3, 0.0, 0.0), (0, 0, 0), teleop())
    assert near.d_o == pytest.approx(0.3) and near.kappa == 0.0
    far = law.step(NOW, (-1.5, -1.0, 0.0), (0, 0, 0), teleop())
    assert far.kappa == 1.0


def test_a_trap_two_regions_away_still_lowers_kappa(law: MixedInitiative) -> None:
    """The robot is in R16 near its left edge: R15 (free) is the region closest to it, the
    trap R17 the one after. ltl_automaton_hil_mic checks only the closest region, so it
    would give the human full authority; every trap counts here."""
    x, y = 0.7, 0.0  # R16 spans x in [0.5, 1.5]; R15 is 0.2 m away, R17 0.8 m
    ws = law.workspace
    assert ws.region_at(x, y) == "R16"
    closest_other = min(
        (r for r in ws.regions if r != "R16"), key=lambda r: ws.distance_to_box(r, x, y)
    )
    assert closest_other == "R15"
    mix = law.step(NOW, (x, y, 0.0), (0, 0, 0), teleop(), traps=["R17"])
    assert mix.d_t == pytest.approx(0.8)
    assert 0.0 < mix.kappa < 1.0
    assert mix.kappa == pytest.approx(authority(0.8, D_S, EPS)) == pytest.approx(0.5)


def test_a_diagonal_trap_behind_two_free_neighbours_gives_no_authority(
    law: MixedInitiative,
) -> None:
    # Near R15's top-right corner: R16 and R21 are closest (0.05 m), the trap R22 0.07 m.
    mix = law.step(NOW, (0.45, 0.45, 0.0), (0, 0, 0), teleop(), traps=["R22"])
    assert mix.d_t == pytest.approx(math.hypot(0.05, 0.05))
    assert mix.kappa == 0.0


def test_every_trap_region_counts_not_only_the_first(law: MixedInitiative) -> None:
    one = law.step(NOW, (0.7, 0.0, 0.0), (0, 0, 0), teleop(), traps=["R17"])
    many = law.step(NOW, (0.7, 0.0, 0.0), (0, 0, 0), teleop(), traps=["R1", "R30", "R17", "R13"])
    assert many.d_t == one.d_t and many.kappa == one.kappa


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-2.5, 3.5),
    y=st.floats(-2.5, 2.5),
    traps=st.lists(st.integers(1, 30), min_size=1, max_size=6, unique=True),
)
def test_kappa_t_is_the_minimum_over_single_traps(
    law: MixedInitiative, x: float, y: float, traps: list[int]
) -> None:
    names = [f"R{i}" for i in traps]
    together = law.step(NOW, (x, y, 0.0), (0, 0, 0), None, traps=names).kappa_t
    singles = [law.step(NOW, (x, y, 0.0), (0, 0, 0), None, traps=[n]).kappa_t for n in names]
    assert together == min(singles)


def test_traps_as_boxes_equal_traps_as_names(law: MixedInitiative) -> None:
    box = law.workspace.box("R17")
    a = law.step(NOW, (0.7, 0.0, 0.0), (0, 0, 0), teleop(), traps=["R17"])
    b = law.step(NOW, (0.7, 0.0, 0.0), (0, 0, 0), teleop(), traps=[box])
    assert a == b


def test_gmix_leaves_the_human_g_mix_of_authority_next_to_a_trap(exp3: Scenario) -> None:
    """Why min is the default: with the thesis' blend the human keeps G_mix next to a trap
    (and 1 - G_mix next to an obstacle)."""
    for g_mix in (0.3, 0.5, 0.8):
        gmix = MixedInitiative(
            MixingSettings(blend="gmix", g_mix=g_mix, robot="rosie1"), exp3.workspace
        )
        safe = MixedInitiative(MixingSettings(robot="rosie1"), exp3.workspace)
        at_trap = ((1.5, 0.0, 0.0), (0, 0, 0), teleop(), (), ["R17"])
        assert gmix.step(NOW, *at_trap).kappa == pytest.approx(g_mix)
        assert safe.step(NOW, *at_trap).kappa == 0.0
        at_robot = ((0.0, 0.0, 0.0), (0, 0, 0), teleop(), [robot_at_gap(0, 0, 0.1)], ())
        assert gmix.step(NOW, *at_robot).kappa == pytest.approx(1.0 - g_mix)
        assert safe.step(NOW, *at_robot).kappa == 0.0


def _push_toward_trap(law: MixedInitiative, seconds: float = 30.0) -> float:
    """The robot starts 1.5 m left of R17 and the human pushes it right at 0.5 m/s with no
    autonomous command, at 10 Hz; returns the smallest distance to R17 reached [m]."""
    x, dt, least = 0.0, 0.1, math.inf
    for k in range(int(seconds / dt)):
        mix = law.step(k * dt, (x, 0.0, 0.0), (0, 0, 0), teleop(0.5, t=k * dt), traps=["R17"])
        x += dt * mix.command[0]
        least = min(least, law.distances(x, 0.0, traps=["R17"])[1])
    return least


def test_the_human_alone_cannot_push_closer_than_d_s_to_a_trap(exp3: Scenario) -> None:
    safe = MixedInitiative(MixingSettings(robot="rosie1"), exp3.workspace)
    assert _push_toward_trap(safe) > D_S
    gmix = MixedInitiative(MixingSettings(blend="gmix", robot="rosie1"), exp3.workspace)
    assert _push_toward_trap(gmix) == 0.0  # with G_mix = 0.5 the human drives into R17


@settings(max_examples=40, deadline=None)
@given(start=st.floats(D_S, 3.0), speed=st.floats(0.05, 0.5), dt=st.floats(0.01, 0.1))
def test_the_human_alone_cannot_push_within_d_s_of_a_robot(
    law: MixedInitiative, start: float, speed: float, dt: float
) -> None:
    """Discrete time: kappa(d) * v * dt < d - d_s, so the gap never drops below d_s."""
    other = Body(0.0, 0.0, R, id="rosie0")
    x = start + 2 * R  # on the x axis, gap = start
    for k in range(int(20.0 / dt)):
        mix = law.step(k * dt, (x, 0.0, 0.0), (0, 0, 0), teleop(-speed, t=k * dt), [other])
        x += dt * mix.command[0]
        assert x - 2 * R >= D_S - 1e-12


# -- free space, additive authority, saturation ------------------------------------------------


def test_free_space_gives_full_authority_and_the_plain_sum(law: MixedInitiative) -> None:
    u_r, u_h = (0.2, -0.1, 0.05), (0.3, 0.25, -0.4)
    mix = law.step(NOW, (0.0, 0.0, 0.0), u_r, teleop(*u_h), [robot_at_gap(0, 0, 2.0)], ["R30"])
    assert mix.kappa == mix.kappa_o == mix.kappa_t == 1.0
    assert mix.command == (0.2 + 0.3, -0.1 + 0.25, 0.05 - 0.4)
    assert mix.u_r == u_r and mix.u_h == u_h and mix.human is HumanStatus.ACTIVE
    assert mix.source == "mixed"
    assert mix.human_share == u_h


def test_no_obstacles_at_all_gives_infinite_distances_and_full_authority() -> None:
    law = MixedInitiative(MixingSettings(wall_d_s=None), Workspace(5, 6, 1.0, "R15"))
    mix = law.step(NOW, (0.0, 0.0, 0.0), (0, 0, 0), teleop())
    assert mix.d_o == mix.d_t == mix.d_w == math.inf
    assert mix.kappa == 1.0


def test_the_sum_can_exceed_the_robot_limits_and_the_filter_saturates_it(
    exp3: Scenario, law: MixedInitiative
) -> None:
    mix = law.step(NOW, (0.0, 0.0, 0.0), (0.35, 0.0, 0.35), teleop(0.5, 0.0, 0.8))
    assert mix.command == pytest.approx((0.85, 0.0, 1.15))  # beyond 0.35 m/s and 0.35 rad/s
    spec = exp3.robot("rosie1")
    out = SafetyFilter(spec.params, exp3.safety, 0.1).solve((0, 0, 0), mix.command, [])
    assert tuple(out.command) == pytest.approx((0.35, 0.0, 0.35))


def test_human_input_is_saturated_to_the_human_limits(law: MixedInitiative) -> None:
    mix = law.step(NOW, (0.0, 0.0, 0.0), (0, 0, 0), teleop(2.0, -3.0, 5.0))
    assert mix.u_h == (0.5, -0.5, 0.8)
    assert mix.command == (0.5, -0.5, 0.8)
    mix = law.step(NOW, (0.0, 0.0, 0.0), (0, 0, 0), teleop(-0.7, 0.1, -1.2))
    assert mix.u_h == (-0.5, 0.1, -0.8)


# -- human input: staleness, deadman, addressee -------------------------------------------------


@pytest.mark.parametrize(
    ("message", "status"),
    [
        (None, HumanStatus.NONE),
        (teleop(t=NOW - 0.21), HumanStatus.STALE),
        (teleop(t=NOW - 5.0), HumanStatus.STALE),
        (teleop(t=NOW + 0.5), HumanStatus.FUTURE),
        (teleop(t=1.7e9), HumanStatus.FUTURE),  # a wall-clock stamp on the sim clock
        (teleop(deadman=False), HumanStatus.RELEASED),
        (teleop(robot="rosie2"), HumanStatus.WRONG_ROBOT),
    ],
)
def test_no_input_cases_leave_the_autonomous_command(
    law: MixedInitiative, message: Teleop | None, status: HumanStatus
) -> None:
    u_r = (0.1, 0.2, 0.3)
    mix = law.step(NOW, (0.0, 0.0, 0.0), u_r, message)
    assert mix.human is status
    assert mix.u_h == (0.0, 0.0, 0.0)
    assert mix.command == u_r
    assert mix.kappa == 1.0  # still computed, for the plots
    assert mix.source == "auto"


@pytest.mark.parametrize("age", [0.0, 0.1, 0.19, -0.1])
def test_fresh_input_counts(law: MixedInitiative, age: float) -> None:
    mix = law.step(NOW, (0.0, 0.0, 0.0), (0, 0, 0), teleop(0.3, t=NOW - age))
    assert mix.human is HumanStatus.ACTIVE and mix.command[0] == 0.3


# -- the workspace boundary ------------------------------------------------------------------


def test_the_workspace_boundary_is_an_obstacle(law: MixedInitiative) -> None:
    # The workspace spans x in [-2.5, 3.5]: the disc touches the right wall at x = 3.225.
    touching = law.step(NOW, (3.5 - R, 0.0, 0.0), (0, 0, 0), teleop())
    assert touching.d_w == pytest.approx(0.0) and touching.kappa == 0.0
    edge_centre = law.step(NOW, (3.0, 0.0, 0.0), (0, 0, 0), teleop())  # R18's centre
    assert edge_centre.kappa == pytest.approx(authority(0.5 - R, 0.0, EPS))
    assert 0.75 < edge_centre.kappa < 0.8
    inner = law.step(NOW, (0.0, 0.0, 0.0), (0, 0, 0), teleop())
    assert inner.kappa == 1.0
    off = MixedInitiative(MixingSettings(wall_d_s=None), law.workspace)
    assert off.step(NOW, (3.5 - R, 0.0, 0.0), (0, 0, 0), teleop()).kappa == 1.0


# -- distances and inputs ----------------------------------------------------------------------


def test_obstacle_distance_is_the_gap_between_discs() -> None:
    bodies = [Body(1.0, 0.0, 0.25, id="a"), Body(0.0, 2.0, 0.275, id="b")]
    assert obstacle_distance(0.0, 0.0, R, bodies) == pytest.approx(1.0 - R - 0.25)
    assert obstacle_distance(0.0, 0.0, R, bodies, skip_id="a") == pytest.approx(2.0 - 2 * R)
    assert obstacle_distance(0.0, 0.0, R, [Body(math.nan, 0.0, 0.25)]) == 0.0
    assert obstacle_distance(0.0, 0.0, R) == math.inf


def test_the_robot_itself_among_the_bodies_is_skipped(law: MixedInitiative) -> None:
    me = Body(0.0, 0.0, R, id="rosie1")
    assert law.step(NOW, (0.0, 0.0, 0.0), (0, 0, 0), teleop(), [me]).kappa == 1.0


def test_invalid_calls_raise_typed_errors(law: MixedInitiative) -> None:
    with pytest.raises(MixingInputError, match="finite"):
        law.step(NOW, (math.nan, 0.0, 0.0), (0, 0, 0))
    with pytest.raises(MixingInputError, match="u_r"):
        law.step(NOW, (0.0, 0.0, 0.0), (0, math.inf, 0))
    with pytest.raises(MixingInputError, match="R31"):
        law.step(NOW, (0.0, 0.0, 0.0), (0, 0, 0), traps=["R31"])
    with pytest.raises(MixingInputError, match="box"):
        law.step(NOW, (0.0, 0.0, 0.0), (0, 0, 0), traps=[(1.0, 2.0)])


def test_event_data_fits_an_event_message(law: MixedInitiative) -> None:
    mix = law.step(NOW, (0.0, 0.0, 0.0), (0.1, 0, 0), teleop(), traps=["R17"])
    data = mix.event_data()
    assert data["d_o"] is None  # no other body: inf is not a valid event value
    assert data["kappa"] == mix.kappa and data["human"] == "active"
    back = decode(encode(Event(t=NOW, source="rosie1", kind="info", data=data)))
    assert back.data["u"] == tuple(mix.command)


# -- settings ------------------------------------------------------------------------------------


def test_settings_come_from_the_scenario(exp3: Scenario) -> None:
    s = MixingSettings.from_scenario(exp3, "rosie1")
    assert (s.d_s, s.eps, s.v_max, s.w_max, s.blend, s.teleop_timeout) == (
        0.6,
        0.4,
        0.5,
        0.8,
        "min",
        0.2,
    )
    assert s.radius == R and s.robot == "rosie1"


def test_unknown_robot_lists_the_ids(exp3: Scenario) -> None:
    with pytest.raises(ScenarioError, match="rosie0, rosie1, rosie2"):
        MixedInitiative.from_scenario(exp3, "rosie7")


def test_d_s_below_the_filter_clearance_is_refused(exp3: Scenario) -> None:
    from dataclasses import replace

    small = exp3.with_overrides(hil=replace(exp3.hil, d_s=0.04))
    with pytest.raises(MixingSettingsError, match=r"0\.05 m"):
        MixingSettings.from_scenario(small, "rosie1")


@pytest.mark.parametrize(
    "changes",
    [{"d_s": 0.0}, {"eps": -1.0}, {"blend": "max"}, {"g_mix": 1.5}, {"wall_d_s": -0.1}],
)
def test_invalid_settings_are_refused(changes: dict) -> None:
    with pytest.raises(MixingSettingsError):
        MixingSettings(**changes)


def test_every_shipped_scenario_gives_valid_settings_for_every_robot() -> None:
    from protocol.scenario import shipped_scenarios

    for name in shipped_scenarios():
        sc = load_scenario(name)
        for robot in sc.robots:
            MixedInitiative.from_scenario(sc, robot.id)


def test_an_already_checked_twist_counts_as_held_input(law: MixedInitiative) -> None:
    mix = law.step(NOW, (0.0, 0.0, 0.0), (0.1, 0.0, 0.0), (0.9, 0.2, -0.1))
    assert mix.human is HumanStatus.ACTIVE
    assert mix.u_h == (0.5, 0.2, -0.1)  # still clipped to the human limits
    assert mix.command == pytest.approx((0.6, 0.2, -0.1))
    with pytest.raises(MixingInputError, match="teleop"):
        law.step(NOW, (0.0, 0.0, 0.0), (0, 0, 0), (math.nan, 0.0, 0.0))
