"""The evdev gamepad: the pure event mapping fed with `evdev.InputEvent`s, the device
discovery and its errors with a fake evdev, and the node's reader over a pipe."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import ClassVar

import pytest

evdev = pytest.importorskip("evdev")  # the [joystick] extra
from evdev import ecodes  # noqa: E402

from hil import gamepad, node  # noqa: E402
from hil.errors import GamepadError  # noqa: E402
from hil.gamepad import AxisRange, GamepadMapping, GamepadState  # noqa: E402

# -- gamepad ---------------------------------------------------------------------------------

XBOX = {ecodes.ABS_X: AxisRange(-32768, 32767), ecodes.ABS_Y: AxisRange(-32768, 32767)}
XBOX[ecodes.ABS_RX] = AxisRange(-32768, 32767)
PS4 = {code: AxisRange(0, 255) for code in (ecodes.ABS_X, ecodes.ABS_Y, ecodes.ABS_RX)}


def ev(kind: int, code: int, value: int) -> evdev.InputEvent:
    return evdev.InputEvent(0, 0, kind, code, value)


def test_event_codes_match_the_kernel_names() -> None:
    assert gamepad.EV_ABS == ecodes.EV_ABS and gamepad.EV_KEY == ecodes.EV_KEY
    assert gamepad.EV_SYN == ecodes.EV_SYN and gamepad.SYN_DROPPED == ecodes.SYN_DROPPED
    assert (gamepad.ABS_X, gamepad.ABS_Y, gamepad.ABS_RX) == (
        ecodes.ABS_X,
        ecodes.ABS_Y,
        ecodes.ABS_RX,
    )
    assert gamepad.BTN_TL == ecodes.BTN_TL
    for name in ("BTN_TL", "BTN_TR", "BTN_SOUTH", "BTN_EAST", "BTN_NORTH", "BTN_WEST"):
        assert gamepad.parse_button(name) == ecodes.ecodes[name]
    assert gamepad.parse_button("tl") == ecodes.BTN_TL
    assert gamepad.parse_button("311") == 311
    with pytest.raises(ValueError, match="known"):
        gamepad.parse_button("BTN_BOGUS")


def test_sticks_map_to_body_frame_velocities_at_the_human_limits() -> None:
    state = gamepad.apply_events(
        GamepadState(),
        [
            ev(ecodes.EV_ABS, ecodes.ABS_Y, -32768),  # left stick fully up
            ev(ecodes.EV_ABS, ecodes.ABS_X, -32768),  # ... and fully left
            ev(ecodes.EV_ABS, ecodes.ABS_RX, 32767),  # right stick fully right
            ev(ecodes.EV_KEY, ecodes.BTN_TL, 1),
            ev(ecodes.EV_SYN, ecodes.SYN_REPORT, 0),
        ],
        XBOX,
    )
    vx, vy, w, deadman = gamepad.command(state, GamepadMapping(), 0.5, 0.8)
    assert vx == pytest.approx(0.5)  # up = forward
    assert vy == pytest.approx(0.5)  # left = +vy
    assert w == pytest.approx(-0.8)  # right = clockwise
    assert deadman


def test_ps4_ranges_and_the_dead_zone() -> None:
    centre = gamepad.apply_events(
        GamepadState(),
        [ev(ecodes.EV_ABS, c, v) for c, v in ((ecodes.ABS_X, 128), (ecodes.ABS_Y, 140))],
        PS4,
    )
    assert gamepad.command(centre)[:3] == (0.0, 0.0, 0.0)  # within 0.1 of the centre
    down = gamepad.apply_event(GamepadState(), ev(ecodes.EV_ABS, ecodes.ABS_Y, 255), PS4)
    assert gamepad.command(down).vx == pytest.approx(-0.5)
    half = gamepad.apply_event(GamepadState(), ev(ecodes.EV_ABS, ecodes.ABS_Y, 0), PS4)
    assert gamepad.command(half, GamepadMapping(dead_zone=0.0), 0.3, 0.8).vx == pytest.approx(0.3)


def test_dead_zone_is_continuous_and_reaches_the_ends() -> None:
    assert gamepad.dead_zone(0.1, 0.1) == 0.0
    assert gamepad.dead_zone(0.1000001, 0.1) == pytest.approx(0.0, abs=1e-6)
    assert gamepad.dead_zone(1.0, 0.1) == 1.0 and gamepad.dead_zone(-1.0, 0.1) == -1.0
    assert gamepad.dead_zone(0.55, 0.1) == pytest.approx(0.5)


def test_deadman_press_autorepeat_release_and_other_buttons() -> None:
    s = GamepadState()
    s = gamepad.apply_event(s, ev(ecodes.EV_KEY, ecodes.BTN_TL, 1), XBOX)
    assert s.deadman
    s = gamepad.apply_event(s, ev(ecodes.EV_KEY, ecodes.BTN_TL, 2), XBOX)  # autorepeat
    assert s.deadman
    s = gamepad.apply_event(s, ev(ecodes.EV_KEY, ecodes.BTN_SOUTH, 0), XBOX)  # other button
    assert s.deadman
    s = gamepad.apply_event(s, ev(ecodes.EV_KEY, ecodes.BTN_TL, 0), XBOX)
    assert not s.deadman
    other = GamepadMapping(deadman=ecodes.BTN_SOUTH)
    assert gamepad.apply_event(GamepadState(), ev(ecodes.EV_KEY, ecodes.BTN_SOUTH, 1), XBOX, other)
    # an unmapped axis (a trigger) changes nothing
    assert gamepad.apply_event(s, ev(ecodes.EV_ABS, ecodes.ABS_Z, 255), XBOX) == s


def test_state_from_device_after_dropped_events() -> None:
    s = gamepad.state_from_device(
        {ecodes.ABS_Y: -32768, ecodes.ABS_X: 0, ecodes.ABS_RX: 0}, [ecodes.BTN_TL], XBOX
    )
    assert s.deadman and gamepad.command(s).vx == pytest.approx(0.5)


def test_capabilities_and_device_listing() -> None:
    info = evdev.AbsInfo(0, -32768, 32767, 16, 128, 0)
    pad = {
        ecodes.EV_ABS: [(ecodes.ABS_X, info), (ecodes.ABS_Y, info), (ecodes.ABS_RX, info)],
        ecodes.EV_KEY: [ecodes.BTN_SOUTH, ecodes.BTN_TL],
    }
    kbd = {ecodes.EV_KEY: [ecodes.KEY_A, ecodes.KEY_B]}
    assert gamepad.missing_capabilities(pad) == []
    assert gamepad.missing_capabilities(kbd) == ["ABS_Y", "ABS_X", "ABS_RX", "BTN_TL"]
    assert gamepad.axis_ranges(pad)[ecodes.ABS_X] == AxisRange(-32768, 32767)
    devices = [
        gamepad.DeviceInfo("/dev/input/event3", "AT keyboard", ("ABS_Y", "BTN_TL")),
        gamepad.DeviceInfo("/dev/input/event7", "Xbox Wireless Controller"),
    ]
    text = gamepad.describe_devices(devices)
    assert "/dev/input/event3 'AT keyboard' (lacks ABS_Y, BTN_TL)" in text
    assert "/dev/input/event7 'Xbox Wireless Controller' (usable)" in text
    assert "\n" not in gamepad.no_gamepad_message(None, devices, ["/dev/input/event9"])


# -- device discovery with a fake evdev -----------------------------------------------------------


class FakeDevice:
    """What `open_gamepad` uses of `evdev.InputDevice`."""

    TABLE: ClassVar[dict[str, tuple[str, dict | None]]] = {}

    def __init__(self, path: str) -> None:
        if path not in self.TABLE:
            raise FileNotFoundError(path)
        name, caps = self.TABLE[path]
        if caps is None:
            raise PermissionError(path)
        self.path, self.name, self._caps = path, name, caps
        self.closed = False

    def capabilities(self) -> dict:
        return self._caps

    def close(self) -> None:
        self.closed = True


@pytest.fixture
def fake_evdev(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    info = evdev.AbsInfo(0, -32768, 32767, 16, 128, 0)
    pad = {
        ecodes.EV_ABS: [(c, info) for c in (ecodes.ABS_X, ecodes.ABS_Y, ecodes.ABS_RX)],
        ecodes.EV_KEY: [ecodes.BTN_SOUTH, ecodes.BTN_TL],
    }
    FakeDevice.TABLE = {
        "/dev/input/event3": ("AT Translated Set 2 keyboard", {ecodes.EV_KEY: [ecodes.KEY_A]}),
        "/dev/input/event7": ("Xbox Wireless Controller", pad),
    }
    listed = ["/dev/input/event7", "/dev/input/event3"]
    monkeypatch.setattr(evdev, "list_devices", lambda *a, **k: list(listed))
    monkeypatch.setattr(evdev, "InputDevice", FakeDevice)
    monkeypatch.setattr(node, "INPUT_DIR", str(tmp_path))  # no real /dev/input files
    return listed


def test_open_gamepad_finds_the_first_usable_pad(fake_evdev: list[str]) -> None:
    dev = node.open_gamepad(None, GamepadMapping())
    assert dev.path == "/dev/input/event7" and not dev.closed


def test_a_missing_device_lists_the_devices_found(fake_evdev: list[str]) -> None:
    with pytest.raises(GamepadError) as info:
        node.open_gamepad("/dev/input/event9", GamepadMapping())
    message = str(info.value)
    assert message.startswith("cannot use /dev/input/event9: no such input device")
    assert "/dev/input/event7 'Xbox Wireless Controller' (usable)" in message
    assert "/dev/input/event3 'AT Translated Set 2 keyboard' (lacks" in message


def test_a_device_without_the_mapped_controls_is_refused(fake_evdev: list[str]) -> None:
    with pytest.raises(GamepadError, match="lacks ABS_Y, ABS_X, ABS_RX, BTN_TL"):
        node.open_gamepad("/dev/input/event3", GamepadMapping())


def test_no_devices_or_no_permission(fake_evdev: list[str]) -> None:
    fake_evdev.clear()
    with pytest.raises(GamepadError, match="no input devices found under /dev/input"):
        node.open_gamepad(None, GamepadMapping())
    FakeDevice.TABLE["/dev/input/event5"] = ("pad", None)  # exists, not readable
    fake_evdev.append("/dev/input/event5")
    with pytest.raises(GamepadError, match="no permission to read /dev/input/event5"):
        node.open_gamepad(None, GamepadMapping())


class PipeDevice:
    """A gamepad whose events the test queues; its fd is a pipe, readable while events wait."""

    def __init__(self) -> None:
        info = evdev.AbsInfo(0, -32768, 32767, 16, 128, 0)
        self._caps = {3: [(0, info), (1, info), (3, info)], 1: [0x130, 0x136]}
        self.path, self.name = "/dev/input/event7", "Fake Pad"
        self._r, self._w = os.pipe()
        self.fd = self._r
        self.queue: list = []
        self.keys: list[int] = []
        self.values = {0: 0, 1: 0, 3: 0}
        self.broken = False

    def capabilities(self) -> dict:
        return self._caps

    def absinfo(self, code: int):
        return evdev.AbsInfo(self.values[code], -32768, 32767, 16, 128, 0)

    def active_keys(self) -> list[int]:
        return list(self.keys)

    def push(self, *events: tuple[int, int, int]) -> None:
        self.queue += [evdev.InputEvent(0, 0, *e) for e in events]
        os.write(self._w, b"x")

    def read(self):
        if self.broken:
            raise OSError(19, "No such device")
        os.read(self._r, 4096)
        out, self.queue = self.queue, []
        return out

    def close(self) -> None:
        for fd in (self._r, self._w):
            with contextlib.suppress(OSError):
                os.close(fd)


def test_gamepad_input_reads_events_resyncs_and_reports_a_lost_device() -> None:
    e = ecodes
    dev = PipeDevice()
    pad = node.GamepadInput(dev, GamepadMapping(), 0.5, 0.8)
    try:
        assert pad.poll(0.0) == (0.0, 0.0, 0.0, False)
        dev.push((e.EV_ABS, e.ABS_Y, -32768), (e.EV_KEY, e.BTN_TL, 1), (e.EV_SYN, 0, 0))
        assert pad.poll(0.02) == pytest.approx((0.5, 0.0, 0.0, True))
        assert pad.poll(0.04) == pytest.approx((0.5, 0.0, 0.0, True))  # nothing new: held
        # The kernel dropped events (the release among them): skip to SYN_REPORT, resync.
        dev.keys, dev.values[1] = [], 0
        dev.push(
            (e.EV_SYN, e.SYN_DROPPED, 0), (e.EV_ABS, e.ABS_X, 32767), (e.EV_SYN, e.SYN_REPORT, 0)
        )
        assert pad.poll(0.06) == (0.0, 0.0, 0.0, False)
        dev.broken = True
        dev.push((e.EV_KEY, e.BTN_TL, 1))
        with pytest.raises(GamepadError, match="stopped answering"):
            pad.poll(0.08)
    finally:
        pad.close()
