"""``ltl-fleet joystick --robot ID --scenario S``: a person's velocity input for one robot.

The imperative shell of the package: it owns the input device, the terminal, the clock and
the bus, and calls the pure modules for everything else:

* input, exactly one of: a gamepad through evdev (default; ``--device /dev/input/eventN``,
  else the first usable pad; `hil.gamepad`), the keyboard in this terminal (``--keyboard``;
  `hil.keyboard`), or a timed script (``--script FILE``, or ``--script`` alone for the
  scenario's ``teleop`` entry of ``--robot``; `hil.script`);
* publishes `protocol.messages.Teleop` on ``<ns>/robot/<id>/teleop`` at ``--rate`` (50 Hz
  of the node's clock) while the deadman is held, and nothing while it is released (after a
  3-message release burst, `hil.teleop`); velocities are limited to ``hil.v_max`` and
  ``hil.w_max``;
* stamps messages with the clock the agents use: ``--clock sim`` (default) follows the
  simulator's ``<ns>/clock`` (and waits for it), ``--clock wall`` is the host's clock (lab);
* holds the liveliness token ``<ns>/alive/joystick/<id>`` and reports its input, deadman
  changes and faults as events on ``<ns>/node/joystick/<id>/event``;
* runs until SIGINT/SIGTERM, the end of a script, end of input on the terminal, or a
  gamepad that disappears (exit 1); it always releases the deadman before it exits and
  restores the terminal.
"""

from __future__ import annotations

import argparse
import contextlib
import glob
import logging
import os
import select
import sys
import termios
import threading
import tty
from pathlib import Path
from typing import Any, Protocol, TextIO

import zenoh

from hil import gamepad, keyboard
from hil.errors import GamepadError, KeyboardError, ScriptError
from hil.script import TeleopScript, load_script
from hil.teleop import InputSample, TeleopStream
from protocol import keys
from protocol.bus import (
    SampleQueue,
    add_bus_arguments,
    declare_publisher,
    declare_token,
    publish,
    session_from_args,
)
from protocol.clock import SimClock, WallClock, add_clock_argument, clock_from_args
from protocol.messages import Clock, DecodeError, Event, decode
from protocol.process import stop_on_signals
from protocol.scenario import Scenario, load_scenario

__all__ = [
    "GamepadInput",
    "JoystickNode",
    "KeyboardInput",
    "OperatorInput",
    "ScriptInput",
    "configure",
    "main",
    "open_gamepad",
]

log = logging.getLogger("ltl-fleet.joystick")

DEFAULT_RATE = 50.0  # [Hz] teleop publication rate
INPUT_DIR = "/dev/input"


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return value


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1), got {text}")
    return value


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", required=True, help="id of the robot to drive")
    parser.add_argument("--scenario", required=True, help="scenario file or shipped name")
    source = parser.add_mutually_exclusive_group()
    source.add_argument(
        "--device",
        metavar="PATH",
        default=None,
        help="evdev gamepad, e.g. /dev/input/event3 (default: the first usable gamepad)",
    )
    source.add_argument(
        "--keyboard",
        action="store_true",
        help="drive from this terminal (space = deadman toggle, w/s, a/d, q/e; x = stop)",
    )
    source.add_argument(
        "--script",
        nargs="?",
        const="",
        default=None,
        metavar="FILE",
        help="timed script of 't vx vy w' lines; without FILE: the scenario's teleop script "
        "for --robot",
    )
    parser.add_argument(
        "--script-start",
        default=None,
        metavar="T|now",
        help="clock time [s] of script time 0 (default: 0 on the sim clock, i.e. scenario "
        "time; now on the wall clock)",
    )
    parser.add_argument(
        "--deadman",
        default="BTN_TL",
        metavar="BUTTON",
        help="gamepad deadman button (default BTN_TL, the left shoulder)",
    )
    parser.add_argument(
        "--dead-zone",
        type=_fraction,
        default=0.1,
        help="gamepad stick dead zone, fraction of the half range (default 0.1)",
    )
    add_clock_argument(parser)
    parser.add_argument(
        "--rate",
        type=_positive,
        default=DEFAULT_RATE,
        help=f"publication rate [Hz of the clock] (default {DEFAULT_RATE:g})",
    )
    add_bus_arguments(parser)


# -- operator inputs (the I/O side of hil.gamepad, hil.keyboard, hil.script) ---------------------


class OperatorInput(Protocol):
    """An input device: ``poll(t)`` gives the operator's input at clock time ``t`` [s], or
    None when the input has ended (script over, terminal closed)."""

    description: str
    kind: str

    def poll(self, t: float) -> InputSample | None: ...

    def close(self) -> None: ...


class ScriptInput:
    """A `TeleopScript` whose time 0 is clock time ``start`` [s]."""

    kind = "script"

    def __init__(self, script: TeleopScript, start: float) -> None:
        self.script = script
        self.start = start
        self.description = f"script {script.source} (t = 0 at clock {start:g} s)"

    def poll(self, t: float) -> InputSample | None:
        rel = t - self.start
        if self.script.finished(rel):
            return None
        return self.script.sample(rel)

    def close(self) -> None:
        pass


class KeyboardInput:
    """Keys from a terminal in cbreak mode (no echo, no line buffering; Ctrl-C still
    signals); the terminal's settings are restored by `close`."""

    kind = "keyboard"

    def __init__(
        self,
        fd: int,
        settings: keyboard.KeyboardSettings,
        out: TextIO | None = None,
    ) -> None:
        if not os.isatty(fd):
            raise KeyboardError(
                "--keyboard needs a terminal on standard input (use --script FILE otherwise)"
            )
        self.fd = fd
        self.settings = settings
        self.out = out if out is not None else sys.stdout
        self.state = keyboard.KeyboardState()
        self.description = "keyboard"
        self._saved = termios.tcgetattr(fd)
        tty.setcbreak(fd, termios.TCSANOW)
        self._closed = False
        print(keyboard.HELP, file=self.out, flush=True)
        print(keyboard.status_line(self.state), file=self.out, flush=True)

    def poll(self, t: float) -> InputSample | None:
        while True:
            ready, _, _ = select.select([self.fd], [], [], 0.0)
            if not ready:
                break
            try:
                data = os.read(self.fd, 64)
            except OSError:  # the terminal went away (EIO on a closed pty)
                return None
            if not data:
                return None
            before = self.state
            for ch in data.decode("utf-8", errors="ignore"):
                self.state = keyboard.apply_key(self.state, ch, self.settings)
            if self.state != before:
                print(keyboard.status_line(self.state), file=self.out, flush=True)
        return keyboard.sample(self.state)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(termios.error):  # a terminal that is gone needs no restoring
            termios.tcsetattr(self.fd, termios.TCSANOW, self._saved)


def _import_evdev() -> Any:
    try:
        import evdev
    except ImportError:
        raise GamepadError(
            "reading a gamepad needs evdev: pip install 'ltl-fleet[joystick]' (or use "
            "--keyboard / --script FILE)"
        ) from None
    return evdev


def open_gamepad(path: str | None, mapping: gamepad.GamepadMapping) -> Any:
    """Open the gamepad at ``path`` (or the first usable one); `GamepadError` listing the
    devices found, or saying that none were found or cannot be read, otherwise."""
    evdev = _import_evdev()
    listed = sorted(str(p) for p in evdev.list_devices())
    candidates = list(listed)
    present = sorted(glob.glob(f"{INPUT_DIR}/event*"))
    candidates += [p for p in present if p not in candidates]
    if path and path not in candidates and os.path.exists(path):
        candidates.append(path)
    infos: list[gamepad.DeviceInfo] = []
    unreadable: list[str] = []
    opened: dict[str, Any] = {}
    for p in candidates:
        try:
            dev = evdev.InputDevice(p)
        except PermissionError:
            unreadable.append(p)
            continue
        except OSError as exc:
            log.debug("cannot open %s: %s", p, exc)
            continue
        missing = tuple(gamepad.missing_capabilities(dev.capabilities(), mapping))
        infos.append(gamepad.DeviceInfo(p, str(dev.name), missing))
        opened[p] = dev
    chosen = None
    reason = ""
    if path:
        info = next((i for i in infos if i.path == path), None)
        if info is None:
            reason = (
                "no permission to read it"
                if path in unreadable
                else "no such input device"
                if not os.path.exists(path)
                else "not an input device"
            )
        elif not info.usable:
            reason = f"{info.name!r} lacks {', '.join(info.missing)}"
        else:
            chosen = path
    else:
        chosen = next((i.path for i in infos if i.usable), None)
    for p, dev in opened.items():
        if p != chosen:
            dev.close()
    if chosen is None:
        others = [i for i in infos if i.path != path] if path else infos
        raise GamepadError(
            gamepad.no_gamepad_message(path, others, [u for u in unreadable if u != path], reason)
        )
    return opened[chosen]


class GamepadInput:
    """An evdev device read without blocking at every poll; a device that disappears raises
    `GamepadError` (the node releases the deadman and exits 1)."""

    kind = "gamepad"

    def __init__(
        self, device: Any, mapping: gamepad.GamepadMapping, v_max: float, w_max: float
    ) -> None:
        self.device = device
        self.mapping = mapping
        self.v_max = v_max
        self.w_max = w_max
        self.ranges = gamepad.axis_ranges(device.capabilities())
        self.description = f"gamepad {device.path} ({device.name!r})"
        self._dropping = False
        self.state = self._resync()

    def _resync(self) -> gamepad.GamepadState:
        values = {}
        for code in self.mapping.axes:
            if code in self.ranges:
                values[code] = int(self.device.absinfo(code).value)
        return gamepad.state_from_device(
            values, self.device.active_keys(), self.ranges, self.mapping
        )

    def _apply(self, event: Any) -> None:
        """One event; after ``SYN_DROPPED`` (the kernel's buffer overflowed) the events up to
        the next ``SYN_REPORT`` are incomplete: skip them and read the state from the device
        instead (the evdev protocol's resynchronisation)."""
        syn = event.type == gamepad.EV_SYN
        if syn and event.code == gamepad.SYN_DROPPED:
            self._dropping = True
        elif self._dropping:
            if syn and event.code == gamepad.SYN_REPORT:
                self._dropping = False
                self.state = self._resync()
        else:
            self.state = gamepad.apply_event(self.state, event, self.ranges, self.mapping)

    def poll(self, t: float) -> InputSample | None:
        try:
            while True:
                ready, _, _ = select.select([self.device.fd], [], [], 0.0)
                if not ready:
                    break
                try:
                    events = list(self.device.read())
                except BlockingIOError:
                    break
                for event in events:
                    self._apply(event)
        except OSError as exc:
            raise GamepadError(f"the gamepad {self.device.path} stopped answering: {exc}") from None
        return gamepad.command(self.state, self.mapping, self.v_max, self.w_max)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.device.close()


# -- the node ---------------------------------------------------------------------------------


def _script_start(value: str | None) -> float | str | None:
    """``--script-start``: a time [s], ``"now"``, or None (the clock's default)."""
    if value is None or value.strip().lower() == "now":
        return None if value is None else "now"
    try:
        return float(value)
    except ValueError:
        raise ScriptError(f"--script-start {value!r} is neither a time [s] nor 'now'") from None


def _resolve_start(start: float | str | None, clock: SimClock | WallClock) -> float:
    """Clock time of script time 0: 0 on the sim clock (scenario time), now on the wall clock,
    unless ``--script-start`` said otherwise."""
    if start is None:
        return 0.0 if isinstance(clock, SimClock) else clock.now()
    if start == "now":
        return clock.now()
    return float(start)


def _script_path(args: argparse.Namespace, scenario: Scenario) -> Path:
    if args.script:
        return Path(args.script)
    for spec in scenario.teleop:
        if spec.robot == args.robot:
            return spec.script
    having = ", ".join(s.robot for s in scenario.teleop) or "none"
    raise ScriptError(
        f"{scenario.source}: no teleop script for {args.robot} (scripts for: {having}); "
        "pass --script FILE"
    )


class JoystickNode:
    """Publishes one robot's teleop from an `OperatorInput` (module docstring)."""

    def __init__(
        self,
        scenario: Scenario,
        robot: str,
        session: zenoh.Session,
        clock: SimClock | WallClock,
        rate: float = DEFAULT_RATE,
    ) -> None:
        if not rate > 0:
            raise ValueError(f"--rate must be positive, got {rate}")
        self.scenario = scenario
        self.robot = robot
        self.ns = scenario.namespace
        self.session = session
        self.clock = clock
        self.period = 1.0 / rate
        self.stream = TeleopStream(robot, scenario.hil.v_max, scenario.hil.w_max)
        self._teleop = declare_publisher(session, keys.teleop(self.ns, robot))
        self._events = declare_publisher(session, keys.node_event(self.ns, "joystick", robot))
        self._token = declare_token(session, self.ns, "joystick", robot)
        self._clock_sub = None
        if isinstance(clock, SimClock):
            self._clock_sub = SampleQueue(session, keys.clock(self.ns), self._on_clock)

    def _on_clock(self, sample: zenoh.Sample) -> None:
        try:
            msg = decode(sample.payload.to_bytes(), Clock)
        except DecodeError:
            return
        self.clock.feed(msg.t, msg.speed)  # type: ignore[union-attr]

    def event(self, kind: str, **data: Any) -> None:
        t = max(self.clock.now(), 0.0)
        publish(self._events, Event(t=t, source=self.robot, kind=kind, data=data))

    def wait_for_clock(self, stop: threading.Event) -> bool:
        """With the sim clock, block until its first message (False if stopped first)."""
        if not isinstance(self.clock, SimClock):
            return True
        if not self.clock.started:
            print(f"waiting for the simulator's clock on {keys.clock(self.ns)}", flush=True)
        while not self.clock.wait_started(0.5, stop):
            if stop.is_set():
                return False
        return True

    def run(self, source: OperatorInput, stop: threading.Event) -> int:
        """Publish until stopped or the input ends; returns the exit status."""
        key = keys.teleop(self.ns, self.robot)
        self.event("info", input=source.kind, detail=source.description[:200])
        print(
            f"joystick for {self.robot}: {source.description}; publishing on {key} at "
            f"{1.0 / self.period:g} Hz while the deadman is held",
            flush=True,
        )
        next_t = self.clock.now()
        status = 0
        try:
            while self.clock.sleep_until(next_t, stop):
                now = self.clock.now()
                sample = source.poll(now)
                if sample is None:
                    log.info("input ended")
                    break
                was_held = self.stream.held
                msg = self.stream.step(now, sample)
                if msg is not None:
                    publish(self._teleop, msg)
                if self.stream.held != was_held:
                    self._report_deadman(self.stream.held)
                next_t += self.period
                if next_t < now:  # fell behind (or the sim clock jumped): do not burst
                    next_t = now + self.period
        except GamepadError as exc:
            log.error("%s", exc)
            self.event("fault", reason=str(exc)[:200])
            status = 1
        finally:
            was_held = self.stream.held
            for msg in self.stream.finish(max(self.clock.now(), 0.0)):
                publish(self._teleop, msg)
            if was_held:
                self._report_deadman(False)
        self.event("info", stopped=True, sent=self.stream.seq)
        print(f"joystick for {self.robot} stopped after {self.stream.seq} messages", flush=True)
        return status

    def _report_deadman(self, held: bool) -> None:
        states = ("released", "held")
        log.info("deadman %s", states[held])
        self.event("mode", **{"from": states[not held], "to": states[held]})

    def close(self) -> None:
        if self._clock_sub is not None:
            self._clock_sub.undeclare()
        self._token.undeclare()
        self._teleop.undeclare()
        self._events.undeclare()


def _device_input(args: argparse.Namespace, scenario: Scenario) -> OperatorInput:
    """The keyboard or the gamepad (opened at once, so that their errors come first)."""
    hil = scenario.hil
    if args.keyboard:
        return KeyboardInput(sys.stdin.fileno(), keyboard.KeyboardSettings(hil.v_max, hil.w_max))
    try:
        mapping = gamepad.GamepadMapping(
            deadman=gamepad.parse_button(args.deadman), dead_zone=args.dead_zone
        )
    except ValueError as exc:
        raise GamepadError(str(exc)) from None
    device = open_gamepad(args.device, mapping)
    return GamepadInput(device, mapping, hil.v_max, hil.w_max)


def main(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    scenario.robot(args.robot)  # ScenarioError listing the known ids
    clock = clock_from_args(args)
    script = None
    start = None
    source: OperatorInput | None = None
    if args.script is not None:  # every check before the bus is opened
        hil = scenario.hil
        script = load_script(_script_path(args, scenario), hil.v_max, hil.w_max)
        start = _script_start(args.script_start)
    stop = stop_on_signals()
    session = None
    node = None
    try:
        if script is None:
            source = _device_input(args, scenario)
        session = session_from_args(args, identity="operator")
        node = JoystickNode(scenario, args.robot, session, clock, args.rate)
        if not node.wait_for_clock(stop):
            return 0
        if script is not None:
            source = ScriptInput(script, _resolve_start(start, clock))
        return node.run(source, stop)
    finally:
        if source is not None:
            source.close()
        if node is not None:
            node.close()
        if session is not None:
            session.close()
