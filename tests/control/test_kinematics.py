"""Oracle tests of the controllers' kinematics layer against `protocol.kinematics`."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import protocol.kinematics as pk
from agents.control import kinematics as ck
from agents.control.errors import StateError
from agents.control.kinematics import (
    InputPolygon,
    LinearWorldModel,
    OmniKinematics,
    arc_gain,
    chord_sagitta,
    finite3,
    world_to_body_command,
)

KIN = OmniKinematics(0.35, 0.35)
DT = 0.1
angle = st.floats(-math.pi, math.pi)


def test_the_one_model_is_reexported_not_copied():
    for name in ("OmniKinematics", "step_exact", "step_exact_batch", "wrap_angle"):
        assert getattr(ck, name) is getattr(pk, name)


@settings(max_examples=300, deadline=None)
@given(
    theta=angle,
    speed_frac=st.floats(0.0, 1.0),
    heading=angle,
    w=st.floats(-0.35, 0.35),
)
def test_world_command_lands_exactly_where_the_linear_model_says(theta, speed_frac, heading, w):
    poly = InputPolygon.for_robot(KIN, DT)
    v = speed_frac * poly.apothem
    vx_w, vy_w = v * math.cos(heading), v * math.sin(heading)
    cmd = world_to_body_command(theta, vx_w, vy_w, w, DT)
    x, y, th = pk.step_exact(0.3, -0.2, theta, cmd.vx, cmd.vy, cmd.w, DT)
    assert x == pytest.approx(0.3 + DT * vx_w, abs=1e-12)
    assert y == pytest.approx(-0.2 + DT * vy_w, abs=1e-12)
    assert th == pytest.approx(theta + DT * w, abs=1e-15)
    # The polygon is the honest inner set: its body command respects the box at any heading.
    assert KIN.within_bounds(*cmd, tol=1e-12)


@settings(max_examples=200, deadline=None)
@given(theta=angle, vertex=st.integers(0, 15), w=st.floats(-0.35, 0.35))
def test_polygon_vertices_respect_the_body_box_for_every_heading(theta, vertex, w):
    poly = InputPolygon.for_robot(KIN, DT, 16)
    a = 2 * math.pi * vertex / 16
    cmd = world_to_body_command(theta, poly.radius * math.cos(a), poly.radius * math.sin(a), w, DT)
    assert KIN.within_bounds(*cmd, tol=1e-12)
    assert math.hypot(cmd.vx, cmd.vy) <= KIN.v_max + 1e-12


def test_polygon_is_symmetric_and_scale_into_lands_inside():
    poly = InputPolygon(0.3, 16)
    assert poly.rows == 8
    assert poly.apothem == pytest.approx(0.3 * math.cos(math.pi / 16))
    rng = np.random.default_rng(3)
    for vx, vy in rng.uniform(-1.0, 1.0, (200, 2)):
        sx, sy = poly.scale_into(vx, vy)
        assert poly.contains(sx, sy, tol=1e-12)
        for mx, my in ((-sx, sy), (sx, -sy)):  # both mirror images stay inside
            assert poly.contains(mx, my, tol=1e-12)
        if poly.contains(vx, vy):
            assert (sx, sy) == (vx, vy)
    with pytest.raises(ValueError):
        InputPolygon(0.3, 10)


@pytest.mark.parametrize("w", [0.35, -0.2, 1e-8])
def test_chord_sagitta_bounds_the_arc(w):
    speed = 0.35
    vx, vy = speed * math.cos(0.7), speed * math.sin(0.7)
    end = np.array(pk.step_exact(0.0, 0.0, 0.4, vx, vy, w, DT)[:2])
    worst = 0.0
    for tau in np.linspace(0.0, DT, 201):
        p = np.array(pk.step_exact(0.0, 0.0, 0.4, vx, vy, w, tau)[:2])
        # distance from p to the chord [0, end]
        s = np.clip(p @ end / (end @ end), 0.0, 1.0)
        worst = max(worst, float(np.linalg.norm(p - s * end)))
    assert worst <= chord_sagitta(speed, w, DT) + 1e-12
    assert worst >= 0.9 * chord_sagitta(speed, w, DT)


def test_arc_gain_small_angle_branch_is_continuous():
    assert arc_gain(0.0, DT) == 1.0
    assert arc_gain(2e-3, DT) == pytest.approx(math.sin(1e-4) / 1e-4, abs=1e-15)
    assert arc_gain(0.35, DT) == pytest.approx(math.sin(0.0175) / 0.0175, abs=1e-15)


def test_linear_world_model_is_the_integrator():
    model = LinearWorldModel(DT)
    assert np.array_equal(model.A, np.eye(3))
    assert np.allclose(model.B, DT * np.eye(3))
    rng = np.random.default_rng(5)
    inputs = rng.uniform(-0.3, 0.3, (12, 3))
    x0 = np.array((0.1, 0.2, 0.3))
    pred = model.predict(x0, inputs)
    state = tuple(x0)
    for k, u in enumerate(inputs):
        cmd = world_to_body_command(state[2], u[0], u[1], u[2], DT)
        state = pk.step_exact(*state, *cmd, DT)
        assert np.allclose(state, pred[k + 1], atol=1e-12)


def test_finite3_rejects_nan_and_wrong_shape():
    assert finite3([1, 2, 3]) == (1.0, 2.0, 3.0)
    with pytest.raises(StateError):
        finite3((0.0, float("nan"), 0.0))
    with pytest.raises(StateError):
        finite3((0.0, 1.0))
    with pytest.raises(ValueError):  # StateError is a ValueError too
        finite3("abc")
