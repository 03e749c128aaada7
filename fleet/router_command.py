"""``ltl-fleet router``: a real Zenoh router (a Zenoh session in router mode).

No pip package ships ``zenohd``; a session opened in router mode routes for its clients just
the same. Runs until SIGINT or SIGTERM, then closes the session and exits 0.
"""

from __future__ import annotations

import argparse
import json
import logging

from protocol.bus import describe_config, load_config, open_session
from protocol.process import stop_on_signals

log = logging.getLogger("ltl-fleet.router")

DEFAULT_ROUTER_CONFIG = "broker_config/router.json5"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config",
        metavar="FILE",
        default=DEFAULT_ROUTER_CONFIG,
        help=f"Zenoh JSON5 router config (default: {DEFAULT_ROUTER_CONFIG})",
    )
    parser.add_argument(
        "--listen",
        metavar="ENDPOINT",
        action="append",
        default=[],
        help="endpoint to listen on, e.g. tcp/127.0.0.1:7448 (repeatable; replaces the config's)",
    )


def main(args: argparse.Namespace) -> int:
    config = load_config(args.config, listen=args.listen, identity="router")
    config.insert_json5("mode", json.dumps("router"))
    stop = stop_on_signals()
    session = open_session(config)
    try:
        info = describe_config(config)
        # One parseable line on stdout: launchers and tests wait for it.
        print(f"router listening on {' '.join(info['listen'])} zid {session.zid()}", flush=True)
        stop.wait()
        log.info("stopping")
    finally:
        session.close()
    return 0
