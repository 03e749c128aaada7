"""Operator inputs as pure functions: the keyboard map and the teleop stream (seq, deadman,
release burst). The gamepad map is in test_gamepad.py (it needs evdev)."""

from __future__ import annotations

import pytest

from hil import keyboard
from hil.teleop import RELEASED, InputSample, TeleopStream

# -- keyboard --------------------------------------------------------------------------------


def keys(text: str, state: keyboard.KeyboardState | None = None) -> keyboard.KeyboardState:
    state = state or keyboard.KeyboardState()
    for ch in text:
        state = keyboard.apply_key(state, ch)
    return state


def test_keys_set_velocities_in_steps_up_to_the_limits() -> None:
    assert keys("w") == keyboard.KeyboardState(vx=0.125)
    assert keys("wwwwwwww").vx == 0.5  # clamped at v_max
    assert keys("ssssss").vx == -0.5
    assert keys("a").vy == 0.125 and keys("d").vy == -0.125  # a = left = +vy
    assert keys("q").w == pytest.approx(0.2) and keys("eeeeee").w == pytest.approx(-0.8)
    assert keys("wws").vx == 0.125  # no float drift: on the step grid
    assert keys("WAQ") == keys("waq")  # upper case like lower case
    assert keys("wz?\x1b") == keys("w")  # other keys are ignored


def test_space_toggles_the_deadman_and_release_zeroes_the_velocity() -> None:
    held = keys("ww ")
    assert held.deadman and held.vx == 0.25
    assert keyboard.sample(held) == InputSample(0.25, 0.0, 0.0, True)
    released = keys(" ", held)
    assert released == keyboard.KeyboardState()
    assert keyboard.sample(released) == RELEASED


def test_stop_keys_zero_the_velocity_but_keep_the_deadman() -> None:
    for stop in "xk":
        state = keys(f" wwaq{stop}")
        assert state == keyboard.KeyboardState(deadman=True)


def test_keyboard_limits_follow_the_settings() -> None:
    settings = keyboard.KeyboardSettings(v_max=0.3, w_max=0.6, steps=3)
    state = keyboard.KeyboardState()
    for _ in range(5):
        state = keyboard.apply_key(state, "w", settings)
    assert state.vx == pytest.approx(0.3)
    assert "vx +0.300" in keyboard.status_line(state)


# -- teleop stream -----------------------------------------------------------------------------


def test_stream_publishes_only_while_held_plus_a_release_burst() -> None:
    stream = TeleopStream("rosie1", 0.5, 0.8)
    held = InputSample(0.2, 0.0, 0.1, True)
    out = [
        stream.step(k * 0.02, s) for k, s in enumerate([RELEASED] * 3 + [held] * 4 + [RELEASED] * 6)
    ]
    assert out[:3] == [None, None, None]
    sent = [m for m in out if m is not None]
    assert [m.seq for m in sent] == list(range(7))
    assert [m.deadman for m in sent] == [True] * 4 + [False] * 3
    assert all((m.vx, m.vy, m.w) == (0.0, 0.0, 0.0) for m in sent[4:])
    assert out[-3:] == [None, None, None]  # then silence
    assert all(m.robot == "rosie1" for m in sent)


def test_stream_clips_to_the_human_limits_and_drops_non_finite_values() -> None:
    stream = TeleopStream("rosie1", 0.5, 0.8)
    m = stream.step(1.0, InputSample(3.0, -2.0, float("nan"), True))
    assert (m.vx, m.vy, m.w) == (0.5, -0.5, 0.0)


def test_stream_finish_releases_a_held_deadman() -> None:
    stream = TeleopStream("rosie1", 0.5, 0.8)
    assert stream.finish(0.0) == []
    stream.step(0.0, InputSample(0.1, 0.0, 0.0, True))
    burst = stream.finish(0.02)
    assert [m.deadman for m in burst] == [False, False, False]
    strict = TeleopStream("rosie1", 0.5, 0.8, release_repeats=0)
    strict.step(0.0, InputSample(0.1, 0.0, 0.0, True))
    assert strict.step(0.02, RELEASED) is None and strict.finish(0.04) == []
