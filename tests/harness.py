"""Test harness for tests that start real processes: the launcher's own child-process
management (`fleet.processes`: process groups, logs, stop with SIGTERM then SIGKILL), with
readiness waits on output and failure descriptions for assertion messages."""

from __future__ import annotations

import itertools
import math
import shutil
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from fleet.processes import ChildProcesses, free_port, ltl_fleet_argv
from fleet.provenance import Provenance
from protocol import keys
from protocol.bus import SampleQueue, config_path, load_config, open_session
from protocol.clock import SimClock
from protocol.messages import Clock, DecodeError, Pose, decode
from protocol.scenario import Scenario

__all__ = [
    "ProcessGroup",
    "RegionWatch",
    "free_port",
    "goal_deadline",
    "ltl_fleet_command",
    "make_certs",
    "wait_until",
]

ltl_fleet_command = ltl_fleet_argv
"""How to start `ltl-fleet` on the packages the tests import (`fleet.processes.ltl_fleet_argv`)."""


def wait_until(predicate: Callable[[], object], timeout: float, interval: float = 0.02) -> bool:
    """Poll ``predicate`` until it is truthy or ``timeout`` [s] passes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())


def stopped_after(poses: Sequence[Pose], t0: float, hold: float = 0.3) -> float | None:
    """First pose time [s] after ``t0`` from which the body stands still (not a nanometre of
    motion) for at least ``hold`` s of its poses: judged by the poses' own times, so a
    recording that dropped some best-effort samples on a busy machine judges the same."""
    after = [p for p in poses if p.t >= t0 and p.tracked]
    for i, p in enumerate(after):
        j = i
        while j + 1 < len(after) and math.hypot(after[j + 1].x - p.x, after[j + 1].y - p.y) < 1e-9:
            j += 1
            if after[j].t - p.t >= hold:
                return p.t
    return None


def moving_after(poses: Sequence[Pose], t0: float) -> float | None:
    """First pose time [s] after ``t0`` at which the body has moved."""
    after = [p for p in poses if p.t >= t0 and p.tracked]
    for a, b in itertools.pairwise(after):
        if math.hypot(b.x - a.x, b.y - a.y) > 1e-6:
            return b.t
    return None


def goal_deadline(scenario: Scenario, robot_id: str, cycles: float = 1.0) -> float:
    """[s of sim time] in which a robot visits every goal of its plan from anywhere on it,
    derived from the scenario: the walk of the prefix and ``cycles`` suffix cycles [m] at
    ``v_max`` twice over (turns, the MPC slowing into each region's centre, conflicts),
    plus 5 s. Tests bound simulated time with it, never wall time."""
    from agents.planning.planner import RobotPlanner

    plan = RobotPlanner.from_scenario(scenario, robot_id).plan()
    v_max = scenario.robot(robot_id).params.v_max
    return 2.0 * (plan.cost.prefix + cycles * plan.cost.suffix) / v_max + 5.0


class RegionWatch:
    """A client session of the test's own that follows the simulator's clock and the robots'
    regions from their believed poses (`fleet.provenance`, as the summary): a test waits on
    what the run achieved in simulated time instead of sleeping on the wall clock."""

    def __init__(self, endpoint: str, scenario: Scenario) -> None:
        self.session = open_session(load_config(connect=[endpoint], identity="operator"))
        self.scenario = scenario
        self.clock = SimClock()
        self.entries: dict[str, list[tuple[float, str]]] = {r.id: [] for r in scenario.robots}
        """robot -> (sim time, region entered), in order"""
        self._provenance = Provenance(scenario)
        self._region: dict[str, str | None] = dict.fromkeys(self.entries)
        self._lock = threading.Lock()
        ns = scenario.namespace
        self._subs = [
            SampleQueue(self.session, keys.clock(ns), self._on_clock),
            SampleQueue(self.session, keys.mocap_all(ns), self._on_pose),
        ]

    @property
    def t(self) -> float:
        """The simulator's time as this listener believes it [s]."""
        return self.clock.now()

    def _on_clock(self, sample) -> None:
        try:
            msg = decode(sample.payload.to_bytes(), Clock)
        except DecodeError:
            return
        self.clock.feed(msg.t, msg.speed)

    def _on_pose(self, sample) -> None:
        key = str(sample.key_expr)
        try:
            msg = decode(sample.payload.to_bytes(), Pose)
        except DecodeError:
            return
        with self._lock:
            believed = self._provenance.believe(key, msg, self.clock.now())
            if not believed or msg.body not in self.entries or not msg.tracked:
                return
            region = self.scenario.workspace.region_at(msg.x, msg.y)
            if region is not None and region != self._region[msg.body]:
                if self._region[msg.body] is not None:  # the start is no entry
                    self.entries[msg.body].append((msg.t, region))
                self._region[msg.body] = region

    def visited(self, robot: str, goals: Iterable[str], since: float = 0.0) -> bool:
        """Whether ``robot`` entered every region of ``goals`` at or after ``since`` [s]."""
        with self._lock:
            seen = {r for t, r in self.entries[robot] if t >= since}
        return set(goals) <= seen

    def regions_since(self, robots: Iterable[str], since: float) -> set[str]:
        """The regions ``robots`` entered at or after ``since`` [s], and, once the clock is
        past it, the regions they are in now (a robot parked in a goal enters it no more)."""
        robots = list(robots)
        with self._lock:
            out = {g for r in robots for t, g in self.entries[r] if t >= since}
            if self.clock.now() >= since:
                out |= {g for r in robots if (g := self._region[r]) is not None}
        return out

    def until(self, t: float, timeout: float = 120.0) -> None:
        """Wait (at most ``timeout`` wall seconds) until the sim clock reaches ``t`` [s]."""
        assert wait_until(lambda: self.t >= t, timeout), f"sim clock stuck at {self.t:.2f}"

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self.session.close()


def make_certs(out: Path) -> Path:
    """A test CA and the secured bus's certificates in ``out`` (``make_certs.sh``); ``out``."""
    subprocess.run(
        ["bash", str(config_path("broker_config/secure/make_certs.sh")), str(out)],
        check=True,
        capture_output=True,
        timeout=60,
    )
    return out


class ProcessGroup(ChildProcesses):
    """Processes started for one test; all stopped on exit of the ``with``, whatever
    happened."""

    def __init__(self) -> None:
        super().__init__(Path(tempfile.mkdtemp(prefix="ltl-fleet-test-")))

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        self.finish(keep_logs=exc_type is not None)

    def finish(self, keep_logs: bool) -> None:
        """Stop every process; keep the logs (so a failure can be read afterwards) or not."""
        self.stop_all()
        if keep_logs:
            print(f"process logs kept in {self.log_dir}")
        else:
            shutil.rmtree(self.log_dir, ignore_errors=True)

    @property
    def procs(self) -> dict:
        """Name -> `subprocess.Popen`."""
        return {name: child.proc for name, child in self.children.items()}

    def start(self, name: str, argv: Sequence[str], env: dict[str, str] | None = None):
        return super().start(name, list(argv), env).proc

    def output(self, name: str) -> str:
        child = self.children.get(name)
        return child.output(10_000) if child is not None else ""

    def wait_for_output(self, name: str, text: str, timeout: float) -> bool:
        proc = self.children[name].proc
        wait_until(lambda: text in self.output(name) or proc.poll() is not None, timeout)
        return text in self.output(name)

    def describe(self) -> str:
        """Every process's exit code and the tail of its log, for assertion messages."""
        return "\n".join(
            f"--- {name} (exit {c.proc.poll()}) ---\n{c.output(25)}"
            for name, c in self.children.items()
        )
