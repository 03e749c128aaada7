"""Kinematics of the HEBI Rosie omni-directional base (thesis 4.2.1, Eq. 4.1-4.3).

State ``x = (x, y, theta)`` in the world frame [m, m, rad]; input ``u = (vx, vy, w)`` in the
body frame [m/s, m/s, rad/s]:

    x_dot     = cos(theta) vx - sin(theta) vy        (Eq. 4.2)
    y_dot     = sin(theta) vx + cos(theta) vy
    theta_dot = w

This one model is shared by the navigation MPC, the local MPC, the safety filter, the
simulator and the hardware bridges; it lives in ``protocol`` because the meaning of a
``cmd_vel`` (a body-frame twist held for one period) is part of the bus contract.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "OmniKinematics",
    "body_to_world",
    "step_exact",
    "step_exact_batch",
    "world_to_body",
    "wrap_angle",
]


def wrap_angle(theta: float | np.ndarray) -> float | np.ndarray:
    """Angle wrapped to ``[-pi, pi)`` [rad] (works on floats and arrays)."""
    return (theta + math.pi) % (2.0 * math.pi) - math.pi


def body_to_world(theta: float, vx: float, vy: float) -> tuple[float, float]:
    """Rotate a body-frame velocity into the world frame (Eq. 4.3)."""
    c, s = math.cos(theta), math.sin(theta)
    return (c * vx - s * vy, s * vx + c * vy)


def world_to_body(theta: float, vx: float, vy: float) -> tuple[float, float]:
    """Rotate a world-frame velocity into the body frame."""
    c, s = math.cos(theta), math.sin(theta)
    return (c * vx + s * vy, -s * vx + c * vy)


def _arc_coefficients(wt: float, dt: float) -> tuple[float, float]:
    """``sin(wt)/w`` and ``(1 - cos(wt))/w`` for ``wt = w*dt``, series near ``w = 0``."""
    if abs(wt) < 1e-6:
        return (dt * (1.0 - wt * wt / 6.0), dt * wt * 0.5)
    w = wt / dt
    return (math.sin(wt) / w, (1.0 - math.cos(wt)) / w)


def step_exact(
    x: float, y: float, theta: float, vx: float, vy: float, w: float, dt: float
) -> tuple[float, float, float]:
    """Exact discretisation of Eq. 4.2 over ``dt`` [s] with the body twist held constant.

    The robot moves on a circular arc: integrating ``R(theta + w t) v`` over ``[0, dt]`` gives
    ``R(theta) [[S, -C], [C, S]] v`` with ``S = sin(w dt)/w`` and ``C = (1 - cos(w dt))/w``.
    """
    s_coef, c_coef = _arc_coefficients(w * dt, dt)
    dxb = s_coef * vx - c_coef * vy
    dyb = c_coef * vx + s_coef * vy
    c, s = math.cos(theta), math.sin(theta)
    return (x + c * dxb - s * dyb, y + s * dxb + c * dyb, theta + w * dt)


def step_exact_batch(
    states: np.ndarray, inputs: np.ndarray, dt: float, out: np.ndarray | None = None
) -> np.ndarray:
    """`step_exact` for ``n`` robots at once: ``states`` and ``inputs`` are ``(n, 3)``.

    Writes into ``out`` (which may be ``states``) to keep the simulator's loop allocation-free.
    """
    theta = states[:, 2]
    vx, vy, w = inputs[:, 0], inputs[:, 1], inputs[:, 2]
    wt = w * dt
    small = np.abs(wt) < 1e-6
    w_safe = np.where(small, 1.0, w)
    s_coef = np.where(small, dt * (1.0 - wt * wt / 6.0), np.sin(wt) / w_safe)
    c_coef = np.where(small, dt * wt * 0.5, (1.0 - np.cos(wt)) / w_safe)
    dxb = s_coef * vx - c_coef * vy
    dyb = c_coef * vx + s_coef * vy
    c, s = np.cos(theta), np.sin(theta)
    if out is None:
        out = np.empty_like(states)
    nx = states[:, 0] + c * dxb - s * dyb
    ny = states[:, 1] + s * dxb + c * dyb
    out[:, 0] = nx
    out[:, 1] = ny
    out[:, 2] = theta + wt
    return out


@dataclass(frozen=True)
class OmniKinematics:
    """The omni base with its input bounds: body-frame ``|vx|, |vy| <= v_max`` [m/s] and
    ``|w| <= w_max`` [rad/s] (thesis 6.3: 0.35 and 0.35)."""

    v_max: float = 0.35
    w_max: float = 0.35

    def f(self, state: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Continuous-time state derivative (Eq. 4.1)."""
        c, s = math.cos(state[2]), math.sin(state[2])
        return np.array([c * u[0] - s * u[1], s * u[0] + c * u[1], u[2]])

    def step(self, state: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """State after ``dt`` [s] with ``u`` held (exact, see `step_exact`)."""
        return np.array(step_exact(state[0], state[1], state[2], u[0], u[1], u[2], dt))

    def saturate(self, vx: float, vy: float, w: float) -> tuple[float, float, float]:
        """Clip a body twist to the input box."""
        vm, wm = self.v_max, self.w_max
        return (min(max(vx, -vm), vm), min(max(vy, -vm), vm), min(max(w, -wm), wm))

    def within_bounds(self, vx: float, vy: float, w: float, tol: float = 1e-9) -> bool:
        """Whether a body twist respects the input box."""
        return (
            abs(vx) <= self.v_max + tol
            and abs(vy) <= self.v_max + tol
            and abs(w) <= self.w_max + tol
        )

    @property
    def max_speed(self) -> float:
        """Largest world-frame speed [m/s] the box allows (its diagonal)."""
        return math.hypot(self.v_max, self.v_max)
