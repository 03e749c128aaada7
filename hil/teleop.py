"""Operator input samples -> `protocol.messages.Teleop` messages (pure).

Every input device (gamepad, keyboard, script) is reduced to an `InputSample` per tick:
a body-frame twist ``(vx [m/s], vy [m/s], w [rad/s])`` and whether the deadman is held.
`TeleopStream` turns the samples into messages at the node's rate (50 Hz):

* while the deadman is held: one message per tick, ``deadman = True``, the twist clipped to
  the human limits, ``seq`` counting up from 0;
* when it is released (and when the node stops while it is held): ``release_repeats``
  (default 3, 60 ms at 50 Hz) messages with ``deadman = False`` and a zero twist, so the agent
  drops the human's input at once instead of after its 0.2 s staleness bound (teleop is
  best-effort, so one message could be lost); then nothing at all until the deadman is held
  again. Set ``release_repeats = 0`` for strict silence.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from protocol.messages import Teleop

__all__ = ["RELEASED", "InputSample", "TeleopStream"]


class InputSample(NamedTuple):
    """What the operator asks for now: body-frame twist (m/s, m/s, rad/s) and the deadman."""

    vx: float
    vy: float
    w: float
    deadman: bool


RELEASED = InputSample(0.0, 0.0, 0.0, False)
"""No input: deadman released."""


def _clip(value: float, limit: float) -> float:
    if not math.isfinite(value):
        return 0.0
    return min(max(value, -limit), limit)


class TeleopStream:
    """Messages for ``robot`` from one `InputSample` per tick (module docstring); human
    limits ``v_max`` [m/s] and ``w_max`` [rad/s]."""

    def __init__(self, robot: str, v_max: float, w_max: float, release_repeats: int = 3) -> None:
        if release_repeats < 0:
            raise ValueError(f"release_repeats must be >= 0, got {release_repeats}")
        self.robot = robot
        self.v_max = v_max
        self.w_max = w_max
        self.release_repeats = release_repeats
        self.seq = 0
        self.held = False
        self._release_left = 0

    def _message(self, t: float, vx: float, vy: float, w: float, deadman: bool) -> Teleop:
        msg = Teleop(t=t, seq=self.seq, robot=self.robot, vx=vx, vy=vy, w=w, deadman=deadman)
        self.seq += 1
        return msg

    def step(self, t: float, sample: InputSample) -> Teleop | None:
        """The message to publish at time ``t`` [s] for ``sample``, or None (nothing)."""
        if sample.deadman:
            self.held = True
            self._release_left = 0
            return self._message(
                t,
                _clip(sample.vx, self.v_max),
                _clip(sample.vy, self.v_max),
                _clip(sample.w, self.w_max),
                True,
            )
        if self.held:
            self.held = False
            self._release_left = self.release_repeats
        if self._release_left > 0:
            self._release_left -= 1
            return self._message(t, 0.0, 0.0, 0.0, False)
        return None

    def finish(self, t: float) -> list[Teleop]:
        """Messages to send when the node stops at ``t`` [s]: the release burst if the deadman
        is held or a burst is under way, else none."""
        out = []
        while (msg := self.step(t, RELEASED)) is not None:
            out.append(msg)
        return out
