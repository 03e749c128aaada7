"""``ltl-fleet record``: every message under ``<ns>/**`` into an MCAP file.

Raw payloads go to one channel per key (lossless), decoded ones also to the Foxglove views
of `fleet.scene`; see `fleet.recording` for the channel list. Runs until SIGINT/SIGTERM (or
``--duration`` of recorder time), then writes the MCAP index and exits 0.
"""

from __future__ import annotations

import argparse
import logging

import zenoh

from fleet.recording import RecordingWriter
from protocol import keys
from protocol.bus import SampleQueue, add_bus_arguments, declare_token, session_from_args
from protocol.clock import SimClock, WallClock, add_clock_argument, clock_from_args
from protocol.messages import Clock, DecodeError, decode
from protocol.process import stop_on_signals
from protocol.scenario import load_scenario, resolve_scenario_path

log = logging.getLogger("ltl-fleet.record")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", required=True, help="scenario file or shipped name")
    parser.add_argument("-o", "--output", required=True, metavar="FILE", help="MCAP file to write")
    add_clock_argument(parser)
    parser.add_argument(
        "--duration", type=float, default=None, help="stop after this much time [s]"
    )
    add_bus_arguments(parser)


BACKLOG = 200_000
"""Samples that may wait, received but not yet written, before the recorder holds its link
back (see `protocol.bus.SampleQueue`)."""
DRAIN_IDLE = 1.0
"""[s] on stopping, the backlog is written until nothing more comes for this long."""


class Recorder:
    """Feeds every sample of the namespace into a `RecordingWriter`."""

    def __init__(
        self, writer: RecordingWriter, namespace: str, clock: SimClock | WallClock
    ) -> None:
        self.writer = writer
        self.clock = clock
        self._clock_key = keys.clock(namespace)

    def on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        if key == self._clock_key and isinstance(self.clock, SimClock):
            try:
                msg = decode(payload, Clock)
                self.clock.feed(msg.t, msg.speed)
            except DecodeError:
                pass
        try:
            self.writer.write(key, payload, self.clock.now())
        except Exception:  # a bad sample must never end the recording
            log.exception("could not record a sample on %s", key)


def main(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    text = resolve_scenario_path(args.scenario).read_text(encoding="utf-8")
    clock = clock_from_args(args)
    stop = stop_on_signals()
    session = session_from_args(args, identity="recorder")
    writer = RecordingWriter(
        args.output,
        scenario,
        text,
        {"scenario": scenario.name, "namespace": scenario.namespace, "clock": args.clock},
    )
    recorder = Recorder(writer, scenario.namespace, clock)
    token = None
    try:
        # A recorder that falls behind for a while (a flood, a busy machine) neither holds
        # the bus back nor loses what it received: the backlog is written when it stops.
        sub = SampleQueue(session, keys.everything(scenario.namespace), recorder.on_sample, BACKLOG)
        token = declare_token(session, scenario.namespace, "recorder", "recorder")
        print(f"recording {keys.everything(scenario.namespace)} into {args.output}", flush=True)
        if args.duration is None:
            stop.wait()
        else:
            clock.sleep_until(clock.now() + args.duration, stop)
        # Every sample received is written, for as long as the backlog keeps draining.
        sub.undeclare(drain=True, timeout=None, idle=DRAIN_IDLE)
    finally:
        # The file first: what the bus does while it goes down (a launcher killed with its
        # router) must not keep the recording from being finished.
        writer.finish()
        if token is not None:
            token.undeclare()
        session.close()
    log.info(
        "wrote %d messages (%d undecodable) to %s", writer.count, writer.undecodable, args.output
    )
    return 0
