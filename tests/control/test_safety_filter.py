"""Safety filter (control barrier function) in closed loop with the exact kinematics, and
against reference solvers."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import osqp
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from agents.control.errors import SettingsError, StateError
from agents.control.kinematics import BodyTwist, body_to_world, world_to_body
from agents.control.safety_filter import Body, FilterStatus, SafetyFilter
from protocol.scenario import Scenario

DT = 0.1


@pytest.fixture
def shield(exp1: Scenario) -> SafetyFilter:
    return SafetyFilter(exp1.defaults, exp1.safety, DT)


# -- pass-through and bounds ----------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(
    vx=st.floats(-0.35, 0.35),
    vy=st.floats(-0.35, 0.35),
    w=st.floats(-0.35, 0.35),
    theta=st.floats(-math.pi, math.pi),
    far=st.floats(0.01, 10.0),
    bearing=st.floats(-math.pi, math.pi),
    rule=st.sampled_from(["edge", "centre"]),
)
def test_an_unobstructed_command_passes_bit_for_bit(
    exp1: Scenario, vx, vy, w, theta, far, bearing, rule
):
    """A body out of the sensing area changes nothing: beyond R of its edge (the default
    rule) or of its centre (``replan.sensing: centre``)."""
    shield = SafetyFilter(exp1.defaults, exp1.safety, DT, sensing_rule=rule)
    radius = 0.275
    out_of_range = exp1.defaults.sensing_radius + (radius if rule == "edge" else 0.0) + far
    body = Body(out_of_range * math.cos(bearing), out_of_range * math.sin(bearing), radius)
    for bodies in ([], [body]):
        out = shield.solve((0.0, 0.0, theta), (vx, vy, w), bodies)
        assert out.status is FilterStatus.PASS and not out.modified
        assert (out.command.vx, out.command.vy, out.command.w) == (vx, vy, w)


def test_the_sensing_rule_decides_when_a_body_is_in_range(exp1: Scenario) -> None:
    """A robot 1.0 m away: its edge is in the 0.8 m sensing area, its centre is not. Under
    the edge rule (the default) it makes a barrier row, under the centre rule none; at
    0.7 m, full speed at it is slowed by either."""
    far, near = Body(1.0, 0.0, 0.275), Body(0.7, 0.0, 0.275)
    at_it = (0.35, 0.35, 0.0)  # 0.49 m/s straight at a body ahead when heading -45 degrees
    pose = (0.0, 0.0, -math.pi / 4)
    edge = SafetyFilter(exp1.defaults, exp1.safety, DT)
    centre = SafetyFilter(exp1.defaults, exp1.safety, DT, sensing_rule="centre")
    assert edge.solve(pose, at_it, [far]).considered == 1
    assert centre.solve(pose, at_it, [far]).considered == 0
    for shield in (edge, centre):
        assert shield.solve(pose, at_it, [near]).status is FilterStatus.FILTERED


def test_a_command_away_from_a_near_body_passes_unchanged(shield: SafetyFilter):
    out = shield.solve((0.0, 0.0, 0.0), (-0.3, 0.05, 0.1), [Body(0.7, 0.0)])
    assert out.status is FilterStatus.PASS and out.command == (-0.3, 0.05, 0.1)
    assert out.considered == 1 and out.min_clearance == pytest.approx(0.1)


@settings(max_examples=300, deadline=None)
@given(
    cmd=st.tuples(*(st.floats(-3.0, 3.0),) * 3),
    theta=st.floats(-math.pi, math.pi),
    bodies=st.lists(
        st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.booleans()), max_size=6
    ),
)
def test_input_bounds_are_never_exceeded(exp1: Scenario, cmd, theta, bodies):
    shield = SafetyFilter(exp1.defaults, exp1.safety, DT)
    out = shield.solve((0.0, 0.0, theta), cmd, [Body(x, y, is_human=h) for x, y, h in bodies])
    assert shield.kin.within_bounds(*out.command, tol=0.0)


def test_saturation_only_and_disabled_filter(exp1: Scenario):
    shield = SafetyFilter(exp1.defaults, exp1.safety, DT)
    out = shield.solve((0.0, 0.0, 0.0), (1.0, -1.0, 0.1))
    assert out.status is FilterStatus.SATURATED and out.command == (0.35, -0.35, 0.1)
    off = SafetyFilter(exp1.defaults, dataclasses.replace(exp1.safety, enabled=False), DT)
    out = off.solve((0.0, 0.0, 0.0), (0.3, 0.0, 0.0), [Body(0.3, 0.0)])
    assert out.status is FilterStatus.PASS and out.command == (0.3, 0.0, 0.0)


def test_assumed_speeds_and_typed_errors(exp1: Scenario, shield: SafetyFilter):
    assert shield.closing_speed(Body(0, 0)) == exp1.safety.other_speed
    assert shield.closing_speed(Body(0, 0, is_human=True)) == exp1.safety.human_speed
    assert shield.closing_speed(Body(0, 0, max_speed=0.1, is_human=True)) == 0.1
    with pytest.raises(StateError):
        shield.solve((0.0, float("nan"), 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(StateError):
        shield.solve((0.0, 0.0, 0.0), (0.0, float("inf"), 0.0))
    with pytest.raises(StateError):
        shield.solve((0.0, 0.0, 0.0), (0.1, 0.0, 0.0), [Body(float("nan"), 0.0)])
    with pytest.raises(SettingsError):
        SafetyFilter(exp1.defaults, dataclasses.replace(exp1.safety, alpha=8.0), DT)


# -- exact against reference solvers --------------------------------------------------------


def _rows(shield: SafetyFilter, theta: float, bodies: list[Body]) -> np.ndarray:
    return shield.barrier_rows((0.0, 0.0, theta), bodies)


def test_filtered_commands_are_the_exact_closest_safe_commands(shield: SafetyFilter):
    """Against OSQP at 1e-10 with polishing on the same QP."""
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(300):
        theta = rng.uniform(-math.pi, math.pi)
        bodies = [
            Body(*(rng.uniform(0.62, 0.8) * np.array([math.cos(a), math.sin(a)])))
            for a in rng.uniform(-math.pi, math.pi, rng.integers(1, 4))
        ]
        cmd = rng.uniform(-0.35, 0.35, 3)
        out = shield.solve((0.0, 0.0, theta), cmd, bodies)
        if out.status is not FilterStatus.FILTERED:
            continue
        rows = _rows(shield, theta, bodies)
        a = sp.csc_matrix(np.vstack((rows[:, :2], np.eye(2))))
        lo = np.concatenate((rows[:, 2], [-0.35, -0.35]))
        hi = np.concatenate((np.full(len(rows), np.inf), [0.35, 0.35]))
        ref = osqp.OSQP()
        ref.setup(
            sp.eye(2, format="csc"),
            -cmd[:2],
            a,
            lo,
            hi,
            verbose=False,
            eps_abs=1e-10,
            eps_rel=1e-10,
            polishing=True,
            max_iter=100000,
        )
        sol = ref.solve(raise_error=False).x
        assert np.allclose((out.command.vx, out.command.vy), sol, atol=1e-6)
        assert np.all(rows[:, :2] @ (out.command.vx, out.command.vy) >= rows[:, 2] - 1e-12)
        assert out.command.w == cmd[2]
        checked += 1
    assert checked > 50


def test_braking_minimises_the_violation_and_never_moves_toward_a_threat(shield: SafetyFilter):
    """Against scipy's LP for ``min s`` over the braking problem's constraints."""
    rng = np.random.default_rng(12)
    checked = 0
    for _ in range(300):
        theta = rng.uniform(-math.pi, math.pi)
        bodies = [
            Body(
                *(rng.uniform(0.3, 0.8) * np.array([math.cos(a), math.sin(a)])),
                is_human=bool(rng.random() < 0.5),
            )
            for a in rng.uniform(-math.pi, math.pi, rng.integers(1, 6))
        ]
        out = shield.solve((0.0, 0.0, theta), rng.uniform(-0.35, 0.35, 3), bodies)
        if out.status is not FilterStatus.BRAKE:
            continue
        rows = _rows(shield, theta, bodies)
        a, b = rows[:, :2], rows[:, 2]
        v = np.array((out.command.vx, out.command.vy))
        threat = b > 0
        assert np.all(a[threat] @ v >= -1e-12)  # never toward a threatened body
        assert np.all(a[~threat] @ v >= b[~threat] - 1e-12)  # other barriers kept
        assert out.command.w == 0.0
        # LP over (vx, vy, s): min s, s >= b_j - a_j v (threats), hard rows, box
        a_ub = np.vstack(
            (
                np.column_stack((-a[threat], -np.ones(threat.sum()))),
                np.column_stack((-a, np.zeros(len(a)))),
            )
        )
        b_ub = np.concatenate((-b[threat], -np.minimum(b, 0.0)))
        lp = linprog(
            [0, 0, 1],
            A_ub=a_ub,
            b_ub=b_ub,
            bounds=[(-0.35, 0.35), (-0.35, 0.35), (0, None)],
            method="highs",
        )
        assert lp.status == 0
        assert out.slack == pytest.approx(lp.fun, abs=1e-9)
        checked += 1
    assert checked > 50


# -- closed loop ------------------------------------------------------------------------------


def _at(me: tuple[float, float, float], other: tuple[float, ...], speed: float, w: float):
    """Body twist driving ``me`` straight at ``other`` at ``speed`` [m/s] (world) while
    turning at ``w``."""
    dx, dy = other[0] - me[0], other[1] - me[1]
    d = math.hypot(dx, dy)
    vx, vy = world_to_body(me[2], speed * dx / d, speed * dy / d)
    return (vx, vy, w)


@pytest.mark.parametrize(
    "heading,speed,w",
    [
        (0.0, 0.35, 0.0),  # full axis speed
        (-math.pi / 4, 0.35 * math.sqrt(2.0), 0.0),  # full diagonal speed, 0.495 m/s
        (0.3, 0.35, 0.35),  # turning at full rate while driving at the other
    ],
)
@pytest.mark.parametrize("b_yields", [False, True])
def test_two_robots_driven_head_on_at_full_speed_keep_the_safe_distance(
    exp1: Scenario, hold, heading, speed, w, b_yields
):
    """Also when ``a`` has the right of way and assumes that ``b`` does not come at it
    (``max_speed = 0``, as an agent takes a robot that gives way to it): ``b``'s row, with
    the full assumed speed, makes up for it."""
    safe = exp1.defaults.safe_distance
    fa = SafetyFilter(exp1.defaults, exp1.safety, DT)
    fb = SafetyFilter(exp1.defaults, exp1.safety, DT)
    a = (-1.5, 0.02, heading)
    b = (1.5, -0.02, heading + math.pi)
    dmin, acted = math.inf, 0
    b_speed = 0.0 if b_yields else None
    for _ in range(100):
        ra = fa.solve(
            a, fa.kin.saturate(*_at(a, b, speed, w)), [Body(b[0], b[1], max_speed=b_speed)]
        )
        rb = fb.solve(b, fb.kin.saturate(*_at(b, a, speed, w)), [Body(a[0], a[1])])
        acted += ra.modified
        pa, pb = hold(a, ra.command, DT), hold(b, rb.command, DT)
        dmin = min(dmin, float(np.min(np.hypot(*(pa[:, :2] - pb[:, :2]).T))))
        a, b = tuple(pa[-1]), tuple(pb[-1])
    assert acted > 0
    assert dmin >= safe
    assert dmin < safe + 0.25  # they did come close: the test exercised the filter


def test_without_the_filter_head_on_robots_collide(exp1: Scenario, hold):
    a, b = (-1.5, 0.02, 0.0), (1.5, -0.02, math.pi)
    dmin = math.inf
    for _ in range(100):
        pa, pb = hold(a, (0.35, 0.0, 0.0), DT), hold(b, (0.35, 0.0, 0.0), DT)
        dmin = min(dmin, float(np.min(np.hypot(*(pa[:, :2] - pb[:, :2]).T))))
        a, b = tuple(pa[-1]), tuple(pb[-1])
    assert dmin < 2 * exp1.defaults.radius


def _crossing(shield: SafetyFilter | None, hold, ahead: float) -> float:
    """The robot drives +y at 0.35 m/s from (0, -1.5); a person walks +x along y = 0 at
    1.0 m/s and reaches the crossing ``ahead`` seconds before the robot would. Returns the
    least centre distance over every 0.01 s substep."""
    state = (0.0, -1.5, math.pi / 2)
    t_cross = 1.5 / 0.35 - ahead
    dmin = math.inf
    for tick in range(100):
        t0 = DT * tick
        person = (1.0 * (t0 - t_cross), 0.0)
        cmd = BodyTwist(0.35, 0.0, 0.0)
        if shield is not None:
            cmd = shield.solve(state, cmd, [Body(*person, radius=0.25, is_human=True)]).command
        path = hold(state, cmd, DT)
        for i, p in enumerate(path):
            px = 1.0 * (t0 + 0.01 * (i + 1) - t_cross)
            dmin = min(dmin, math.hypot(p[0] - px, p[1]))
        state = tuple(path[-1])
    return dmin


@pytest.mark.parametrize("ahead", [0.5, 0.8, 1.0, 1.5])
def test_a_person_crossing_at_1_m_s_is_yielded_to(exp1: Scenario, hold, ahead):
    safe = exp1.defaults.safe_distance
    assert _crossing(None, hold, ahead) < 0.25 + exp1.defaults.radius  # would collide
    assert _crossing(SafetyFilter(exp1.defaults, exp1.safety, DT), hold, ahead) >= safe


@pytest.mark.parametrize("request_", [(0.35, 0.0, 0.0), (0.0, 0.0, 0.0), (0.2, 0.3, 0.35)])
def test_a_faster_person_walking_at_the_robot_is_never_approached(exp1: Scenario, hold, request_):
    """1.2 m/s straight at the robot: it cannot always be escaped, but from the moment the
    person is within the sensing radius the robot never moves toward them."""
    shield = SafetyFilter(exp1.defaults, exp1.safety, DT)
    state = (0.0, 0.0, 0.4)
    person = np.array((2.5, 0.3))
    speed = 1.2
    braked = 0
    for _ in range(40):
        to_robot = np.array(state[:2]) - person
        d = float(np.linalg.norm(to_robot))
        if d < 1e-6:
            break
        out = shield.solve(state, request_, [Body(*person, radius=0.25, is_human=True)])
        path = hold(state, out.command, DT)
        if d <= exp1.defaults.sensing_radius:
            n = to_robot / d
            moved = path[:, :2] - np.array(state[:2])
            assert np.all(moved @ n >= -1e-12), out
            braked += out.status is FilterStatus.BRAKE
        state = tuple(path[-1])
        person = person + speed * DT * to_robot / d
    assert braked > 0


def test_the_barrier_holds_between_ticks_against_a_random_adversary(exp1: Scenario, hold):
    """An unfiltered body changing direction every 0.01 s at up to the assumed speed
    (other_speed) never gets within the safe distance of the filtered robot."""
    rng = np.random.default_rng(7)
    safe = exp1.defaults.safe_distance
    c = exp1.safety.other_speed
    for _ in range(20):
        shield = SafetyFilter(exp1.defaults, exp1.safety, DT)
        state = (0.0, 0.0, rng.uniform(-math.pi, math.pi))
        a = rng.uniform(-math.pi, math.pi)
        other = rng.uniform(0.62, 0.8) * np.array((math.cos(a), math.sin(a)))
        for _ in range(50):
            out = shield.solve(state, rng.uniform(-0.35, 0.35, 3), [Body(*other)])
            path = hold(state, out.command, DT)
            for p in path:
                toward = np.array(p[:2]) - other
                toward /= np.linalg.norm(toward)
                jitter = rng.normal(0.0, 0.5, 2)
                v = toward + jitter
                other = other + 0.01 * c * v / np.linalg.norm(v)
                assert math.hypot(p[0] - other[0], p[1] - other[1]) >= safe
            state = tuple(path[-1])


# -- walking people: passing them instead of keeping their row -------------------------------


def _miss(state, command, person, velocity, horizon: float) -> float:
    """[m] the closest approach of the robot holding body twist ``command`` from ``state`` and
    a person walking at ``velocity`` (world) from ``person``, within ``horizon`` [s]."""
    vx, vy = body_to_world(state[2], command[0], command[1])
    px, py = state[0] - person[0], state[1] - person[1]
    ux, uy = vx - velocity[0], vy - velocity[1]
    uu = ux * ux + uy * uy
    tau = 0.0 if uu < 1e-12 else min(max(-(px * ux + py * uy) / uu, 0.0), horizon)
    return math.hypot(px + ux * tau, py + uy * tau)


def _row_met_or_passed(shield: SafetyFilter, state, command, body: Body, scene) -> bool:
    """Whether ``command`` meets ``body``'s barrier row, as the filter takes it among the
    bodies of ``scene``, or, for a tracked, walking person at the safe distance or more,
    takes the robot past them at it within the pass horizon."""
    relaxed = shield.outrun(state, scene)
    rows = shield.barrier_rows(state, [body], robots_filtered=relaxed)
    if not len(rows) or rows[0, :2] @ command[:2] >= rows[0, 2] - 1e-9:
        return True
    safe = max(shield.robot.safe_distance, shield.robot.radius + body.radius)
    if not body.is_human or body.velocity is None:
        return False
    if math.hypot(state[0] - body.x, state[1] - body.y) < safe:
        return False
    horizon = shield.safety.pass_horizon
    return _miss(state, command, (body.x, body.y), body.velocity, horizon) >= safe - 1e-9


def test_the_pass_rule_holds_for_the_command_sent_not_only_the_request(
    shield: SafetyFilter,
) -> None:
    """The request passes the person 0.8 m behind (walking after the robot at 0.5 m/s, the
    request fleeing on the diagonal), but a robot up ahead makes the filter change it: the
    command sent must then pass the person too, or keep their row. The filter used to drop
    the person's row for the request and send the other robot's projection, which does
    neither (it slows down in front of the person)."""
    state = (0.0, 0.0, 0.0)
    u = np.array((0.76, 0.66)) / math.hypot(0.76, 0.66)
    person = Body(-0.706, -0.375, radius=0.25, is_human=True, velocity=tuple(0.5 * u))
    robot = Body(0.45, 0.615)  # near enough to change the request with its row at closing speed 0
    request = (0.35, 0.35, 0.0)
    scene = [person, robot]
    assert _row_met_or_passed(shield, state, request, person, scene)
    assert not _row_met_or_passed(shield, state, request, robot, scene)
    out = shield.solve(state, request, [person, robot])
    assert out.status is FilterStatus.FILTERED
    command = (out.command.vx, out.command.vy)
    assert _row_met_or_passed(shield, state, command, person, scene), out
    assert _row_met_or_passed(shield, state, command, robot, scene), out


def test_every_command_meets_each_row_or_passes_its_walking_person(shield: SafetyFilter):
    """Random scenes of walking people and robots around the robot: unless it brakes, the
    command keeps every robot's row, and every person's row or passes them."""
    rng = np.random.default_rng(21)
    checked = evaded = 0
    for _ in range(400):
        theta = rng.uniform(-math.pi, math.pi)
        state = (0.0, 0.0, theta)
        bodies = []
        for k in range(rng.integers(1, 5)):
            a = rng.uniform(-math.pi, math.pi)
            pos = rng.uniform(0.62, 1.0) * np.array((math.cos(a), math.sin(a)))
            if k % 2 == 0:  # a person walking at 0.2-0.9 m/s, roughly at the robot
                heading = a + math.pi + rng.normal(0.0, 0.6)
                v = rng.uniform(0.2, 0.9) * np.array((math.cos(heading), math.sin(heading)))
                bodies.append(Body(*pos, radius=0.25, is_human=True, velocity=tuple(v)))
            else:
                bodies.append(Body(*pos))
        request = rng.uniform(-0.35, 0.35, 3)
        out = shield.solve(state, request, bodies)
        if out.status is FilterStatus.BRAKE:
            continue
        command = (out.command.vx, out.command.vy)
        assert max(abs(command[0]), abs(command[1])) <= 0.35 + 1e-12
        for body in bodies:
            assert _row_met_or_passed(shield, state, command, body, bodies), (out, body)
        rows = shield.barrier_rows(state, bodies)
        evaded += bool(np.any(rows[:, :2] @ command < rows[:, 2] - 1e-9))
        checked += 1
    assert checked > 250
    assert evaded > 20  # commands that pass a person whose row they do not meet


@pytest.mark.parametrize(
    "speed,theta,offset",
    [(0.6, 0.3, 0.1), (0.8, 0.3, 0.1), (0.8, -1.0, 0.1), (0.6, 0.0, 0.1)],
)
def test_a_faster_person_walking_after_the_robot_is_stepped_away_from(
    exp1: Scenario, hold, speed, theta, offset
):
    """A person walking at 0.6-0.8 m/s (faster than the robot's 0.49 m/s) along the robot's
    requested course, from 0.9 m behind it, 0.1 m off their line: the robot gets out of
    their line and they pass at the safe distance. The filter used to keep their row while
    fleeing kept it, then brake straight ahead of them: least distances 0.13-0.57 m, three of
    these four runs touched (the radii sum to 0.525 m)."""
    shield = SafetyFilter(exp1.defaults, exp1.safety, DT)
    u = np.array((1.0, 1.0)) / math.sqrt(2.0)
    state = (0.0, 0.0, theta)
    person = -0.9 * u + offset * np.array((-u[1], u[0]))
    dmin = math.inf
    for _ in range(100):
        request = (*world_to_body(state[2], 0.35, 0.35), 0.0)
        walker = Body(*person, radius=0.25, is_human=True, velocity=tuple(speed * u))
        out = shield.solve(state, request, [walker])
        path = hold(state, out.command, DT)
        for i, p in enumerate(path):
            q = person + speed * 0.01 * (i + 1) * u
            dmin = min(dmin, math.hypot(p[0] - q[0], p[1] - q[1]))
        person = person + speed * DT * u
        state = tuple(path[-1])
    assert dmin >= exp1.defaults.safe_distance - 1e-6


@pytest.mark.parametrize("offset", [0.2, 0.25, 0.3])
def test_a_robot_beside_the_way_out_of_a_faster_person_does_not_box_the_robot_in(
    exp1: Scenario, hold, offset
):
    """A person walks west at 0.5 m/s (faster than the robot's 0.35 m/s) along a line
    ``offset`` north of robot a, from 1.05 m east (where a senses them); robot b drives west
    0.75 m south of a, and a asks to step south, out of the walk. Both run the filter. With
    b's row at the assumed 0.35 m/s, a had to move away from b (at 0.06 m/s): it fled west
    ahead of the person and the person walked into it (least distance 0.20-0.28 m, where the
    radii add to 0.525 m). While the person is one a cannot outrun, b's row is taken at closing
    speed 0: a gets out of the walk by the safe distance, and the two robots keep theirs
    (each filter keeps its half)."""
    shield = SafetyFilter(exp1.defaults, exp1.safety, DT)
    d_safe = exp1.defaults.safe_distance
    a, b = (0.0, 0.0, 0.0), (0.0, -0.75, 0.0)
    person, walk = np.array((1.05, offset)), np.array((-0.5, 0.0))
    to_person = to_robot = math.inf
    for _ in range(60):
        walker = Body(*person, radius=0.25, is_human=True, velocity=tuple(walk))
        out_a = shield.solve(a, (0.0, -0.35, 0.0), [walker, Body(b[0], b[1])])
        out_b = shield.solve(b, (-0.35, 0.0, 0.0), [walker, Body(a[0], a[1])])
        path_a, path_b = hold(a, out_a.command, DT), hold(b, out_b.command, DT)
        for i, (p, q) in enumerate(zip(path_a, path_b, strict=True)):
            w = person + walk * 0.01 * (i + 1)
            to_person = min(to_person, math.hypot(p[0] - w[0], p[1] - w[1]))
            to_robot = min(to_robot, math.hypot(p[0] - q[0], p[1] - q[1]))
        person = person + walk * DT
        a, b = tuple(path_a[-1]), tuple(path_b[-1])
    assert to_person >= d_safe - 1e-6
    assert to_robot >= d_safe - 1e-6


def test_a_rollout_ends_where_the_filter_lets_a_held_request_go(shield: SafetyFilter):
    """Asking for 0.35 m/s east for 4 s (1.4 m), with a robot standing 1.5 m east: the filter
    stops the robot short of it, never inside the safe distance, and the clearance left is
    that at the end (`SafetyFilter.rollout`); with that robot driving east as fast, the
    request is met and the gap stays; a wall 1 m east (``statics``) stops the robot short of
    its clearance and counts in no clearance. A robot caught from behind by a faster body
    fails where it is caught: the rollout stops there."""
    d_safe = max(shield.robot.safe_distance, shield.robot.radius + 0.275)
    ahead = shield.rollout((0.0, 0.0, 0.3), (0.35, 0.0), [Body(1.5, 0.0)], 4.0)
    assert 0.5 < ahead.x < 1.5 - d_safe and abs(ahead.y) < 1e-9
    assert ahead.least == pytest.approx(1.5 - d_safe - ahead.x) and ahead.least >= 0.0
    moving = Body(1.5, 0.0, velocity=(0.35, 0.0))
    away = shield.rollout((0.0, 0.0, 0.3), (0.35, 0.0), [moving], 4.0)
    assert away.x == pytest.approx(1.4) and away.least == pytest.approx(1.5 - d_safe)
    chaser = Body(-0.9, 0.0, velocity=(0.8, 0.0), max_speed=0.8)
    caught = shield.rollout((0.0, 0.0, 0.3), (0.35, 0.0), [chaser], 4.0)
    assert -0.1 < caught.least < 0.0 and math.hypot(caught.x, caught.y) < 0.6

    def wall(x: float, y: float) -> list[Body]:
        return [Body(1.0, y, radius=0.0, max_speed=0.0, clearance=0.32)]

    walled = shield.rollout((0.0, 0.0, 0.3), (0.35, 0.0), [], 4.0, wall)
    assert 0.5 < walled.x <= 1.0 - 0.32 and walled.least == math.inf
