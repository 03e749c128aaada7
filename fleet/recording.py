"""MCAP recordings of a run: writing (recorder, lockstep runner) and reading back (report).

Channels of a recording (documented in README.md, "Recordings"):

* one channel per bus key, topic = the key (e.g. ``fleet/robot/rosie0/cmd_vel``), message
  encoding ``msgpack``, no schema: the payload bytes exactly as they were on the bus, so a
  recording replays losslessly; decode them with `protocol.messages.decode`;
* JSON channels with JSON Schemas for Foxglove/Lichtblick, derived by `fleet.scene.FoxgloveViews`
  (the live view serves the same ones): ``/scene``, ``/log``, ``/plot/<robot>/cmd_vel``,
  ``/plot/<robot>/teleop``, ``/plot/<robot>/state``;
* an attachment ``scenario.yaml`` (the scenario file as run) and metadata ``run`` (scenario
  name, namespace, speed, runner), so the recording alone is enough to compute the metrics.

Log times are the recorder's clock in ns (simulated time in simulation), publish times the
message's own ``t``.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import yaml
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from fleet import scene
from protocol.errors import FleetError
from protocol.messages import DecodeError, Message, decode
from protocol.scenario import Scenario, ScenarioError, parse_scenario

__all__ = ["Recorded", "Recording", "RecordingError", "RecordingWriter", "read_recording"]

# The views are trees of fresh dicts and lists, never cyclic: without the cycle check a
# 50-robot `/scene` encodes in 5.4 ms instead of 6.3.
_VIEW_JSON = json.JSONEncoder(check_circular=False)


class RecordingError(FleetError, ValueError):
    """A recording that cannot be read; names the file."""


class RecordingWriter:
    """Writes bus samples into an MCAP file, plus the derived Foxglove channels.

    Thread-safe: `write` may be called from Zenoh's threads.
    """

    def __init__(
        self, path: str | Path, scenario: Scenario, scenario_text: str, run_info: dict[str, str]
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: BinaryIO = open(self.path, "wb")  # noqa: SIM115 - closed in finish()
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="ltl-fleet")
        self._lock = threading.Lock()
        self._views = scene.FoxgloveViews(scenario)
        self._raw: dict[str, int] = {}
        self._json: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._seq = 0
        self.count = 0
        self.undecodable = 0
        self._writer.add_attachment(
            create_time=0,
            log_time=0,
            name="scenario.yaml",
            media_type="application/yaml",
            data=scenario_text.encode(),
        )
        self._writer.add_metadata("run", {k: str(v) for k, v in run_info.items()})

    def _schema(self, schema: dict[str, Any]) -> int:
        name = schema["title"]
        if name not in self._schemas:
            self._schemas[name] = self._writer.register_schema(
                name=name, encoding="jsonschema", data=json.dumps(schema).encode()
            )
        return self._schemas[name]

    def _json_channel(self, topic: str, schema: dict[str, Any]) -> int:
        if topic not in self._json:
            self._json[topic] = self._writer.register_channel(
                topic=topic, message_encoding="json", schema_id=self._schema(schema)
            )
        return self._json[topic]

    def _add(self, channel: int, log_ns: int, publish_ns: int, data: bytes) -> None:
        self._seq += 1
        self._writer.add_message(
            channel_id=channel,
            log_time=log_ns,
            data=data,
            publish_time=publish_ns,
            sequence=self._seq,
        )

    def write(self, key: str, payload: bytes, t: float) -> None:
        """Record one sample of ``key`` received at recorder time ``t`` [s]."""
        self.write_decoded(key, payload, t, _decode_or_none(payload))

    def write_decoded(self, key: str, payload: bytes, t: float, message: Message | None) -> None:
        """`write` for a caller that has decoded the payload already: ``message`` is
        ``decode(payload)``, None if the payload does not decode."""
        log_ns = scene.to_ns(t)
        with self._lock:
            if self._file.closed:
                return
            channel = self._raw.get(key)
            if channel is None:
                channel = self._raw[key] = self._writer.register_channel(
                    topic=key, message_encoding="msgpack", schema_id=0
                )
            publish_ns = scene.to_ns(message.t) if message is not None else log_ns
            self._add(channel, log_ns, publish_ns, payload)
            self.count += 1
            if message is None:
                self.undecodable += 1
                return
            for view in self._views.derive(key, message, t):
                self._add(
                    self._json_channel(view.topic, view.schema),
                    scene.to_ns(view.log_t),
                    scene.to_ns(view.publish_t),
                    _VIEW_JSON.encode(view.message).encode(),
                )

    def finish(self) -> None:
        """Write the index and footer and close the file (idempotent)."""
        with self._lock:
            if self._file.closed:
                return
            self._writer.finish()
            self._file.close()


@dataclass(frozen=True, slots=True)
class Recorded:
    """One bus sample of a recording: key, log time [s], decoded message (None if the payload
    was not a valid message) and the raw payload."""

    key: str
    t: float
    message: Message | None
    payload: bytes


@dataclass(frozen=True)
class Recording:
    """A recording read back: the scenario it ran, run metadata, its bus samples by log time,
    and which topics it holds."""

    path: Path
    scenario: Scenario
    scenario_text: str
    info: dict[str, str]
    samples: tuple[Recorded, ...]
    topics: dict[str, str]
    """topic -> message encoding, for every channel (raw and derived)."""

    def of_kind(self, cls: type) -> Iterator[Recorded]:
        """Samples whose decoded message is a ``cls``."""
        return (s for s in self.samples if isinstance(s.message, cls))


def read_recording(path: str | Path) -> Recording:
    """Read an MCAP recording made by `RecordingWriter`; `RecordingError` if it is not one."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            topics = {
                c.topic: c.message_encoding for c in (summary.channels.values() if summary else [])
            }
            attachments = {a.name: a.data for a in reader.iter_attachments()}
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            samples = [
                Recorded(
                    channel.topic, msg.log_time / 1e9, _decode_or_none(msg.data), bytes(msg.data)
                )
                for _, channel, msg in reader.iter_messages(log_time_order=True)
                if channel.message_encoding == "msgpack"
            ]
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such recording") from None
    except (OSError, ValueError, EOFError) as exc:
        raise RecordingError(f"{path}: not a readable MCAP recording ({exc})") from None
    if "scenario.yaml" not in attachments:
        raise RecordingError(f"{path}: no scenario.yaml attachment (not recorded by ltl-fleet?)")
    text = attachments["scenario.yaml"].decode()
    try:
        scenario = parse_scenario(yaml.safe_load(text), f"{path}:scenario.yaml", check_files=False)
    except (ScenarioError, yaml.YAMLError) as exc:
        raise RecordingError(f"{path}: its scenario does not load: {exc}") from None
    return Recording(path, scenario, text, metadata.get("run", {}), tuple(samples), topics)


def _decode_or_none(data: bytes) -> Message | None:
    try:
        return decode(data)
    except DecodeError:
        return None
