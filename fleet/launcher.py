"""``ltl-fleet run SCENARIO``: the main job.

Starts a Zenoh router (unless ``--connect`` names one), the recorder, one ``ltl-fleet agent``
process per robot, one scripted ``ltl-fleet joystick`` per ``teleop`` entry and the
simulator, each as its own OS process with its log in the run directory; shows a live
progress line (sim time, per robot: current region, mode, goal visits, conflicts, least
distance so far); stops everything after ``--duration`` of sim time or on Ctrl-C,
signalling only the processes it started and leaving none behind; then writes
``DIR/run.mcap`` (the recording) and ``DIR/summary.json`` (`fleet.metrics`, computed from
the recording) and exits non-zero on any collision or task violation.

``--lockstep`` runs the same cores with the world in this one process instead
(`fleet.lockstep`): deterministic and as fast as the CPU allows, writing the same files.

``--view HOST:PORT`` also starts ``ltl-fleet view`` (`viewer.node`) on the run's bus: a
Foxglove WebSocket server on ``HOST:PORT`` and the operator console on the next port.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import threading
import time
from pathlib import Path

from fleet.metrics import RunMetrics
from fleet.processes import ChildProcesses, free_port, ltl_fleet_argv
from fleet.recording import read_recording
from fleet.report import summarize
from protocol import keys
from protocol.bus import BusError, SampleQueue, describe_config, load_config, open_session
from protocol.clock import SimClock
from protocol.errors import FleetError
from protocol.messages import Clock, DecodeError, decode
from protocol.process import stop_on_signals
from protocol.scenario import Scenario, load_scenario, resolve_scenario_path

log = logging.getLogger("ltl-fleet.run")

__all__ = ["HELD", "LATE_SHARE", "RunError", "configure", "main", "print_summary", "speed_warning"]


class RunError(FleetError, RuntimeError):
    """A process of the run died or never became ready."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario file, or the name of a shipped one (exp1_local)")
    parser.add_argument(
        "--duration", type=float, default=None, help="sim time [s] (default: the scenario's)"
    )
    parser.add_argument(
        "--speed", type=float, default=1.0, help="real-time factor K of the simulator (default 1)"
    )
    parser.add_argument(
        "--out", metavar="DIR", default=None, help="run directory (default: runs/<scenario>)"
    )
    parser.add_argument(
        "--connect",
        metavar="ENDPOINT",
        action="append",
        default=[],
        help="use this running router instead of starting one (repeatable)",
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        default="broker_config/client.json5",
        help="Zenoh client config of every process (broker_config/secure/client.json5: mTLS)",
    )
    parser.add_argument(
        "--router-config",
        metavar="FILE",
        default="broker_config/router.json5",
        help="config of the router it starts (broker_config/secure/router.json5: mTLS + ACL)",
    )
    parser.add_argument(
        "--lockstep", action="store_true", help="run the world and every agent in this process"
    )
    parser.add_argument("--seed", type=int, default=None, help="override the scenario's sim.seed")
    parser.add_argument(
        "--jitter",
        metavar="SEED",
        type=int,
        default=None,
        help="with --lockstep: the distributed timing, reproducibly (each agent its own tick "
        "phase, drawn from SEED; commands in effect fleet.lockstep.COMMAND_DELAY after it)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.add_argument(
        "--view",
        metavar="HOST:PORT",
        default=None,
        help="serve the run live: Foxglove WebSocket on HOST:PORT, the console on the next port",
    )


HELD = 0.95
"""a run held the speed asked for when it achieved at least this share of it"""
LATE_SHARE = 0.05
"""more late ticks than this share of all means the agents could not keep up"""


def speed_warning(timing: dict | None) -> str:
    """A warning line when the run did not hold the speed asked for (the simulator ran
    slower, or the agents' ticks were late), else empty."""
    if not timing or timing.get("real_time_factor") is None:
        return ""
    asked, got = timing["speed"], timing["real_time_factor"]
    late, ticks = timing["late_ticks"], timing["ticks"]
    problems = []
    if got < HELD * asked:
        problems.append(f"the simulator ran at x{got:.2f}")
    if ticks and late > LATE_SHARE * ticks:
        problems.append(f"{late} of {ticks} agent ticks were late")
    if not problems:
        return ""
    return (
        f"warning: --speed {asked:g} was not held on this machine ({'; '.join(problems)}); "
        "robots then act on older poses and stop more often: run slower (--speed), or "
        "--lockstep for a deterministic run as fast as the CPU allows"
    )


def print_summary(summary: dict, stream=sys.stdout) -> None:
    """The summary as a few readable lines."""
    md = summary["min_distance"]
    print(
        f"{summary['scenario']}: {summary['duration']:.1f} s, collisions {summary['collisions']}, "
        f"least distance robot-robot {md['robot_robot']} m, robot-human {md['robot_human']} m",
        file=stream,
    )
    for rid, r in summary["robots"].items():
        visits = ", ".join(f"{k}:{v}" for k, v in r["visits"].items())
        ms = r["replan_ms"]
        print(
            f"  {rid}: visits {visits or '-'}; suffix cycles {r['suffix_cycles']}; conflicts "
            f"{r['conflicts']}; replans {r['replans']} (p50 {ms['p50']} p99 {ms['p99']} ms); "
            f"violations {r['violations']}; deadlocks {r['deadlocks']}; longest stall "
            f"{r['longest_stall_s']} s"
            + (
                f"; stops {', '.join(f'{k} x{n}' for k, n in r['stops'].items())}"
                if r["stops"]
                else ""
            ),
            file=stream,
        )
    timing = summary.get("timing")
    if timing:
        print(
            f"  timing: asked x{timing['speed']:g}, achieved x{timing['real_time_factor']} "
            f"(slowest second x{timing['slowest_second']}), late ticks "
            f"{timing['late_ticks']} of {timing['ticks']}",
            file=stream,
        )
    warning = speed_warning(timing)
    if warning:
        print(warning, file=stream)
    team = summary.get("team")
    if team is not None:
        visits = ", ".join(f"{k}:{v}" for k, v in team["goal_visits"].items())
        print(
            f"  team {team['task']}: goal visits {visits or '-'}; reallocations "
            f"{team['reallocations']}",
            file=stream,
        )


class Progress:
    """The live progress line, from a client session's view of the bus."""

    def __init__(self, scenario: Scenario, session, quiet: bool) -> None:
        self.metrics = RunMetrics(scenario)
        self.quiet = quiet
        # Received times on the simulator's clock, as the recorder's: a forged clock
        # message is not a continuation and moves nothing.
        self.clock = SimClock()
        self._clock_key = keys.clock(scenario.namespace)
        self._lock = threading.Lock()
        self._sub = SampleQueue(session, keys.everything(scenario.namespace), self._on_sample)
        self._tty = sys.stdout.isatty()
        self._last_print = 0.0

    def _on_sample(self, sample) -> None:
        key = str(sample.key_expr)
        try:
            msg = decode(sample.payload.to_bytes())
        except DecodeError:
            return
        with self._lock:
            if key == self._clock_key and isinstance(msg, Clock):
                self.clock.feed(msg.t, msg.speed)
            self.metrics.feed(key, msg, self.clock.now())

    def show(self, final: bool = False) -> None:
        if self.quiet:
            return
        now = time.monotonic()
        if not final and not self._tty and now - self._last_print < 10.0:
            return
        self._last_print = now
        with self._lock:
            line = self.metrics.progress_line()
        if self._tty:
            print("\r" + line[:250].ljust(120), end="\n" if final else "", flush=True)
        else:
            print(line, flush=True)

    def close(self) -> None:
        self._sub.undeclare()


def run_distributed(
    args: argparse.Namespace, scenario: Scenario, scenario_path: Path, out: Path
) -> int:
    duration = args.duration if args.duration is not None else scenario.duration
    children = ChildProcesses(out)
    cli = ltl_fleet_argv()
    stop = stop_on_signals()
    recording = out / "run.mcap"
    endpoints = list(args.connect)
    session = progress = None
    try:
        if not endpoints:
            endpoint = f"{_router_scheme(args.router_config)}/127.0.0.1:{free_port()}"
            router = [*cli, "router", "--config", args.router_config, "--listen", endpoint]
            children.start("router", router)
            children.wait_ready("router", "router listening on", 30.0)
            endpoints = [endpoint]
        bus = ["--config", args.config]
        for e in endpoints:
            bus += ["--connect", e]
        s = str(scenario_path)
        children.start("recorder", [*cli, "record", "--scenario", s, "-o", str(recording), *bus])
        children.wait_ready("recorder", "recording", 30.0)
        if args.view is not None:
            view = [*cli, "view", "--scenario", s, "--listen", args.view, *bus]
            children.start("view", view)
            children.wait_ready("view", "console at", 30.0)
            for line in children.children["view"].output(50).splitlines():
                if line.startswith(("foxglove:", "console at")):
                    print(line, flush=True)
        for robot in scenario.robots:
            agent = [*cli, "agent", "--scenario", s, "--robot", robot.id, *bus]
            children.start(robot.id, [*agent, "--state-dir", str(out / "state")])
        for op in scenario.teleop:  # scripted operators (thesis experiment 3)
            children.start(
                f"joystick-{op.robot}",
                [*cli, "joystick", "--robot", op.robot, "--scenario", s, "--script", *bus],
            )
        sim = [
            *cli,
            "sim",
            "--scenario",
            s,
            "--speed",
            str(args.speed),
            "--duration",
            str(duration),
            *bus,
        ]
        if args.seed is not None:
            sim += ["--seed", str(args.seed)]
        children.start("sim", sim)
        try:
            session = open_session(load_config(args.config, endpoints, identity="operator"))
            progress = Progress(scenario, session, args.quiet)
        except BusError as exc:
            log.warning("no progress line: %s", exc)
        sim_child = children.children["sim"]
        while not stop.is_set() and sim_child.alive():
            dead = [
                c
                for c in children.dead()
                if c.name != "sim"
                and not (c.name.startswith("joystick-") and c.proc.returncode == 0)
            ]
            if dead:
                c = dead[0]
                raise RunError(
                    f"{c.name} exited with status {c.proc.returncode} (log {c.log}):\n{c.output()}"
                )
            if progress is not None:
                progress.show()
            stop.wait(0.5)
        if progress is not None:
            progress.show(final=True)
        if sim_child.proc.poll() not in (None, 0):
            raise RunError(f"the simulator failed (log {sim_child.log}):\n{sim_child.output()}")
    finally:
        if progress is not None:
            progress.close()
        if session is not None:
            session.close()
        children.stop("sim")
        for robot in scenario.robots:
            children.stop(robot.id)
        children.stop("recorder", timeout=30.0)
        children.stop_all()
    summary = summarize(read_recording(recording))
    return _finish(summary, out)


def _router_scheme(router_config: str) -> str:
    """The transport of the router config's first listen endpoint (``tcp``, ``tls`` ...),
    so the launcher's loopback endpoint keeps its security."""
    listen = describe_config(load_config(router_config, identity="router"))["listen"]
    return listen[0].split("/", 1)[0] if listen else "tcp"


def _finish(summary: dict, out: Path) -> int:
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print_summary(summary)
    print(f"wrote {out / 'run.mcap'} and {out / 'summary.json'}")
    bad = summary["collisions"] + sum(r["violations"] for r in summary["robots"].values())
    return 1 if bad else 0


def main(args: argparse.Namespace) -> int:
    scenario_path = resolve_scenario_path(args.scenario).resolve()
    scenario = load_scenario(scenario_path)
    from agents.control.mpc import check_drivable  # the agents refuse it: say so first

    check_drivable(scenario)
    if not args.speed > 0:
        raise RunError(f"--speed must be positive, got {args.speed}")
    if args.jitter is not None and not args.lockstep:
        raise RunError("--jitter is a timing of the lockstep run: give --lockstep with it")
    if args.view is not None:
        from viewer.node import parse_address

        parse_address(args.view, "--view")  # a bad address is an error before anything starts
    out = Path(args.out) if args.out else Path("runs") / scenario_path.stem
    out.mkdir(parents=True, exist_ok=True)
    if args.lockstep:
        if args.view is not None:
            raise RunError("--view needs the distributed run (a bus to watch), not --lockstep")
        from fleet.lockstep import Jitter, run_lockstep

        jitter = None if args.jitter is None else Jitter(args.jitter)
        summary = run_lockstep(
            scenario, scenario_path, out, args.duration, args.seed, args.quiet, jitter
        )
        return _finish(summary, out)
    return run_distributed(args, scenario, scenario_path, out)
