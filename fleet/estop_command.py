"""``ltl-fleet estop engage|release --scenario S``: send the fleet's software e-stop.

Publishes one `EStop` on ``<ns>/estop`` (real-time priority, reliable, blocking). Every HEBI
bridge of the namespace zeroes its wheels at once on ``engage`` and stays stopped until a
``release`` followed by a fresh ``cmd_vel``. The command waits (``--wait`` s) until at least
one subscriber matches the key, so a stop is never sent into the void silently: with no
listener it still publishes, then exits 1 saying so. Agents and the simulator obey it too.

It is not a substitute for the base's hardware M-Stop button, which cuts the actuators
without any software in the loop.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time

from protocol import keys
from protocol.bus import add_bus_arguments, declare_publisher, publish, session_from_args
from protocol.clock import WallClock
from protocol.messages import EStop
from protocol.scenario import load_scenario

__all__ = ["configure", "main"]

log = logging.getLogger("ltl-fleet.estop")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=("engage", "release"), help="stop or let go")
    parser.add_argument(
        "--scenario", required=True, help="scenario file, or the name of a shipped one"
    )
    parser.add_argument("--reason", default="", help="why (shown in the bridges' logs)")
    parser.add_argument(
        "--source", default="operator", help="who sends it, an id (default: operator)"
    )
    parser.add_argument(
        "--wait",
        type=float,
        default=2.0,
        help="seconds to wait for a bridge or agent to listen (default 2)",
    )
    add_bus_arguments(parser)


def main(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    source = keys.validate_chunk(args.source, "--source")
    key = keys.estop(scenario.namespace)
    session = session_from_args(args, identity=source)
    try:
        publisher = declare_publisher(session, key)
        deadline = time.monotonic() + max(args.wait, 0.0)
        while not publisher.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.02)
        heard = publisher.matching_status.matching
        engaged = args.action == "engage"
        publish(publisher, EStop(WallClock().now(), engaged, source, args.reason[:256]))
        publisher.undeclare()
    finally:
        session.close()
    if not heard:
        print(
            f"e-stop {args.action} sent on {key}, but no bridge or agent was listening",
            file=sys.stderr,
        )
        return 1
    print(f"e-stop {args.action} sent on {key}")
    return 0
