"""Gamepad teleop: evdev events -> operator input (pure; the device itself is `hil.node`'s).

Default mapping (an Xbox- or PlayStation-style pad as the Linux kernel reports it):

==============================  =============================================================
control                         effect (body frame)
==============================  =============================================================
left stick up / down (ABS_Y)    vx forward / back, up to ``hil.v_max`` (0.5 m/s)
left stick left / right (ABS_X) vy left / right, up to ``hil.v_max``
right stick left / right        w counter-clockwise / clockwise, up to ``hil.w_max``
(ABS_RX)                        (0.8 rad/s)
left shoulder (BTN_TL)          deadman: input counts only while it is held (``--deadman``)
==============================  =============================================================

Each axis is normalised to [-1, 1] from the range the device reports (``AbsInfo`` min/max;
"up" and "left" are the minimum on every common pad, hence the minus signs of the mapping),
then a dead zone (default 0.1 of the half range) is cut out and the rest rescaled, so the
command is 0 around the centre and continuous beyond. Events are anything with ``type``,
``code`` and ``value`` (e.g. ``evdev.InputEvent``). Event codes are the kernel's
(``linux/input-event-codes.h``); they are spelled out here so that this module does not need
evdev installed (tests check them against ``evdev.ecodes``).

The device listing and error messages are built here too; `hil.node` gathers the facts.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

from hil.teleop import InputSample

__all__ = [
    "ABS_RX",
    "ABS_X",
    "ABS_Y",
    "BTN_TL",
    "EV_ABS",
    "EV_KEY",
    "EV_SYN",
    "SYN_DROPPED",
    "SYN_REPORT",
    "AxisRange",
    "DeviceInfo",
    "GamepadMapping",
    "GamepadState",
    "InputEventLike",
    "apply_event",
    "apply_events",
    "axis_ranges",
    "code_name",
    "command",
    "dead_zone",
    "describe_devices",
    "missing_capabilities",
    "no_gamepad_message",
    "normalise",
    "parse_button",
    "state_from_device",
]

# linux/input-event-codes.h
EV_SYN = 0x00
EV_KEY = 0x01
EV_ABS = 0x03
SYN_REPORT = 0
SYN_DROPPED = 3
ABS_X = 0x00
ABS_Y = 0x01
ABS_RX = 0x03
BTN_TL = 0x136
BTN_GAMEPAD = 0x130
BTN_JOYSTICK = 0x120

_NAMES = {
    (EV_ABS, ABS_X): "ABS_X",
    (EV_ABS, ABS_Y): "ABS_Y",
    (EV_ABS, 0x02): "ABS_Z",
    (EV_ABS, ABS_RX): "ABS_RX",
    (EV_ABS, 0x04): "ABS_RY",
    (EV_ABS, 0x05): "ABS_RZ",
    (EV_KEY, BTN_TL): "BTN_TL",
    (EV_KEY, 0x137): "BTN_TR",
    (EV_KEY, 0x130): "BTN_SOUTH",
    (EV_KEY, 0x131): "BTN_EAST",
    (EV_KEY, 0x133): "BTN_NORTH",
    (EV_KEY, 0x134): "BTN_WEST",
    (EV_KEY, 0x138): "BTN_TL2",
    (EV_KEY, 0x139): "BTN_TR2",
}
_BUTTONS = {name: code for (kind, code), name in _NAMES.items() if kind == EV_KEY}
_BUTTONS.update({"BTN_A": 0x130, "BTN_B": 0x131, "BTN_X": 0x133, "BTN_Y": 0x134})


class InputEventLike(Protocol):
    """An evdev event: ``type`` (EV_*), ``code`` and integer ``value``."""

    type: int
    code: int
    value: int


def code_name(kind: int, code: int) -> str:
    """Readable name of an event code (``ABS_X``, ``BTN_TL``; else the number)."""
    name = _NAMES.get((kind, code))
    if name is not None:
        return name
    return f"{'ABS' if kind == EV_ABS else 'KEY'}#{code}"


def parse_button(name: str) -> int:
    """The key code of a button name (``BTN_TL``, ``BTN_SOUTH``, ``BTN_A``, or a number);
    `ValueError` listing the known names otherwise."""
    text = name.strip().upper()
    if text.isdigit():
        return int(text)
    if text in _BUTTONS:
        return _BUTTONS[text]
    if not text.startswith("BTN_"):
        text = "BTN_" + text
        if text in _BUTTONS:
            return _BUTTONS[text]
    raise ValueError(
        f"unknown button {name!r} (known: {', '.join(sorted(_BUTTONS))}, or a key code number)"
    )


@dataclass(frozen=True, slots=True)
class AxisRange:
    """The raw range of an axis as the device reports it (``AbsInfo.min``/``max``)."""

    minimum: int
    maximum: int


@dataclass(frozen=True, slots=True)
class GamepadMapping:
    """Which axes drive ``vx``, ``vy``, ``w`` and with which sign, the deadman button, and
    the ``dead_zone`` as a fraction of the half range (module docstring)."""

    vx_axis: int = ABS_Y
    vx_sign: float = -1.0
    vy_axis: int = ABS_X
    vy_sign: float = -1.0
    w_axis: int = ABS_RX
    w_sign: float = -1.0
    deadman: int = BTN_TL
    dead_zone: float = 0.1

    def __post_init__(self) -> None:
        if not 0.0 <= self.dead_zone < 1.0:
            raise ValueError(f"dead_zone must be in [0, 1), got {self.dead_zone}")

    @property
    def axes(self) -> tuple[int, int, int]:
        return (self.vx_axis, self.vy_axis, self.w_axis)


@dataclass(frozen=True, slots=True)
class GamepadState:
    """Normalised positions in [-1, 1] of the three mapped axes and the deadman button."""

    vx: float = 0.0
    vy: float = 0.0
    w: float = 0.0
    deadman: bool = False


def normalise(value: int, rng: AxisRange) -> float:
    """A raw axis value mapped linearly to [-1, 1] (centre of the range -> 0), clipped."""
    half = 0.5 * (rng.maximum - rng.minimum)
    if half <= 0:
        return 0.0
    centre = 0.5 * (rng.maximum + rng.minimum)
    return max(-1.0, min(1.0, (value - centre) / half))


def dead_zone(n: float, zone: float) -> float:
    """0 for ``|n| <= zone``, else ``sign(n) (|n| - zone) / (1 - zone)``: continuous, and
    reaching +-1 at the ends."""
    a = abs(n)
    if a <= zone:
        return 0.0
    return math.copysign((a - zone) / (1.0 - zone), n)


def apply_event(
    state: GamepadState,
    event: InputEventLike,
    ranges: Mapping[int, AxisRange],
    mapping: GamepadMapping = GamepadMapping(),
) -> GamepadState:
    """The state after one event; events of other axes and buttons leave it unchanged."""
    if event.type == EV_ABS:
        rng = ranges.get(event.code)
        if rng is None:
            return state
        n = normalise(event.value, rng)
        if event.code == mapping.vx_axis:
            state = replace(state, vx=n)
        if event.code == mapping.vy_axis:
            state = replace(state, vy=n)
        if event.code == mapping.w_axis:
            state = replace(state, w=n)
        return state
    if event.type == EV_KEY and event.code == mapping.deadman:
        return replace(state, deadman=event.value != 0)  # 1 pressed, 2 autorepeat, 0 released
    return state


def apply_events(
    state: GamepadState,
    events: Iterable[InputEventLike],
    ranges: Mapping[int, AxisRange],
    mapping: GamepadMapping = GamepadMapping(),
) -> GamepadState:
    """`apply_event` over a sequence of events."""
    for event in events:
        state = apply_event(state, event, ranges, mapping)
    return state


def state_from_device(
    abs_values: Mapping[int, int],
    pressed: Iterable[int],
    ranges: Mapping[int, AxisRange],
    mapping: GamepadMapping = GamepadMapping(),
) -> GamepadState:
    """The state read directly from the device (current axis values, pressed keys): at start
    and after the kernel dropped events (``SYN_DROPPED``)."""

    def axis(code: int) -> float:
        rng = ranges.get(code)
        return normalise(abs_values[code], rng) if rng is not None and code in abs_values else 0.0

    return GamepadState(
        axis(mapping.vx_axis),
        axis(mapping.vy_axis),
        axis(mapping.w_axis),
        mapping.deadman in set(pressed),
    )


def command(
    state: GamepadState,
    mapping: GamepadMapping = GamepadMapping(),
    v_max: float = 0.5,
    w_max: float = 0.8,
) -> InputSample:
    """The operator's input: the dead-zoned axes scaled to the human limits ``v_max`` [m/s]
    and ``w_max`` [rad/s] (body frame), and the deadman."""
    z = mapping.dead_zone
    return InputSample(
        mapping.vx_sign * dead_zone(state.vx, z) * v_max + 0.0,
        mapping.vy_sign * dead_zone(state.vy, z) * v_max + 0.0,
        mapping.w_sign * dead_zone(state.w, z) * w_max + 0.0,
        state.deadman,
    )


# -- capabilities and device listing ----------------------------------------------------------


def _codes(entries: Sequence[Any]) -> list[int]:
    """Codes of a capabilities list (evdev gives ``(code, AbsInfo)`` pairs for axes)."""
    return [e[0] if isinstance(e, (tuple, list)) else int(e) for e in entries]


def axis_ranges(capabilities: Mapping[int, Sequence[Any]]) -> dict[int, AxisRange]:
    """Axis ranges from ``InputDevice.capabilities()`` (``{EV_ABS: [(code, AbsInfo)]}``)."""
    out = {}
    for entry in capabilities.get(EV_ABS, ()):
        if isinstance(entry, (tuple, list)) and len(entry) == 2:
            code, info = entry
            out[int(code)] = AxisRange(int(info.min), int(info.max))
    return out


def missing_capabilities(
    capabilities: Mapping[int, Sequence[Any]], mapping: GamepadMapping = GamepadMapping()
) -> list[str]:
    """Names of the mapped axes and button the device lacks (empty: usable)."""
    axes = set(_codes(capabilities.get(EV_ABS, ())))
    keys = set(_codes(capabilities.get(EV_KEY, ())))
    missing = [code_name(EV_ABS, a) for a in dict.fromkeys(mapping.axes) if a not in axes]
    if mapping.deadman not in keys:
        missing.append(code_name(EV_KEY, mapping.deadman))
    return missing


@dataclass(frozen=True, slots=True)
class DeviceInfo:
    """An input device found: its ``path``, ``name`` and which mapped controls it lacks."""

    path: str
    name: str
    missing: tuple[str, ...] = ()

    @property
    def usable(self) -> bool:
        return not self.missing


def describe_devices(devices: Sequence[DeviceInfo]) -> str:
    """The devices on one line: path, name, and usable or what it lacks."""
    items = []
    for d in devices:
        verdict = "usable" if d.usable else f"lacks {', '.join(d.missing)}"
        items.append(f"{d.path} {d.name!r} ({verdict})")
    return ", ".join(items)


def no_gamepad_message(
    requested: str | None,
    devices: Sequence[DeviceInfo],
    unreadable: Sequence[str] = (),
    reason: str = "",
) -> str:
    """The one-line error when no usable gamepad was found: ``requested`` is the
    ``--device`` path (None: auto-detection), ``reason`` why it failed; lists the devices
    found, or says that none were found or that they cannot be read."""
    if requested:
        parts = [f"cannot use {requested}" + (f": {reason}" if reason else "")]
    else:
        parts = ["no usable gamepad found"]
    if devices:
        parts.append(f"input devices found: {describe_devices(devices)}")
    if unreadable:
        parts.append(
            f"no permission to read {', '.join(unreadable)} (add your user to the 'input' "
            "group, or give the process access to /dev/input)"
        )
    if not devices and not unreadable:
        parts.append(
            "no input devices found under /dev/input (is the gamepad connected and paired? "
            "in a container, pass the device through)"
        )
    parts.append("use --keyboard or --script FILE to drive without a gamepad")
    return "; ".join(parts)
