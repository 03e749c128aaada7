"""Keyboard teleop: keys -> operator input (pure; the terminal itself is `hil.node`'s).

A terminal reports key presses but no releases, so the keys *set* a velocity that holds until
changed (like ROS' ``teleop_twist_keyboard``), and the deadman is a toggle:

=========  ================================================================
key        effect (body frame: vx forward, vy left, w counter-clockwise)
=========  ================================================================
space      toggle the deadman; releasing it also zeroes every velocity, so
           holding it again starts from rest
w / s      vx up / down by one step (``v_max / steps``, 0.125 m/s)
a / d      vy up (left) / down (right) by one step
q / e      w up (counter-clockwise) / down by one step (0.2 rad/s)
x or k     every velocity to zero (the deadman stays as it is)
Ctrl-C     quit (the node releases the deadman first)
=========  ================================================================

Upper-case letters act like lower-case ones; other keys are ignored. Velocities are clamped
to the human limits (``hil.v_max``, ``hil.w_max``). Velocity keys act while the deadman is
released too, but nothing is sent until it is held (a key pressed then only changes what
will be sent; the status line shows it).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from hil.teleop import InputSample

__all__ = ["HELP", "KeyboardSettings", "KeyboardState", "apply_key", "sample", "status_line"]

HELP = (
    "keyboard teleop: space = deadman on/off, w/s = forward/back, a/d = left/right, "
    "q/e = turn left/right, x or k = stop, Ctrl-C = quit"
)


@dataclass(frozen=True, slots=True)
class KeyboardSettings:
    """Human limits ``v_max`` [m/s], ``w_max`` [rad/s] and the number of ``steps`` from 0 to
    a limit."""

    v_max: float = 0.5
    w_max: float = 0.8
    steps: int = 4

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise ValueError(f"steps must be >= 1, got {self.steps}")


@dataclass(frozen=True, slots=True)
class KeyboardState:
    """The velocity set so far (body frame, m/s and rad/s) and the deadman toggle."""

    vx: float = 0.0
    vy: float = 0.0
    w: float = 0.0
    deadman: bool = False


def _stepped(value: float, direction: int, limit: float, steps: int) -> float:
    step = limit / steps
    level = round(value / step) + direction  # stay on the grid of steps, no float drift
    level = max(-steps, min(steps, level))
    return level * step


_MOVES = {
    "w": ("vx", +1),
    "s": ("vx", -1),
    "a": ("vy", +1),
    "d": ("vy", -1),
    "q": ("w", +1),
    "e": ("w", -1),
}


def apply_key(
    state: KeyboardState, key: str, settings: KeyboardSettings = KeyboardSettings()
) -> KeyboardState:
    """The state after one key (a single character; others are ignored)."""
    k = key.lower()
    if k == " ":
        if state.deadman:
            return KeyboardState()
        return replace(state, deadman=True)
    if k in ("x", "k"):
        return replace(state, vx=0.0, vy=0.0, w=0.0)
    move = _MOVES.get(k)
    if move is None:
        return state
    name, direction = move
    limit = settings.w_max if name == "w" else settings.v_max
    value = _stepped(getattr(state, name), direction, limit, settings.steps)
    return replace(state, **{name: value})


def sample(state: KeyboardState) -> InputSample:
    """The operator's input for this state."""
    return InputSample(state.vx, state.vy, state.w, state.deadman)


def status_line(state: KeyboardState) -> str:
    """One line for the terminal: deadman and velocity."""
    held = "HELD    " if state.deadman else "released"
    return f"deadman {held}  vx {state.vx:+.3f} m/s  vy {state.vy:+.3f} m/s  w {state.w:+.3f} rad/s"
