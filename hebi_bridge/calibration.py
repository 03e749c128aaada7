"""Base-radius calibration: spin in place, fit R from the mocap yaw rate (pure, no I/O).

Spinning in place, all three wheels turn at the same speed ``omega`` and the base turns at
(`hebi_bridge.wheels`: ``omega = -R w / r``)::

    w = -(r / R) omega

The wheel radius ``r`` fixes the scale (measure it with a calliper); the effective base
radius ``R``, which also absorbs roller slip on the floor, is what HEBI's sources disagree
on. `SpinPlan` says what to command when: still, spin one way, still, spin the other way,
still, and which samples to measure (the steady part of each spin). For each spin the mocap
yaw gives the yaw rate (`fit_yaw_rate`, least squares on the unwrapped yaw) and the wheel
feedback the mean wheel speed; `fit_base_radius` fits ``k = r / R`` through the origin over
all spins (``w_k = -k omega_k``), so a constant yaw bias cancels between the two directions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from protocol.errors import FleetError

__all__ = [
    "BaseRadiusFit",
    "CalibrationError",
    "SpinPhase",
    "SpinPlan",
    "YawRateFit",
    "fit_base_radius",
    "fit_yaw_rate",
]


class CalibrationError(FleetError, RuntimeError):
    """The calibration could not run or its data cannot give a base radius."""


@dataclass(frozen=True, slots=True)
class SpinPhase:
    """What to command at one instant: yaw rate ``w`` [rad/s] and, while measuring, the
    index of the spin being measured (None otherwise); ``done`` after the last phase."""

    w: float
    spin: int | None
    done: bool = False


@dataclass(frozen=True)
class SpinPlan:
    """``settle`` s still, then for each of ``directions``: ``spin_time`` s at
    ``direction * rate`` [rad/s] (the first ``ramp`` s not measured), then ``settle`` s still."""

    rate: float = 0.3
    spin_time: float = 8.0
    settle: float = 1.0
    ramp: float = 1.0
    directions: tuple[int, ...] = (1, -1)

    def __post_init__(self) -> None:
        if not (self.rate > 0 and self.spin_time > self.ramp >= 0 and self.settle >= 0):
            raise ValueError(
                "spin plan needs rate > 0, spin_time > ramp >= 0 and settle >= 0, "
                f"got rate {self.rate}, spin_time {self.spin_time}, ramp {self.ramp}, "
                f"settle {self.settle}"
            )

    @property
    def duration(self) -> float:
        """[s] from start to the end of the last settle."""
        return self.settle + len(self.directions) * (self.spin_time + self.settle)

    def phase(self, elapsed: float) -> SpinPhase:
        """The command ``elapsed`` s after the start."""
        t = elapsed - self.settle
        if t < 0:
            return SpinPhase(0.0, None)
        for index, direction in enumerate(self.directions):
            if t < self.spin_time:
                return SpinPhase(direction * self.rate, index if t >= self.ramp else None)
            t -= self.spin_time
            if t < self.settle:
                return SpinPhase(0.0, None)
            t -= self.settle
        return SpinPhase(0.0, None, done=True)


@dataclass(frozen=True, slots=True)
class YawRateFit:
    """Least-squares line through unwrapped yaw: ``rate`` [rad/s], ``rms`` residual [rad]."""

    rate: float
    rms: float
    samples: int


def fit_yaw_rate(t: Sequence[float], yaw: Sequence[float], min_samples: int = 10) -> YawRateFit:
    """Yaw rate [rad/s] from mocap samples ``(t [s], yaw [rad])`` of one constant spin.

    The yaw is unwrapped first, so the fit is right across the +-pi seam. Non-finite samples
    are dropped; `CalibrationError` with fewer than ``min_samples`` left or no time spread.
    """
    t_arr = np.asarray(t, dtype=float)
    yaw_arr = np.asarray(yaw, dtype=float)
    if t_arr.shape != yaw_arr.shape:
        raise ValueError(f"t and yaw differ in length: {t_arr.shape} vs {yaw_arr.shape}")
    keep = np.isfinite(t_arr) & np.isfinite(yaw_arr)
    t_arr, yaw_arr = t_arr[keep], yaw_arr[keep]
    if t_arr.size < min_samples:
        raise CalibrationError(
            f"only {t_arr.size} tracked mocap samples in a spin (need {min_samples}): is the "
            "body tracked while it turns?"
        )
    order = np.argsort(t_arr)
    t_arr, yaw_arr = t_arr[order], np.unwrap(yaw_arr[order])
    t_c = t_arr - t_arr.mean()
    spread = float(np.sum(t_c * t_c))
    if spread <= 1e-12:
        raise CalibrationError("mocap samples of a spin all have the same time stamp")
    rate = float(np.sum(t_c * (yaw_arr - yaw_arr.mean())) / spread)
    residual = yaw_arr - (yaw_arr.mean() + rate * t_c)
    return YawRateFit(rate, float(np.sqrt(np.mean(residual * residual))), int(t_arr.size))


@dataclass(frozen=True, slots=True)
class BaseRadiusFit:
    """Fitted effective ``base_radius`` R [m] for wheel radius r [m]; ``ratio`` is ``r/R``;
    ``residual`` the rms misfit of the yaw rates [rad/s]; per spin the mean wheel speed and
    the measured yaw rate."""

    base_radius: float
    wheel_radius: float
    ratio: float
    residual: float
    wheel_speeds: tuple[float, ...]
    yaw_rates: tuple[float, ...]


def fit_base_radius(
    wheel_radius: float, wheel_speeds: Sequence[float], yaw_rates: Sequence[float]
) -> BaseRadiusFit:
    """Fit R from spins in place: per spin the mean wheel speed ``omega`` [rad/s] and the
    measured yaw rate ``w`` [rad/s], with ``w = -(r/R) omega``.

    `CalibrationError` when the wheels did not turn or the base turned the wrong way for the
    wheel speeds (wheel order in ``--names`` or a wheel direction is wrong).
    """
    if not (math.isfinite(wheel_radius) and wheel_radius > 0):
        raise ValueError(f"wheel radius must be positive, got {wheel_radius}")
    omega = np.asarray(wheel_speeds, dtype=float)
    rate = np.asarray(yaw_rates, dtype=float)
    if omega.shape != rate.shape or omega.size == 0:
        raise ValueError("need one yaw rate per wheel speed, at least one spin")
    if not (np.all(np.isfinite(omega)) and np.all(np.isfinite(rate))):
        raise CalibrationError("wheel speeds or yaw rates are not finite")
    energy = float(np.sum(omega * omega))
    if energy < 1e-6:
        raise CalibrationError("the wheels did not turn (wheel feedback ~0 rad/s)")
    if float(np.max(np.abs(rate))) < 1e-3:
        raise CalibrationError("the base did not turn (mocap yaw rate ~0 rad/s)")
    ratio = -float(np.sum(omega * rate)) / energy
    if ratio <= 0:
        raise CalibrationError(
            "the base turned against its wheel speeds: check the wheel order in --names "
            "(wheels at -60, +60, 180 degrees) and that no wheel is mounted reversed"
        )
    misfit = rate + ratio * omega
    return BaseRadiusFit(
        base_radius=wheel_radius / ratio,
        wheel_radius=wheel_radius,
        ratio=ratio,
        residual=float(np.sqrt(np.mean(misfit * misfit))),
        wheel_speeds=tuple(float(v) for v in omega),
        yaw_rates=tuple(float(v) for v in rate),
    )
