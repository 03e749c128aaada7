"""Base-radius calibration: the spin plan and the fit on synthetic spins."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hebi_bridge.calibration import (
    CalibrationError,
    SpinPlan,
    fit_base_radius,
    fit_yaw_rate,
)
from hebi_bridge.wheels import OmniWheelGeometry

r = 0.0762


def synthetic_spin(
    rng: np.random.Generator,
    w_cmd: float,
    radius_true: float,
    radius_assumed: float,
    seconds: float,
):
    """What a base with base radius radius_true does when the bridge assumes radius_assumed: the
    wheels turn at -radius_assumed w_cmd / r, the base at -(r / radius_true) times that, plus noise,
    seen by mocap at 100 Hz with its yaw wrapped."""
    omega = OmniWheelGeometry(r, radius_assumed).inverse(0.0, 0.0, w_cmd)
    assert omega == pytest.approx([omega[0]] * 3)
    w_true = -(r / radius_true) * omega[0]
    t = 1000.0 + np.arange(0.0, seconds, 0.01)
    yaw = 2.9 + w_true * (t - t[0]) + rng.normal(0.0, 0.002, t.size)
    wrapped = (yaw + math.pi) % (2 * math.pi) - math.pi
    wheel = omega[0] + rng.normal(0.0, 0.01)
    return t, wrapped, wheel, w_true


@pytest.mark.parametrize("radius_true", [0.1575, 0.220, 0.235])
def test_fit_recovers_the_base_radius_from_two_spins(radius_true: float):
    rng = np.random.default_rng(1)
    wheel_speeds, yaw_rates = [], []
    for w_cmd in (0.3, -0.3):
        t, yaw, wheel, w_true = synthetic_spin(rng, w_cmd, radius_true, 0.220, 7.0)
        fit = fit_yaw_rate(t, yaw)
        assert fit.rate == pytest.approx(w_true, rel=1e-3)  # across the +-pi seam
        assert fit.rms < 0.005
        wheel_speeds.append(wheel)
        yaw_rates.append(fit.rate)
    got = fit_base_radius(r, wheel_speeds, yaw_rates)
    assert got.base_radius == pytest.approx(radius_true, rel=0.01)
    assert got.residual < 0.01


def test_a_constant_yaw_bias_cancels_between_the_two_directions():
    # A mocap yaw drift of +0.01 rad/s biases each spin, not the two-way fit.
    omega = 0.866
    w_true = -(r / 0.2) * omega
    got = fit_base_radius(r, [omega, -omega], [w_true + 0.01, -w_true + 0.01])
    assert got.base_radius == pytest.approx(0.2, rel=1e-9)


def test_untracked_samples_are_dropped_and_too_few_are_an_error():
    t = np.arange(0.0, 1.0, 0.01)
    yaw = 0.5 * t
    yaw[::2] = np.nan
    assert fit_yaw_rate(t, yaw).samples == 50
    with pytest.raises(CalibrationError, match="tracked mocap samples"):
        fit_yaw_rate(t[:5], yaw[:5] * 0 + 1.0)
    with pytest.raises(CalibrationError, match="same time"):
        fit_yaw_rate(np.ones(20), np.arange(20.0))


@pytest.mark.parametrize(
    "wheels, rates, match",
    [
        ([1.0, -1.0], [0.3, -0.3], "turned against its wheel speeds"),
        ([0.0, 0.0], [0.3, -0.3], "wheels did not turn"),
        ([1.0, -1.0], [0.0, 0.0], "base did not turn"),
        ([1.0, math.nan], [0.3, -0.3], "not finite"),
    ],
)
def test_fit_refuses_data_that_cannot_give_a_radius(wheels, rates, match):
    with pytest.raises(CalibrationError, match=match):
        fit_base_radius(r, wheels, rates)


def test_spin_plan_phases():
    plan = SpinPlan(rate=0.3, spin_time=4.0, settle=1.0, ramp=1.0)
    assert plan.duration == pytest.approx(11.0)
    assert plan.phase(0.5).w == 0.0 and plan.phase(0.5).spin is None
    assert plan.phase(1.5).w == 0.3 and plan.phase(1.5).spin is None  # ramp: not measured
    assert plan.phase(2.5).spin == 0
    assert plan.phase(5.5).w == 0.0  # settle between the spins
    assert plan.phase(7.5).w == -0.3 and plan.phase(7.5).spin == 1
    assert plan.phase(10.5).w == 0.0 and not plan.phase(10.5).done
    assert plan.phase(11.0).done
    with pytest.raises(ValueError):
        SpinPlan(spin_time=1.0, ramp=1.0)
