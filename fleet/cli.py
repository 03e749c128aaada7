"""``ltl-fleet``: the command-line entry point.

A thin wrapper: each subcommand lives in its own module exposing ``configure(parser)`` (its
flags) and ``main(args) -> int`` (the work). Modules are imported only when their command
runs, so ``ltl-fleet --help`` and light commands start fast. Errors a user can cause
(`FleetError`) print as one line; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence
from dataclasses import dataclass

from fleet.processes import PACKAGES_ROOT
from protocol.errors import FleetError
from protocol.process import watch_parent

__all__ = ["COMMANDS", "build_parser", "main"]


@dataclass(frozen=True)
class Command:
    """A subcommand: ``module`` holds ``configure`` and ``main``; ``pending`` names the issue
    that brings it while it is not built yet; ``extra`` the pip extra its module needs."""

    name: str
    module: str
    help: str
    pending: str = ""
    extra: str = ""


COMMANDS: tuple[Command, ...] = (
    Command("router", "fleet.router_command", "run a Zenoh router until SIGINT/SIGTERM"),
    Command("validate", "fleet.validate_command", "check a scenario file and print it parsed"),
    Command(
        "plan",
        "fleet.plan_command",
        "plan every robot's task offline and print the plans",
    ),
    Command(
        "run", "fleet.launcher", "run a scenario: router, simulator, recorder, one agent per robot"
    ),
    Command("agent", "agents.node", "run one robot's agent (planner + MPC) on the bus"),
    Command("sim", "sim.node", "run the simulator: kinematics, humans, mocap poses, clock"),
    Command("record", "fleet.recorder", "record every message of a namespace into an MCAP file"),
    Command("report", "fleet.report", "figures and metrics from a recorded run"),
    Command("joystick", "hil.node", "drive a robot with a gamepad, the keyboard or a script"),
    Command(
        "mocap-qualisys",
        "mocap_bridge.node",
        "stream Qualisys rigid bodies onto the bus",
    ),
    Command("hebi-bridge", "hebi_bridge.node", "drive a HEBI Rosie base from cmd_vel"),
    Command(
        "ros2-bridge",
        "ros2_bridge.node",
        "drive a ROS 2 base from cmd_vel over rmw_zenoh or zenoh-bridge-ros2dds; poses from ROS 2",
        extra="ros2",
    ),
    Command("estop", "fleet.estop_command", "engage or release the fleet's software e-stop"),
    Command(
        "view",
        "viewer.node",
        "watch the live fleet (or a recording) in Foxglove and a browser console with the e-stop",
    ),
)


def _load(command: Command):
    if command.pending:
        return None
    try:
        return importlib.import_module(command.module)
    except ModuleNotFoundError as exc:
        missing = (exc.name or "").split(".")[0]
        if not command.extra or missing in ("fleet", "protocol", command.module.split(".")[0]):
            raise  # our own code is missing: a broken install, not a missing extra
        raise FleetError(
            f"{command.name} needs the {command.extra} extra (no module {missing!r}): "
            f"pip install 'ltl-fleet[{command.extra}]'"
        ) from None


class _Version(argparse.Action):
    """``--version``: looked up only when asked (importing `importlib.metadata` alone took
    44 ms, which every command would pay at parser build time)."""

    def __init__(self, option_strings: Sequence[str], dest: str, help: str | None = None):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, help=help)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        import importlib.metadata

        try:
            version = importlib.metadata.version("ltl-fleet")
        except importlib.metadata.PackageNotFoundError:  # a tree never installed
            version = "unknown"
        print(f"ltl-fleet {version} (packages from {PACKAGES_ROOT})")
        parser.exit()


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The full parser; with ``only``, configure just that subcommand (faster startup)."""
    parser = argparse.ArgumentParser(
        prog="ltl-fleet",
        description=(
            "Plan and control a fleet of robots, each with its own LTL task, over Zenoh. "
            "Run `ltl-fleet COMMAND --help` for a command's flags."
        ),
    )
    parser.add_argument(
        "--version",
        action=_Version,
        help="print the version and the directory the packages run from, and exit",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logs")
    parser.add_argument(
        "--log-level",
        default="INFO",
        choices=("DEBUG", "INFO", "WARNING", "ERROR"),
        help="log level of messages on stderr (default: INFO)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        description = command.help
        if command.pending:
            description += f" (not available yet: brought by {command.pending})"
        p = sub.add_parser(command.name, help=description, description=description)
        if only is not None and command.name != only:
            continue
        module = _load(command)
        if module is not None:
            module.configure(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ltl-fleet`` console script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    names = {c.name: c for c in COMMANDS}
    chosen = next((a for a in argv if a in names), None)
    debug = "--debug" in argv
    try:
        parser = build_parser(only=chosen)
        args = parser.parse_args(argv)
    except FleetError as exc:
        print(f"ltl-fleet: error: {exc}", file=sys.stderr)
        return 2
    level = logging.DEBUG if args.debug else getattr(logging, args.log_level)
    logging.basicConfig(
        level=level, format="%(asctime)s %(name)s %(levelname)s: %(message)s", stream=sys.stderr
    )
    watch_parent()  # a launcher's child ends with its launcher (protocol.process)
    command = names[args.command]
    if command.pending:
        print(
            f"ltl-fleet {command.name}: not available yet (brought by {command.pending})",
            file=sys.stderr,
        )
        return 3
    try:
        return int(_load(command).main(args) or 0)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        return 0
    except FleetError as exc:
        if debug:
            raise
        print(f"ltl-fleet {command.name}: error: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:
        if debug:
            raise
        print(
            f"ltl-fleet {command.name}: internal error: {type(exc).__name__}: {exc} "
            "(this is a bug; rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return 70


if __name__ == "__main__":
    raise SystemExit(main())
