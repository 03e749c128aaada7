"""The omni base as the controllers see it (thesis 4.2.1, Eq. 4.1-4.3).

The one robot model is `protocol.kinematics.OmniKinematics` (re-exported here); this module
adds what the controllers need on top of it:

* `LinearWorldModel`: the position dynamics written with the *world-frame* velocity as the
  input, ``p[k+1] = p[k] + dt * v_world[k]``, ``theta[k+1] = theta[k] + dt * w[k]``:
  exactly linear (three integrators), so the navigation MPC is a QP.
* `world_to_body_command`: the exact inverse of the arc step. Holding the body twist
  ``v_b`` and ``w`` for ``dt`` moves the robot by
  ``dt * sinc(w dt / 2) * R(theta + w dt / 2) v_b`` (`protocol.kinematics.step_exact`), so
  ``v_b = R(-(theta + w dt / 2)) v_world / sinc(w dt / 2)`` makes the real robot land exactly
  where the linear model predicts, at every sample instant.
* `InputPolygon`: the honest linear inner approximation of the body-frame input box.
  ``|vx|, |vy| <= v_max`` in the body frame is a square that turns with the (changing,
  unknown over the horizon) heading. A regular polygon inscribed in the disc of radius
  ``v_max * sinc(w_max dt / 2)`` lies inside that disc, which lies inside the square for
  every heading; the ``1 / sinc`` of the exact inverse can then not push the body command out
  of the disc. `InputPolygon` is symmetric about both axes (its side count is a multiple
  of 4), so shrinking one component of a point of it keeps the point inside.
* `chord_sagitta`: how far the circular arc driven during one step bulges beyond its chord,
  the margin a state constraint checked at sample instants needs to hold in between.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from agents.control.errors import StateError
from protocol.kinematics import (
    OmniKinematics,
    body_to_world,
    step_exact,
    step_exact_batch,
    world_to_body,
    wrap_angle,
)

__all__ = [
    "BodyTwist",
    "InputPolygon",
    "LinearWorldModel",
    "OmniKinematics",
    "arc_gain",
    "body_to_world",
    "chord_sagitta",
    "finite3",
    "step_exact",
    "step_exact_batch",
    "world_to_body",
    "world_to_body_command",
    "wrap_angle",
]


class BodyTwist(NamedTuple):
    """A velocity command in the robot's body frame: ``vx, vy`` [m/s], ``w`` [rad/s]."""

    vx: float
    vy: float
    w: float


def finite3(values: object, what: str = "state (x, y, theta)") -> tuple[float, float, float]:
    """Three finite floats from a pose or twist (sequence or array); `StateError` otherwise
    (e.g. an untracked mocap pose passed on as NaN)."""
    try:
        a, b, c = (float(v) for v in values)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise StateError(f"expected a {what}, got {values!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        raise StateError(f"{what} must be finite, got ({a}, {b}, {c})")
    return (a, b, c)


def arc_gain(w: float, dt: float) -> float:
    """``sinc(w dt / 2) = sin(w dt / 2) / (w dt / 2)``: the length of the arc's chord over the
    arc's length, for a body twist held ``dt`` [s] while turning at ``w`` [rad/s]."""
    a = 0.5 * w * dt
    if abs(a) < 1e-4:
        return 1.0 - a * a / 6.0
    return math.sin(a) / a


def world_to_body_command(theta: float, vx_w: float, vy_w: float, w: float, dt: float) -> BodyTwist:
    """The body twist that, held for ``dt`` [s] from heading ``theta`` [rad] while turning at
    ``w`` [rad/s], displaces the robot by exactly ``dt * (vx_w, vy_w)`` (world frame, m/s).

    Exact inverse of `protocol.kinematics.step_exact`: rotate by the mid-step heading
    ``theta + w dt / 2`` and divide by `arc_gain`. Its speed is ``|v_w| / arc_gain(w, dt)``.
    """
    phi = theta + 0.5 * w * dt
    c, s = math.cos(phi), math.sin(phi)
    g = arc_gain(w, dt)
    return BodyTwist((c * vx_w + s * vy_w) / g, (-s * vx_w + c * vy_w) / g, w)


def chord_sagitta(speed: float, w: float, dt: float) -> float:
    """Largest distance [m] between the arc driven in ``dt`` [s] at ``speed`` [m/s] (body
    frame) and ``w`` [rad/s] and its chord: ``(L / 2) tan(|w| dt / 4)`` for chord length
    ``L = speed dt arc_gain``."""
    chord = speed * dt * arc_gain(w, dt)
    return 0.5 * chord * math.tan(0.25 * abs(w) * dt)


@dataclass(frozen=True)
class InputPolygon:
    """Regular ``sides``-gon inscribed in the disc of radius ``radius`` [m/s] (world-frame
    velocity), written as ``sides / 2`` two-sided rows ``|normals[i] @ v| <= apothem``.

    Vertices sit at angles ``2 pi k / sides``; with ``sides`` a multiple of 4 the polygon is
    symmetric about both axes.
    """

    radius: float
    sides: int = 16
    normals: np.ndarray = field(init=False, repr=False, compare=False)
    apothem: float = field(init=False, compare=False)

    def __post_init__(self) -> None:
        if self.sides < 4 or self.sides % 4:
            raise ValueError(f"sides must be a multiple of 4 (>= 4), got {self.sides}")
        if not self.radius > 0:
            raise ValueError(f"radius must be positive, got {self.radius}")
        angles = (2.0 * np.arange(self.sides // 2) + 1.0) * math.pi / self.sides
        normals = np.column_stack((np.cos(angles), np.sin(angles)))
        normals.setflags(write=False)
        object.__setattr__(self, "normals", normals)
        object.__setattr__(self, "apothem", self.radius * math.cos(math.pi / self.sides))

    @classmethod
    def for_robot(cls, kin: OmniKinematics, dt: float, sides: int = 16) -> InputPolygon:
        """The polygon of world velocities whose exact body command (`world_to_body_command`
        with ``|w| <= kin.w_max``) respects ``kin``'s body box for every heading."""
        return cls(kin.v_max * arc_gain(kin.w_max, dt), sides)

    @property
    def rows(self) -> int:
        """Number of two-sided constraint rows (``sides / 2``)."""
        return self.sides // 2

    def contains(self, vx: float, vy: float, tol: float = 1e-12) -> bool:
        """Whether the world velocity ``(vx, vy)`` [m/s] is inside the polygon."""
        proj = self.normals @ np.array((vx, vy))
        return bool(np.max(np.abs(proj)) <= self.apothem + tol)

    def scale_into(self, vx: float, vy: float) -> tuple[float, float]:
        """``(vx, vy)`` shrunk toward 0 just enough to lie in the polygon (unchanged if in)."""
        n = self.normals
        worst = max(abs(n[i, 0] * vx + n[i, 1] * vy) for i in range(n.shape[0]))
        if worst <= self.apothem:
            return (vx, vy)
        s = self.apothem / worst
        return (vx * s, vy * s)


@dataclass(frozen=True)
class LinearWorldModel:
    """``x[k+1] = A x[k] + B u[k]`` with state ``x = (x, y, theta)`` (world, m and rad) and
    input ``u = (vx_world, vy_world, w)`` (m/s, rad/s): ``A = I``, ``B = dt I``.

    Exact at the sample instants for the real robot when ``u`` is sent as
    `world_to_body_command` (module docstring).
    """

    dt: float

    def __post_init__(self) -> None:
        if not self.dt > 0:
            raise ValueError(f"dt must be positive, got {self.dt}")

    @property
    def A(self) -> np.ndarray:  # noqa: N802 - the maths' name
        return np.eye(3)

    @property
    def B(self) -> np.ndarray:  # noqa: N802 - the maths' name
        return self.dt * np.eye(3)

    def predict(self, x0: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """States ``(N + 1, 3)`` from ``x0`` under ``inputs`` ``(N, 3)``; row 0 is ``x0``."""
        out = np.empty((inputs.shape[0] + 1, 3))
        out[0] = x0
        np.cumsum(inputs * self.dt, axis=0, out=out[1:])
        out[1:] += x0
        return out
