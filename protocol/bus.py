"""Zenoh sessions, QoS presets per message kind, validated subscriptions, liveliness.

Sessions are opened from a JSON5 file in ``broker_config/`` (default ``client.json5``:
client mode, connect to the local router, multicast scouting off) with optional endpoint
overrides. Config files may use two placeholders, filled from the environment:

* ``${LTL_FLEET_CERT_DIR}`` - directory of the TLS CA and certificates (secured configs);
* ``${LTL_FLEET_IDENTITY}`` - which certificate this process presents (e.g. ``rosie0``);
  a process passes its own default (its robot id, ``sim``, ``operator`` ...).

QoS per kind (ARCHITECTURE.md): cmd_vel is real-time priority, express, dropped under
congestion; poses, states and teleop are latest-only (dropped under congestion; consumers
keep the newest per key, e.g. `agents.observer.ObservationBuilder`); e-stop, events, plans
and the clock are reliable and block.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import re
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

from protocol import keys
from protocol.errors import FleetError
from protocol.messages import DecodeError, Message, decode, encode

__all__ = [
    "DEFAULT_CONFIG",
    "BusError",
    "Qos",
    "SampleQueue",
    "add_bus_arguments",
    "config_path",
    "declare_publisher",
    "declare_token",
    "describe_config",
    "load_config",
    "open_session",
    "publish",
    "qos_for_key",
    "session_from_args",
    "subscribe",
    "watch_liveliness",
]

log = logging.getLogger(__name__)

DEFAULT_CONFIG = "broker_config/client.json5"
_PLACEHOLDER = re.compile(r"\$\{([A-Z_][A-Z0-9_]*)\}")


class BusError(FleetError, RuntimeError):
    """The bus could not be configured or reached; the message says which file or endpoint."""


@dataclass(frozen=True, slots=True)
class Qos:
    """Publisher settings for one message kind."""

    priority: zenoh.Priority
    congestion: zenoh.CongestionControl
    express: bool
    reliable: bool


_LATEST = Qos(zenoh.Priority.DATA_HIGH, zenoh.CongestionControl.DROP, False, False)
_RELIABLE = Qos(zenoh.Priority.DATA, zenoh.CongestionControl.BLOCK, False, True)
QOS: dict[str, Qos] = {
    "cmd_vel": Qos(zenoh.Priority.REAL_TIME, zenoh.CongestionControl.DROP, True, False),
    "mocap": _LATEST,
    "mocap_frame": _LATEST,
    "state": _LATEST,
    "teleop": Qos(zenoh.Priority.INTERACTIVE_HIGH, zenoh.CongestionControl.DROP, True, False),
    "plan": _RELIABLE,
    "event": _RELIABLE,
    "team": _RELIABLE,
    "node_event": _RELIABLE,
    "estop": Qos(zenoh.Priority.REAL_TIME, zenoh.CongestionControl.BLOCK, True, True),
    "clock": Qos(zenoh.Priority.INTERACTIVE_HIGH, zenoh.CongestionControl.BLOCK, False, True),
}


def qos_for_key(key: str) -> Qos:
    """The QoS preset of a concrete contract key."""
    return QOS[keys.parse(key).kind]


# -- configuration ---------------------------------------------------------------------------


def config_path(path: str | Path | None) -> Path:
    """Resolve a config file: as given if it exists, else ``broker_config/<name>`` from the
    installed package (so the defaults work from any directory)."""
    path = Path(path or DEFAULT_CONFIG)
    if path.is_file():
        return path
    import broker_config

    package_dir = Path(broker_config.__file__).resolve().parent
    rel = path.relative_to("broker_config") if path.parts[:1] == ("broker_config",) else path
    candidate = package_dir / rel
    if not path.is_absolute() and candidate.is_file():
        return candidate
    raise BusError(f"{path}: no such Zenoh config file")


def _substitute(text: str, source: Path, identity: str | None) -> str:
    env = dict(os.environ)
    if identity and "LTL_FLEET_IDENTITY" not in env:
        env["LTL_FLEET_IDENTITY"] = identity

    def value(match: re.Match) -> str:
        name = match.group(1)
        if name not in env:
            raise BusError(
                f"{source}: ${{{name}}} is used but the environment variable {name} is not set"
            )
        return env[name].replace("\\", "\\\\").replace('"', '\\"')

    return _PLACEHOLDER.sub(value, text)


def load_config(
    path: str | Path | None = None,
    connect: Sequence[str] = (),
    listen: Sequence[str] = (),
    identity: str | None = None,
) -> zenoh.Config:
    """Build a Zenoh config from a JSON5 file with optional endpoint overrides.

    ``connect``/``listen`` replace the file's endpoint lists when given (e.g.
    ``tcp/127.0.0.1:7448``). ``identity`` fills ``${LTL_FLEET_IDENTITY}`` unless the
    environment sets it.
    """
    source = config_path(path)
    try:
        text = source.read_text(encoding="utf-8")
    except OSError as exc:
        raise BusError(f"{source}: cannot read: {exc}") from None
    text = _substitute(text, source, identity)
    try:
        config = zenoh.Config.from_json5(text)
    except zenoh.ZError as exc:
        raise BusError(f"{source}: invalid Zenoh config: {exc}") from None
    for name, endpoints in (("connect", connect), ("listen", listen)):
        if endpoints:
            try:
                config.insert_json5(f"{name}/endpoints", json.dumps(list(endpoints)))
            except zenoh.ZError as exc:
                raise BusError(f"--{name} {' '.join(endpoints)}: {exc}") from None
    return config


def _endpoints(config: zenoh.Config, name: str) -> list[str]:
    try:
        value = json.loads(config.get_json(f"{name}/endpoints"))
    except (zenoh.ZError, ValueError):
        return []
    if isinstance(value, dict):  # per-mode endpoint lists
        return [e for v in value.values() for e in (v or [])]
    return list(value or [])


def open_session(config: zenoh.Config) -> zenoh.Session:
    """Open a session; `BusError` naming the endpoints when nothing answers. Zenoh's own
    log goes to standard output when ``RUST_LOG`` asks for it (e.g. ``RUST_LOG=zenoh=warn``:
    links lost, leases expired)."""
    zenoh.try_init_log_from_env()
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        connect = _endpoints(config, "connect")
        listen = _endpoints(config, "listen")
        detail = str(exc).split(" at /")[0]
        if connect:
            raise BusError(
                f"cannot reach the Zenoh router at {', '.join(connect)} ({detail}); is "
                "`ltl-fleet router` running, or pass --connect ENDPOINT"
            ) from None
        if listen:
            raise BusError(f"cannot listen on {', '.join(listen)}: {detail}") from None
        raise BusError(f"cannot open a Zenoh session: {detail}") from None


def add_bus_arguments(
    parser: argparse.ArgumentParser, default_config: str = DEFAULT_CONFIG
) -> None:
    """Add the shared ``--config FILE`` and ``--connect ENDPOINT`` flags."""
    group = parser.add_argument_group("bus")
    group.add_argument(
        "--config",
        metavar="FILE",
        default=default_config,
        help=f"Zenoh JSON5 config (default: {default_config})",
    )
    group.add_argument(
        "--connect",
        metavar="ENDPOINT",
        action="append",
        default=[],
        help="endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable; replaces the config's)",
    )


def session_from_args(args: argparse.Namespace, identity: str | None = None) -> zenoh.Session:
    """Open the session a subcommand asked for with ``--config``/``--connect``."""
    return open_session(load_config(args.config, args.connect, identity=identity))


# -- publishing and subscribing ---------------------------------------------------------------


def declare_publisher(
    session: zenoh.Session, key: str, allowed_destination: zenoh.Locality | None = None
) -> zenoh.Publisher:
    """A publisher for a concrete contract key with that kind's QoS preset;
    ``allowed_destination=zenoh.Locality.REMOTE`` keeps its samples from this session's own
    subscribers (so its matching status counts other processes only)."""
    qos = qos_for_key(key)
    return session.declare_publisher(
        key,
        priority=qos.priority,
        congestion_control=qos.congestion,
        express=qos.express,
        reliability=zenoh.Reliability.RELIABLE if qos.reliable else zenoh.Reliability.BEST_EFFORT,
        allowed_destination=allowed_destination,
    )


def publish(publisher: zenoh.Publisher, message: Message) -> None:
    """Encode and put one message."""
    publisher.put(encode(message))


MessageHandler = Callable[[str, Message], None]
RejectHandler = Callable[[str, DecodeError], None]

BACKLOG = 20_000
"""Samples per subscription that Zenoh may hold for a handler that is behind (2 s of a
10 kHz flood) before the subscription holds the link back."""


class SampleQueue:
    """A subscription whose samples Zenoh queues and one thread of ours hands to
    ``on_sample`` in arrival order.

    Why not a plain Zenoh callback: zenoh-python runs a Python callback on a thread of its
    own behind a channel of about 256 samples; once a handler is that far behind (a burst
    while the process computes, a flood), the link's receive thread waits for it, so every
    subscription of the session stalls, the keep-alives behind the burst are read too late,
    the 1 s lease runs out and the link is closed, and whatever was in flight is lost,
    reliable or not (measured: with one handler stuck, another subscription of the same
    session got 257 of 20000 samples; with this queue all 20000). Here the queue holds
    `BACKLOG` samples per subscription, and one handler's backlog never holds the others up.

    `undeclare` stops it: with ``drain=True`` the handler still gets every sample received
    until then (a recorder), otherwise the rest is dropped (a node shutting down)."""

    def __init__(
        self,
        session: zenoh.Session,
        key_expr: str,
        on_sample: Callable[[zenoh.Sample], None],
        backlog: int = BACKLOG,
        liveliness: bool = False,
    ) -> None:
        """``liveliness``: the tokens under ``key_expr`` instead (the current ones first)."""
        self.key_expr = key_expr
        self._on_sample = on_sample
        self._handling = True
        self.handed = 0
        """samples handed to ``on_sample`` so far"""
        channel = zenoh.handlers.FifoChannel(backlog)
        if liveliness:
            self._sub = session.liveliness().declare_subscriber(key_expr, channel, history=True)
        else:
            self._sub = session.declare_subscriber(key_expr, channel)
        self._thread = threading.Thread(target=self._run, name=f"sub {key_expr}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        for sample in self._sub:  # ends once undeclared and emptied
            if not self._handling:
                continue
            try:
                self._on_sample(sample)
            except Exception:
                log.exception("handler failed on %s", sample.key_expr)
            self.handed += 1

    def undeclare(
        self, drain: bool = False, timeout: float | None = 5.0, idle: float | None = None
    ) -> None:
        """Stop receiving; ``drain``: hand over what is queued first. Waits for the
        handler thread (unless called from it) up to ``timeout`` [s] (None: no limit), so a
        handler stuck on a congested publish cannot keep its process from stopping, and,
        with ``idle`` [s], no longer than the handler goes without handing over a sample (a
        queue that neither empties nor ends, e.g. while the router goes down with us)."""
        self._handling = drain
        self._sub.undeclare()
        if threading.current_thread() is self._thread:
            return
        deadline = math.inf if timeout is None else time.monotonic() + timeout
        handed, since = self.handed, time.monotonic()
        while self._thread.is_alive() and time.monotonic() < deadline:
            self._thread.join(min(0.1, max(deadline - time.monotonic(), 0.0)))
            if self.handed != handed:
                handed, since = self.handed, time.monotonic()
            elif idle is not None and time.monotonic() - since >= idle:
                break
        if self._thread.is_alive():
            log.warning("the handler of %s is still busy; not waiting for it", self.key_expr)


def subscribe(
    session: zenoh.Session,
    key_expr: str,
    on_message: MessageHandler,
    expected: type | None = None,
    on_reject: RejectHandler | None = None,
) -> SampleQueue:
    """Subscribe with decoding: ``on_message(key, msg)`` for valid messages of type
    ``expected``, ``on_reject(key, error)`` for the rest, called from the subscription's own
    thread in arrival order (`SampleQueue`). Nothing raised in a handler escapes; it is
    logged."""

    def handle(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        try:
            message = decode(sample.payload.to_bytes(), expected)
        except DecodeError as exc:
            if on_reject is not None:
                try:
                    on_reject(key, exc)
                except Exception:
                    log.exception("reject handler failed on %s", key)
            return
        try:
            on_message(key, message)
        except Exception:
            log.exception("message handler failed on %s", key)

    return SampleQueue(session, key_expr, handle)


# -- liveliness ------------------------------------------------------------------------------


def declare_token(
    session: zenoh.Session, namespace: str, role: str, node_id: str
) -> zenoh.LivelinessToken:
    """Hold ``<ns>/alive/<role>/<id>`` for as long as the process lives."""
    return session.liveliness().declare_token(keys.alive(namespace, role, node_id))


def watch_liveliness(
    session: zenoh.Session,
    namespace: str,
    on_change: Callable[[str, str, bool], None],
    role: str | None = None,
) -> SampleQueue:
    """Call ``on_change(role, id, alive)`` when a token appears or vanishes (current tokens
    are reported at once), from the watch's own thread (`SampleQueue`)."""

    def callback(sample: zenoh.Sample) -> None:
        try:
            parsed = keys.parse(str(sample.key_expr))
        except keys.KeyExprError:
            return
        try:
            on_change(parsed.role, parsed.ident, sample.kind == zenoh.SampleKind.PUT)
        except Exception:
            log.exception("liveliness handler failed")

    return SampleQueue(session, keys.alive_all(namespace, role), callback, liveliness=True)


def describe_config(config: zenoh.Config) -> dict[str, Any]:
    """Mode and endpoints of a config, for log lines."""
    try:
        mode = json.loads(config.get_json("mode"))
    except (zenoh.ZError, ValueError):
        mode = None
    return {
        "mode": mode,
        "connect": _endpoints(config, "connect"),
        "listen": _endpoints(config, "listen"),
    }
