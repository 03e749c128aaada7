"""``ltl-fleet view``: the live fleet, or a recording, in Foxglove and in a browser console.

    ltl-fleet view --scenario exp1_local [--listen 127.0.0.1:8765] [--connect tcp/HOST:7447]
    ltl-fleet view runs/exp1_local/run.mcap [--speed K]
    ltl-fleet run exp1_local --view 127.0.0.1:8765

The imperative shell of `viewer`. It serves, on this host only unless told otherwise:

* a **Foxglove WebSocket server** (the Foxglove SDK, subprotocol ``foxglove.sdk.v1``) on
  ``--listen`` with the channels and schemas of a recording's Foxglove channels, derived by
  the same code (`fleet.scene.FoxgloveViews`): ``/scene`` (``foxglove.SceneUpdate``),
  ``/log``, ``/plot/<robot>/{cmd_vel,teleop,state}``, plus ``/console/state``
  (`viewer.console`). Open it in Foxglove or Lichtblick with ``fleet/foxglove_layout.json``;
* the **console** page on ``--console`` (default: the same host, the next port): plain files
  from ``viewer/static`` that speak the same WebSocket protocol.

Live, the view follows ``<ns>/**`` on the bus (identity ``operator``, the one the secured
router lets publish the e-stop and teleop) and stamps what it derives with the run's clock
(``--clock sim``: the simulator's ``<ns>/clock``; ``wall`` in the lab). Clients may publish
(`viewer.operator`): an e-stop request becomes `EStop` on ``<ns>/estop``; a takeover becomes
`Teleop` on ``<ns>/robot/<id>/teleop`` at 50 Hz of that clock through
`hil.teleop.TeleopStream`, like ``ltl-fleet joystick`` (the view holds
``<ns>/alive/joystick/<id>`` and reports deadman changes on
``<ns>/node/joystick/<id>/event`` while it drives). ``--watch-only`` refuses both.

A recording is served the same way, re-derived from its raw bus messages by its log times,
with Foxglove's playback controls (play, pause, seek, speed); it starts playing when the
first client subscribes. Nothing can be sent to a recording.

Runs until SIGINT/SIGTERM; on the way out it lets go of every robot it drives (release burst).
"""

from __future__ import annotations

import argparse
import logging
import threading
import time
from pathlib import Path
from typing import Any

import foxglove
import zenoh
from foxglove import Channel, Context
from foxglove.websocket import (
    Capability,
    ChannelView,
    Client,
    ClientChannel,
    PlaybackCommand,
    PlaybackControlRequest,
    PlaybackState,
    PlaybackStatus,
    ServerListener,
    WebSocketServer,
)

from fleet.recording import Recorded, read_recording
from fleet.scene import FoxgloveViews, View, foxglove_topics, to_ns
from hil.teleop import TeleopStream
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
from protocol.errors import FleetError
from protocol.messages import Clock, DecodeError, EStop, Event, Message, decode
from protocol.process import stop_on_signals
from protocol.scenario import Scenario, load_scenario
from viewer.console import CONSOLE_STATE_SCHEMA, CONSOLE_TOPIC, ConsoleModel, console_config
from viewer.operator import (
    ESTOP_REQUEST_SCHEMA,
    ESTOP_TOPIC,
    TELEOP_REQUEST_SCHEMA,
    TELEOP_TOPIC,
    EStopRequest,
    RequestError,
    Takeovers,
    parse_request,
)
from viewer.playback import Playback
from viewer.web import ConsoleWebServer

__all__ = ["LiveView", "ReplayView", "ViewError", "configure", "main", "parse_address"]

log = logging.getLogger("ltl-fleet.view")

DEFAULT_LISTEN = "127.0.0.1:8765"
CONSOLE_PERIOD = 0.05
"""[s] of wall time between two ``/console/state`` messages (20 Hz)."""
TELEOP_RATE = 50.0
"""[Hz of the run's clock] teleop publication rate, as ``ltl-fleet joystick``."""
STATUS_INTERVAL = 1.0
"""[s] of wall time between two status messages about the same client and topic."""
LOOPBACK = ("127.0.0.1", "localhost", "::1")


class ViewError(FleetError, RuntimeError):
    """The view cannot start: a bad address, a port in use, a missing scenario."""


def parse_address(text: str, flag: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:PORT`` for IPv6) -> (host, port); `ViewError` naming ``flag``."""
    host, sep, port_text = text.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not sep or not host or not 0 <= port <= 65535:
        raise ViewError(f"{flag} {text!r}: expected HOST:PORT, e.g. 127.0.0.1:8765")
    return host, port


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "recording", nargs="?", default=None, help="an MCAP recording to serve instead of the bus"
    )
    parser.add_argument(
        "--scenario", default=None, help="the scenario the live fleet runs (file or shipped name)"
    )
    parser.add_argument(
        "--listen",
        default=DEFAULT_LISTEN,
        metavar="HOST:PORT",
        help=f"Foxglove WebSocket server (default {DEFAULT_LISTEN}; port 0: any free one)",
    )
    parser.add_argument(
        "--console",
        default=None,
        metavar="HOST:PORT",
        help="the console web page (default: --listen's host and the next port)",
    )
    parser.add_argument(
        "--watch-only",
        action="store_true",
        help="refuse e-stop and takeover requests (the page shows the fleet only)",
    )
    parser.add_argument(
        "--speed", type=float, default=1.0, help="replay speed of a recording (default 1)"
    )
    add_clock_argument(parser)
    add_bus_arguments(parser)


class FoxgloveOut:
    """The SDK side: one JSON channel per topic on this view's own SDK context."""

    def __init__(self, context: Context, topics: dict[str, dict[str, Any]]) -> None:
        self.context = context
        self._channels: dict[str, Channel] = {}
        for topic, schema in topics.items():
            self.channel(topic, schema)

    def channel(self, topic: str, schema: dict[str, Any]) -> Channel:
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._channels[topic] = Channel(topic, schema=schema, context=self.context)
        return channel

    def log(self, topic: str, schema: dict[str, Any], message: dict[str, Any], t: float) -> None:
        self.channel(topic, schema).log(message, log_time=to_ns(t))

    def views(self, views: list[View]) -> None:
        for v in views:
            self.log(v.topic, v.schema, v.message, v.log_t)


class _View:
    """What the live view and the replay share: the derived channels, the console model and
    the server's callbacks (`Listener`)."""

    playback_range: tuple[int, int] | None = None

    def __init__(self, scenario: Scenario, clock_source: str, controls: bool) -> None:
        self.scenario = scenario
        self.clock_source = clock_source
        self.controls = controls
        self.lock = threading.Lock()
        self.views = FoxgloveViews(scenario)
        self.model = ConsoleModel(scenario, clock_source)
        self.out = FoxgloveOut(
            Context(), {**foxglove_topics(scenario), CONSOLE_TOPIC: CONSOLE_STATE_SCHEMA}
        )
        self.server: WebSocketServer | None = None
        self._status_sent: dict[tuple[int, str], float] = {}

    def capabilities(self) -> list[Capability]:
        return [Capability.Time]

    def attach(self, server: WebSocketServer) -> None:
        self.server = server

    def feed(self, key: str, message: Message, t: float) -> None:
        """One bus sample at clock time ``t`` [s] into the views and the console model;
        served under the lock, so samples from different Zenoh threads go out in the order
        they were derived."""
        with self.lock:
            views = self.views.derive(key, message, t)
            self.model.feed(key, message, time.monotonic())
            self.out.views(views)

    def drivers(self) -> dict[str, int]:
        return {}

    def console_tick(self) -> None:
        with self.lock:
            state = self.model.snapshot(self.drivers())
            t = self.model.t
        self.out.log(CONSOLE_TOPIC, CONSOLE_STATE_SCHEMA, state, t)
        if self.server is not None:
            self.server.broadcast_time(to_ns(t))

    def status(self, client: int, topic: str, text: str, level=foxglove.StatusLevel.Warning):
        """Tell the clients (at most once a second per client and topic) and log it."""
        log.warning("%s", text)
        now = time.monotonic()
        if now - self._status_sent.get((client, topic), -1e9) < STATUS_INTERVAL:
            return
        self._status_sent[(client, topic)] = now
        if self.server is not None:
            self.server.publish_status(text, level, None)

    # -- the server's callbacks (the SDK's threads) ---------------------------------------------

    def on_subscribe(self, topic: str) -> None:
        if topic == "/scene":
            with self.lock:
                self.views.refresh_workspace()

    def on_request(self, client: int, topic: str, data: bytes) -> None:
        self.status(client, topic, f"{topic}: nothing can be sent to this view")

    def client_gone(self, client: int) -> None:
        pass

    def on_playback(self, request: PlaybackControlRequest) -> PlaybackState | None:
        return None

    def config(self, foxglove_host: str, foxglove_port: int) -> dict[str, Any]:
        """``/config.json``: the static map plus how to reach the WebSocket server."""
        return {
            **console_config(self.scenario),
            "mode": "replay" if self.playback_range is not None else "live",
            "controls": self.controls,
            "foxglove": {
                "host": None if foxglove_host in ("0.0.0.0", "::") else foxglove_host,
                "port": foxglove_port,
            },
            "topics": {"state": CONSOLE_TOPIC, "estop": ESTOP_TOPIC, "teleop": TELEOP_TOPIC},
            "schemas": {"estop": ESTOP_REQUEST_SCHEMA, "teleop": TELEOP_REQUEST_SCHEMA},
        }


class Listener(ServerListener):
    """The Foxglove server's callbacks into a view; nothing raised escapes into the SDK."""

    def __init__(self, view: _View) -> None:
        self.view = view
        self._topics: dict[tuple[int, int], str] = {}

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        try:
            self.view.on_subscribe(channel.topic)
        except Exception:
            log.exception("subscription to %s", channel.topic)

    def on_client_advertise(self, client: Client, channel: ClientChannel) -> None:
        self._topics[(client.id, channel.id)] = channel.topic

    def on_client_unadvertise(self, client: Client, client_channel_id: int) -> None:
        topic = self._topics.pop((client.id, client_channel_id), None)
        if topic == TELEOP_TOPIC:  # also what the SDK calls when the client disconnects
            try:
                self.view.client_gone(client.id)
            except Exception:
                log.exception("client %s went away", client.id)

    def on_message_data(self, client: Client, client_channel_id: int, data: bytes) -> None:
        topic = self._topics.get((client.id, client_channel_id))
        if topic is None:
            log.debug("client %s sent on unadvertised channel %s", client.id, client_channel_id)
            return
        if topic not in (ESTOP_TOPIC, TELEOP_TOPIC):
            log.debug("client %s published on %s: not an operator topic", client.id, topic)
            return
        try:
            self.view.on_request(client.id, topic, bytes(data))
        except RequestError as exc:
            self.view.status(client.id, topic, f"refused: {exc}")
        except Exception:
            log.exception("request from client %s on %s", client.id, topic)

    def on_playback_control_request(
        self, playback_control_request: PlaybackControlRequest
    ) -> PlaybackState | None:
        try:
            return self.view.on_playback(playback_control_request)
        except Exception:
            log.exception("playback control request")
            return None


# -- live ---------------------------------------------------------------------------------------


class LiveView(_View):
    """The live bus into Foxglove and the console; operator requests onto the bus."""

    def __init__(
        self,
        scenario: Scenario,
        session: zenoh.Session,
        clock: SimClock | WallClock,
        controls: bool = True,
    ) -> None:
        super().__init__(scenario, "sim" if isinstance(clock, SimClock) else "wall", controls)
        self.session = session
        self.clock = clock
        self.ns = scenario.namespace
        self.robots = tuple(r.id for r in scenario.robots)
        self.takeovers = Takeovers(self.robots)
        hil = scenario.hil
        self.streams = {r: TeleopStream(r, hil.v_max, hil.w_max) for r in self.robots}
        self.undecodable = 0
        self._clock_key = keys.clock(self.ns)
        # Remote only: its matching status then says whether anything else listens; what
        # it sends is fed to this view's own picture by hand (`send_estop`).
        self._estop = declare_publisher(
            session, keys.estop(self.ns), allowed_destination=zenoh.Locality.REMOTE
        )
        self._teleop = {r: declare_publisher(session, keys.teleop(self.ns, r)) for r in self.robots}
        self._events = {
            r: declare_publisher(session, keys.node_event(self.ns, "joystick", r))
            for r in self.robots
        }
        self._tokens: dict[str, Any] = {}
        self._sub = SampleQueue(session, keys.everything(self.ns), self.on_sample)

    def capabilities(self) -> list[Capability]:
        return [Capability.Time, Capability.ClientPublish] if self.controls else [Capability.Time]

    def on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        try:
            message = decode(sample.payload.to_bytes())
        except DecodeError:
            self.undecodable += 1
            return
        try:
            is_clock = key == self._clock_key and isinstance(message, Clock)
            if is_clock and isinstance(self.clock, SimClock):
                self.clock.feed(message.t, message.speed)
            self.feed(key, message, self.clock.now())
        except Exception:  # a bad sample must never end the view
            log.exception("could not show a sample on %s", key)

    def drivers(self) -> dict[str, int]:
        return self.takeovers.drivers(time.monotonic())

    # -- operator requests ----------------------------------------------------------------------

    def on_request(self, client: int, topic: str, data: bytes) -> None:
        if not self.controls:
            raise RequestError(f"{topic}: this view is watch-only (--watch-only)")
        request = parse_request(topic, data, self.robots)
        if isinstance(request, EStopRequest):
            self.send_estop(request, client)
            return
        with self.lock:
            self.takeovers.request(client, request, time.monotonic())

    def send_estop(self, request: EStopRequest, client: int) -> None:
        t = max(self.clock.now(), 0.0)
        reason = request.reason or f"operator console (client {client})"
        message = EStop(t, request.engaged, "operator", reason)
        publish(self._estop, message)
        self.feed(keys.estop(self.ns), message, t)
        what = "ENGAGED" if request.engaged else "released"
        log.warning("e-stop %s at t=%.3f from client %s: %s", what, t, client, reason)
        if not self._estop.matching_status.matching:
            self.status(
                client,
                ESTOP_TOPIC,
                f"e-stop {what} on {keys.estop(self.ns)}, but no simulator, bridge or agent "
                "is listening",
                foxglove.StatusLevel.Error,
            )

    def client_gone(self, client: int) -> None:
        with self.lock:
            robots = self.takeovers.drop_client(client)
        if robots:
            log.info("client %s went away: letting go of %s", client, ", ".join(robots))

    # -- teleop at the joystick's rate ------------------------------------------------------------

    def teleop_loop(self, stop: threading.Event) -> None:
        """Publish every driven robot's teleop at `TELEOP_RATE` of the run's clock."""
        if isinstance(self.clock, SimClock):
            while not self.clock.wait_started(0.5, stop):
                if stop.is_set():
                    return
        period = 1.0 / TELEOP_RATE
        next_t = self.clock.now()
        try:
            while self.clock.sleep_until(next_t, stop):
                now = self.clock.now()
                wall = time.monotonic()
                for robot in self.robots:
                    with self.lock:
                        sample = self.takeovers.sample(robot, wall)
                    self._step(robot, now, sample)
                next_t += period
                if next_t < now:  # fell behind (or the clock jumped): do not burst
                    next_t = now + period
        finally:
            now = max(self.clock.now(), 0.0)
            for robot, stream in self.streams.items():
                held = stream.held
                for msg in stream.finish(now):
                    publish(self._teleop[robot], msg)
                if held:
                    self._deadman(robot, False, now)

    def _step(self, robot: str, now: float, sample) -> None:
        stream = self.streams[robot]
        was_held = stream.held
        msg = stream.step(now, sample)
        if msg is not None:
            publish(self._teleop[robot], msg)
        if stream.held != was_held:
            self._deadman(robot, stream.held, now)

    def _deadman(self, robot: str, held: bool, t: float) -> None:
        states = ("released", "held")
        log.info("console deadman %s for %s", states[held], robot)
        data = {"from": states[not held], "to": states[held], "input": "console"}
        publish(self._events[robot], Event(t=t, source=robot, kind="mode", data=data))
        if held and robot not in self._tokens:
            self._tokens[robot] = declare_token(self.session, self.ns, "joystick", robot)
        elif not held and robot in self._tokens:
            self._tokens.pop(robot).undeclare()

    def run(self, stop: threading.Event) -> None:
        teleop = threading.Thread(target=self.teleop_loop, args=(stop,), name="teleop")
        if self.controls:
            teleop.start()
        try:
            while not stop.wait(CONSOLE_PERIOD):
                self.console_tick()
        finally:
            stop.set()
            if teleop.is_alive():
                teleop.join(5.0)

    def close(self) -> None:
        self._sub.undeclare()
        for token in self._tokens.values():
            token.undeclare()
        for pub in (self._estop, *self._teleop.values(), *self._events.values()):
            pub.undeclare()


# -- replay -------------------------------------------------------------------------------------


class ReplayView(_View):
    """A recording served as if it were live, with Foxglove's playback controls."""

    def __init__(self, scenario: Scenario, samples: list[Recorded], speed: float = 1.0) -> None:
        super().__init__(scenario, "replay", controls=False)
        self.samples = [s for s in samples if s.message is not None]
        self.playback = Playback([s.t for s in self.samples], speed)
        self.playback_range = (to_ns(self.playback.start), to_ns(self.playback.end))
        self._started = False
        self._was_ended = False

    def capabilities(self) -> list[Capability]:
        return [Capability.Time, Capability.PlaybackControl]

    def on_subscribe(self, topic: str) -> None:
        super().on_subscribe(topic)
        with self.lock:
            if self._started:
                return
            self._started = True
            self.playback.play(time.monotonic())
        self._broadcast_state()

    def _state(self, request_id: str | None, did_seek: bool = False) -> PlaybackState:
        pb = self.playback
        wall = time.monotonic()
        status = (
            PlaybackStatus.Ended
            if pb.ended
            else PlaybackStatus.Playing
            if pb.playing
            else PlaybackStatus.Paused
        )
        return PlaybackState(status, to_ns(pb.position(wall)), pb.speed, did_seek, request_id)

    def _broadcast_state(self) -> None:
        if self.server is not None:
            with self.lock:
                state = self._state(None)
            self.server.broadcast_playback_state(state)

    def on_playback(self, request: PlaybackControlRequest) -> PlaybackState | None:
        wall = time.monotonic()
        with self.lock:
            self._started = True
            pb = self.playback
            did_seek = request.seek_time is not None
            if did_seek:
                self._rebuild(pb.seek(request.seek_time / 1e9, wall))
            pb.set_speed(request.playback_speed, wall)
            if request.playback_command == PlaybackCommand.Play:
                pb.play(wall)
            elif request.playback_command == PlaybackCommand.Pause:
                pb.pause(wall)
            return self._state(request.request_id, did_seek)

    def _rebuild(self, index: int) -> None:
        """State as it was just before sample ``index`` (after a seek); under the lock."""
        self.views = FoxgloveViews(self.scenario)
        self.model = ConsoleModel(self.scenario, self.clock_source)
        wall = time.monotonic()
        for s in self.samples[:index]:
            self.views.derive(s.key, s.message, s.t)
            self.model.feed(s.key, s.message, wall)

    def step(self) -> float:
        """Emit every due sample; the wall seconds until the next one is due."""
        with self.lock:
            due = [self.samples[i] for i in self.playback.due(time.monotonic())]
        for s in due:
            self.feed(s.key, s.message, s.t)
        ended = self.playback.ended
        if ended and not self._was_ended:
            self._broadcast_state()
        self._was_ended = ended
        wait = self.playback.wall_until_next(time.monotonic())
        return CONSOLE_PERIOD if wait is None else min(wait, CONSOLE_PERIOD)

    def run(self, stop: threading.Event) -> None:
        next_tick = time.monotonic()
        while not stop.is_set():
            wait = self.step()
            if time.monotonic() >= next_tick:
                self.console_tick()
                next_tick = time.monotonic() + CONSOLE_PERIOD
            stop.wait(max(min(wait, next_tick - time.monotonic()), 0.001))

    def close(self) -> None:
        pass


# -- the command ------------------------------------------------------------------------------


def _start(view: _View, host: str, port: int, console: tuple[str, int], name: str):
    """The Foxglove server and the console's web server for ``view``."""
    try:
        server = foxglove.start_server(
            name=name,
            host=host,
            port=port,
            capabilities=view.capabilities(),
            server_listener=Listener(view),
            supported_encodings=["json"],
            context=view.out.context,
            playback_time_range=view.playback_range,
        )
    except RuntimeError as exc:  # the SDK's FoxgloveError, e.g. the port is in use
        raise ViewError(f"--listen {host}:{port}: cannot listen ({exc})") from None
    view.attach(server)
    try:
        web = ConsoleWebServer(console[0], console[1], lambda: view.config(host, server.port))
    except OSError as exc:
        server.stop()
        raise ViewError(f"--console {console[0]}:{console[1]}: cannot listen ({exc})") from None
    return server, web


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


def main(args: argparse.Namespace) -> int:
    host, port = parse_address(args.listen, "--listen")
    if args.console is not None:
        console = parse_address(args.console, "--console")
    else:
        console = (host, port + 1 if port else 0)
    if not args.speed > 0:
        raise ViewError(f"--speed must be positive, got {args.speed}")
    session = None
    if args.recording is not None:
        if args.scenario is not None:
            raise ViewError("give either a recording or --scenario, not both")
        recording = read_recording(args.recording)
        view: _View = ReplayView(recording.scenario, list(recording.samples), args.speed)
        name = f"ltl-fleet replay {Path(args.recording).name}"
    else:
        if args.scenario is None:
            raise ViewError(
                "a live view needs --scenario S (the scenario the fleet runs); "
                "to serve a recording: ltl-fleet view run.mcap"
            )
        scenario = load_scenario(args.scenario)
        session = session_from_args(args, identity="operator")
        view = LiveView(scenario, session, clock_from_args(args), controls=not args.watch_only)
        name = f"ltl-fleet {scenario.name}"
    stop = stop_on_signals()
    server = web = None
    try:
        server, web = _start(view, host, port, console, name)
        ws_url = f"ws://{_url_host(host)}:{server.port}"
        print(
            f"foxglove: {ws_url} (Foxglove or Lichtblick: open a Foxglove WebSocket connection; "
            "layout fleet/foxglove_layout.json)",
            flush=True,
        )
        if view.controls and host not in LOOPBACK:
            log.warning(
                "listening on %s: anyone who can reach it can engage and release the e-stop "
                "and drive the robots (--watch-only refuses both)",
                host,
            )
        print(f"console at http://{_url_host(web.host)}:{web.port}/", flush=True)
        view.run(stop)
    finally:
        if web is not None:
            web.stop()
        view.close()
        if server is not None:
            server.stop()
        if session is not None:
            session.close()
    return 0
