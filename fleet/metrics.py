"""Run metrics from the bus messages alone: the same code feeds the launcher's live progress
line, writes ``summary.json`` and backs ``ltl-fleet report``.

`RunMetrics.feed(key, message, received)` takes every sample in time order (live from the
bus or read back from a recording) with the time it was received [s of the receiver's
clock; a recording's log time], and believes only what the run's own processes could have
published (`fleet.provenance`: forged poses, clocks and events change no figure);
`summary()` returns::

    {"scenario", "duration", "collisions", "encounters",
     "min_distance": {"robot_robot", "robot_human"},
     "robots": {"<id>": {"visits": {"<region>": n}, "dwell_s": {"<region>": s},
                         "goal_entries": n, "suffix_cycles": n, "conflicts": n,
                         "replans": n, "replan_ms": {"p50", "p99", "max"},
                         "violations": n, "deadlocks": n, "least_distance": m,
                         "modes_s": {"<mode>": s}, "stops": {"<mode>: <reason>": n},
                         "longest_stall_s": s}},
     "timing": {"speed", "real_time_factor", "slowest_second", "ticks", "late_ticks",
                "late_by_robot": {"<robot>": n}} | null (lockstep),
     "team": {"task", "goal_visits": {"<region>": n}, "reallocations": n,
              "allocation": {"<robot>": "<subtasks>"}}}       (team tasks only)

``team.goal_visits`` counts entries into the team task's goal regions by any robot;
``reallocations`` the team changes seen (the most ``team`` events, the start's aside, any
one robot published), ``allocation`` the last one published.

Region visits and task violations are computed independently of what the agents claim:
from the mocap poses (region entered = the region of the pose changed; ``dwell_s``: the time
[s] spent in each region, start included, which shows how long a robot whose plan parks it
in its goal -- suffix ``[R26, R26]`` -- kept it covered) and, for violations,
by running the robot's own Büchi automaton on the observed region trace (`TaskMonitor`):
every entry after which no accepting run remains possible counts as one violation (entering
R20 under ``[] !R20``). Collisions are the simulator's (it knows the true poses).

Liveness: ``modes_s`` is the time [s] each robot spent in each mode (from its state
broadcasts), ``stops`` counts its switches into a mode that holds it still (`STALL_MODES`)
by mode and reason (``stop: no fresh pose``, ``yield``, ``wait`` ...; ``watchdog: cmd_vel
stale`` is the simulator or a bridge stopping a base whose commands stopped arriving), and
``longest_stall_s`` is the longest time [s] it stayed in such a mode while no other body was
within reach: its sensing radius plus the other's radius (`alone`), i.e. while nothing it
could see held it back. ``goal_entries`` counts the entries into the task's goal regions
that serve a goal anew: with two or more goal regions, entering the one the robot entered
last (or started in) does not count -- a robot pushed out of its goal by a passer-by and
back in, or one wobbling over the goal's edge, serves nothing its task asks for (the
crowds and the doorway counted such re-entries, alone a robot never makes them, so the
ratio of the two overstated the efficiency); with one goal region every entry counts.

Conflicts: ``robots.<id>.conflicts`` counts the onsets each robot reported (a body entering
its sensing area); ``encounters`` counts them once per pair and encounter, as the thesis
counts "conflicts detected" (two robots that sense each other report one conflict each).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fleet.provenance import Provenance
from protocol import keys
from protocol.messages import Event, Message, MocapFrame, Pose, RobotState
from protocol.scenario import Scenario

__all__ = ["Proximity", "RobotMetrics", "RunMetrics", "percentiles"]

PAIR_WINDOW = 0.05
"""[s] two poses closer in time than this are compared for the least distance."""

DWELL_GAP = 0.5
"""[s] a longer gap between two tracked poses (a dropout) is not counted as dwell time."""

STALL_MODES = frozenset({"idle", "wait", "replan", "yield", "stop", "fault"})
"""Agent modes in which the robot is held still by its own decision (not ``navigate``,
``local``, ``teleop`` or ``done``)."""


def percentiles(values: list[float]) -> dict[str, float | None]:
    """p50, p99 and max of a list (None when empty)."""
    if not values:
        return {"p50": None, "p99": None, "max": None}
    arr = np.asarray(values, dtype=float)
    return {
        "p50": round(float(np.percentile(arr, 50)), 3),
        "p99": round(float(np.percentile(arr, 99)), 3),
        "max": round(float(arr.max()), 3),
    }


@dataclass
class RobotMetrics:
    """What one robot did, as observed on the bus."""

    region: str | None = None
    visits: Counter[str] = field(default_factory=Counter)
    dwell: Counter[str] = field(default_factory=Counter)
    """[s] time in each region."""
    last_pose_t: float | None = None
    suffix_cycles: int = 0
    conflicts: int = 0
    replans: int = 0
    replan_ms: list[float] = field(default_factory=list)
    violations: int = 0
    deadlocks: int = 0
    mode: str = ""
    least_distance: float = math.inf
    goals: tuple[str, ...] = ()
    goal_entries: int = 0
    """entries into a goal region that serve a goal anew (module docstring)"""
    last_goal: str | None = None
    """the goal region entered last (or started in)"""
    modes: Counter[str] = field(default_factory=Counter)
    """[s] time in each mode"""
    stops: Counter[str] = field(default_factory=Counter)
    """entries into a stall mode, by ``mode: reason``"""
    longest_stall: float = 0.0
    """[s] the longest stall with no body within reach"""
    _stall: float = 0.0
    _state_t: float | None = None

    def as_dict(self) -> dict[str, Any]:
        return {
            "visits": dict(sorted(self.visits.items(), key=lambda kv: int(kv[0][1:]))),
            "dwell_s": {
                r: round(v, 1) for r, v in sorted(self.dwell.items(), key=lambda kv: int(kv[0][1:]))
            },
            "goal_entries": self.goal_entries,
            "suffix_cycles": self.suffix_cycles,
            "conflicts": self.conflicts,
            "replans": self.replans,
            "replan_ms": percentiles(self.replan_ms),
            "violations": self.violations,
            "deadlocks": self.deadlocks,
            "least_distance": None
            if math.isinf(self.least_distance)
            else round(self.least_distance, 4),
            "modes_s": {m: round(v, 1) for m, v in sorted(self.modes.items())},
            "stops": dict(sorted(self.stops.items())),
            "longest_stall_s": round(self.longest_stall, 2),
        }


TaskMonitorFactory = Callable[[Scenario, str], Any]
"""Builds, for a robot, an object with ``start(region)`` (the first region observed) and
``enter(region) -> bool`` (True: that entry violated the task). Injected so this module needs
no planner to be tested."""


class Proximity:
    """Least centre distances between bodies, from their latest poses.

    Poses come one at a time (`add`); pairs are compared when the stamp changes (`flush`), so
    the bodies of a mocap frame, which share a stamp, are compared once per frame: N x N in a
    few array operations when the fleet is large, in plain floats when it is small (where
    NumPy's per-call cost is the larger one). Two poses are compared when their stamps are at
    most `PAIR_WINDOW` apart. Robots come first in ``bodies`` (the first ``n_robots``); pairs
    of two people are not counted."""

    ARRAY_PAIRS = 64
    """compare with NumPy from this many pairs (new poses x bodies) on"""

    def __init__(self, bodies: list[str], radii: list[float], n_robots: int) -> None:
        self.bodies = bodies
        self.index = {b: i for i, b in enumerate(bodies)}
        n = len(bodies)
        self.radius = list(radii)
        self.is_robot = [i < n_robots for i in range(n)]
        self.t = [-math.inf] * n
        self.x = [0.0] * n
        self.y = [0.0] * n
        self.least = [math.inf] * n
        """[m] per body, the least distance to any other body so far (robots only)"""
        self.robot_robot = math.inf
        self.robot_human = math.inf
        self._new: set[int] = set()
        self._stamp: float | None = None
        robot = np.asarray(self.is_robot, dtype=bool)
        self._both = robot[:, None] & robot[None, :]
        self._one = robot[:, None] ^ robot[None, :]

    def add(self, body: str, t: float, x: float, y: float) -> None:
        """The latest pose of ``body`` (one of `bodies`): stamp [s], position [m, world]."""
        if self._stamp is not None and t != self._stamp:
            self._compare()
        self._stamp = t
        i = self.index[body]
        self.t[i], self.x[i], self.y[i] = t, x, y
        self._new.add(i)

    def flush(self, robots: dict[str, RobotMetrics]) -> None:
        """Compare the poses added since the last comparison and write each robot's least
        distance into ``robots``."""
        self._compare()
        for body, robot, least in zip(self.bodies, self.is_robot, self.least, strict=True):
            if robot and least < math.inf:
                robots[body].least_distance = least

    def _compare(self) -> None:
        if not self._new:
            return
        new = sorted(self._new)
        self._new.clear()
        if len(new) * len(self.bodies) >= self.ARRAY_PAIRS:
            self._compare_arrays(new)
            return
        t, x, y, robot, least = self.t, self.x, self.y, self.is_robot, self.least
        for i in new:
            ti, xi, yi, ri = t[i], x[i], y[i], robot[i]
            for j, tj in enumerate(t):
                if j == i or abs(tj - ti) > PAIR_WINDOW or not (ri or robot[j]):
                    continue
                d = math.hypot(x[j] - xi, y[j] - yi)
                if ri and robot[j]:
                    self.robot_robot = min(self.robot_robot, d)
                else:
                    self.robot_human = min(self.robot_human, d)
                least[i] = min(least[i], d)
                least[j] = min(least[j], d)

    def _compare_arrays(self, new: list[int]) -> None:
        rows = np.asarray(new)
        t, x, y = np.asarray(self.t), np.asarray(self.x), np.asarray(self.y)
        d = np.hypot(x[rows, None] - x, y[rows, None] - y)
        paired = np.abs(t[rows, None] - t) <= PAIR_WINDOW
        paired[np.arange(rows.size), rows] = False
        d[~paired] = np.inf
        both, one = self._both[rows], self._one[rows]
        self.robot_robot = min(self.robot_robot, float(d[both].min(initial=np.inf)))
        self.robot_human = min(self.robot_human, float(d[one].min(initial=np.inf)))
        d[~(both | one)] = np.inf  # two people: nobody's least distance
        least = np.asarray(self.least)
        least[rows] = np.minimum(least[rows], d.min(axis=1))
        self.least = np.minimum(least, d.min(axis=0)).tolist()

    def alone(self, body: str, reach: float) -> bool:
        """Whether no other body whose pose is at most `PAIR_WINDOW` older than ``body``'s
        is within ``reach`` [m] plus its radius of ``body``."""
        i = self.index[body]
        ti, xi, yi = self.t[i], self.x[i], self.y[i]
        if ti == -math.inf:
            return True
        return not any(
            j != i and ti - tj <= PAIR_WINDOW and math.hypot(xj - xi, yj - yi) <= reach + r
            for j, (tj, xj, yj, r) in enumerate(
                zip(self.t, self.x, self.y, self.radius, strict=True)
            )
        )


class RunMetrics:
    """Accumulates the metrics of one run (see module docstring)."""

    def __init__(self, scenario: Scenario, task_monitor: TaskMonitorFactory | None = None) -> None:
        self.scenario = scenario
        self.ns = scenario.namespace
        from fleet.scene import task_goals

        regions = scenario.workspace.regions
        self._robots = {
            r.id: RobotMetrics(goals=task_goals(r.task, regions)) for r in scenario.robots
        }
        self._reach = {r.id: r.params.sensing_radius for r in scenario.robots}
        self._is_robot = {r.id: True for r in scenario.robots} | {
            h.id: False for h in scenario.humans
        }
        self._near = Proximity(
            [r.id for r in scenario.robots] + [h.id for h in scenario.humans],
            [r.params.radius for r in scenario.robots] + [h.radius for h in scenario.humans],
            len(scenario.robots),
        )
        self._monitors = (
            {r.id: task_monitor(scenario, r.id) for r in scenario.robots} if task_monitor else {}
        )
        self.provenance = Provenance(scenario)
        self._collisions: set[tuple[float, frozenset[str]]] = set()
        self._speed: float | None = None
        self._rtf: float | None = None
        self._slowest = math.inf
        self._wall_per_sim: list[float] = []
        self._ticks: dict[str, tuple[int, int]] = {}
        self._sensing: dict[frozenset[str], set[str]] = {}
        self.encounters: dict[frozenset[str], int] = {}
        """encounters per pair of bodies (`_on_encounter`)"""
        self.t = 0.0
        self._team_events: Counter[str] = Counter()
        self._allocation: dict[str, str] = {}

    # -- feeding -----------------------------------------------------------------------------

    def feed(self, key: str, message: Message | None, received: float) -> None:
        """One bus sample received at ``received`` [s] (``message`` None: undecodable);
        ignored unless the run's own processes could have sent it (`fleet.provenance`)."""
        if self.provenance.believe(key, message, received):
            self.feed_believed(key, message)

    def feed_believed(self, key: str, message: Message) -> None:
        """One bus sample the caller's `provenance` already believed."""
        self.t = max(self.t, message.t)
        if isinstance(message, Pose):
            self._on_pose(message)
            return
        if isinstance(message, MocapFrame):
            return  # the same poses come one by one on their own keys
        try:
            parsed = keys.parse(key)
        except keys.KeyExprError:
            return
        if isinstance(message, Event):
            self._on_event(parsed, message)
        elif isinstance(message, RobotState) and parsed.ident in self._robots:
            self._on_state(parsed.ident, message)

    def alone(self, robot: str) -> bool:
        """Whether no other body is within ``robot``'s reach: its sensing radius plus the
        other's radius, from the latest believed poses (the last PAIR_WINDOW s)."""
        return self._near.alone(robot, self._reach[robot])

    def _on_state(self, robot_id: str, state: RobotState) -> None:
        robot = self._robots[robot_id]
        if robot._state_t is not None and robot.mode:
            dt = state.t - robot._state_t
            if 0.0 < dt <= DWELL_GAP:
                robot.modes[robot.mode] += dt
                if robot.mode in STALL_MODES and self.alone(robot_id):
                    robot._stall += dt
                    robot.longest_stall = max(robot.longest_stall, robot._stall)
                else:
                    robot._stall = 0.0
        robot._state_t = state.t
        robot.mode = state.mode

    def _on_pose(self, pose: Pose) -> None:
        body = pose.body
        if not pose.tracked or body not in self._is_robot:
            return
        self._near.add(body, pose.t, pose.x, pose.y)
        robot = self._robots.get(body)
        if robot is None:
            return
        if robot.region is not None and robot.last_pose_t is not None:
            gap = pose.t - robot.last_pose_t
            if 0.0 < gap <= DWELL_GAP:
                robot.dwell[robot.region] += gap
        robot.last_pose_t = pose.t
        region = self.scenario.workspace.region_at(pose.x, pose.y)
        if region is not None and region != robot.region:
            if robot.region is not None:  # the start region is not a visit
                robot.visits[region] += 1
                if region in robot.goals and (len(robot.goals) == 1 or region != robot.last_goal):
                    robot.goal_entries += 1
                monitor = self._monitors.get(body)
                if monitor is not None and monitor.enter(region):
                    robot.violations += 1
            elif (monitor := self._monitors.get(body)) is not None:
                monitor.start(region)
            robot.region = region
            if region in robot.goals:
                robot.last_goal = region

    def _on_event(self, parsed: keys.ParsedKey, event: Event) -> None:
        if event.kind == "timing":
            self._on_timing(parsed, event.data)
            return
        if event.kind == "collision":
            other = event.data.get("other")
            if parsed.kind == "event" and isinstance(other, str):
                self._collisions.add((round(event.t, 3), frozenset((parsed.ident, other))))
            return
        robot = self._robots.get(parsed.ident) if parsed.kind == "event" else None
        if robot is None:
            return
        if event.kind in ("conflict", "conflict_end"):
            other = event.data.get("other")
            if event.kind == "conflict":
                robot.conflicts += 1
            if isinstance(other, str):
                self._on_encounter(parsed.ident, other, event.kind == "conflict")
        elif event.kind == "replan":
            robot.replans += 1
            latency = event.data.get("latency_ms")
            if isinstance(latency, (int, float)):
                robot.replan_ms.append(float(latency))
        elif event.kind == "task":
            cycles = event.data.get("suffix_cycles")
            if isinstance(cycles, int):
                robot.suffix_cycles = max(robot.suffix_cycles, cycles)
        elif event.kind == "deadlock":
            robot.deadlocks += 1
        elif event.kind == "fault" and event.data.get("what") == "cmd_vel_stale":
            robot.stops["watchdog: cmd_vel stale"] += 1  # the simulator's or a bridge's
        elif event.kind == "mode" and event.data.get("to") in STALL_MODES:
            reason = event.data.get("reason")
            why = f": {reason}" if isinstance(reason, str) and reason else ""
            robot.stops[f"{event.data['to']}{why}"] += 1
        elif event.kind == "team":
            if event.data.get("initial") is not True:
                self._team_events[parsed.ident] += 1
            entries = event.data.get("allocation")
            if isinstance(entries, tuple):
                pairs = [e.split(": ", 1) for e in entries if isinstance(e, str) and ": " in e]
                self._allocation = {r: tasks for r, tasks in pairs}

    def _on_encounter(self, robot: str, other: str, sensed: bool) -> None:
        """An encounter of a pair is one stretch of time in which either of the two senses
        the other (a person: the robot senses it): counted once per pair, as the thesis
        counts conflicts, however many robots of the pair report it."""
        pair = frozenset((robot, other))
        sides = self._sensing.setdefault(pair, set())
        before = bool(sides)
        if sensed:
            sides.add(robot)
        else:
            sides.discard(robot)
        if sides and not before:
            self.encounters[pair] = self.encounters.get(pair, 0) + 1

    def _on_timing(self, parsed: keys.ParsedKey, data: dict[str, Any]) -> None:
        """The simulator's achieved real-time factor (per second, and over the run) and
        each agent's ticks and late ticks so far."""
        if parsed.kind == "node_event" and parsed.role == "sim":
            rtf, speed = data.get("rtf"), data.get("speed")
            if isinstance(speed, (int, float)):
                self._speed = float(speed)
            if isinstance(rtf, (int, float)) and rtf > 0:
                if data.get("final") is True:
                    self._rtf = float(rtf)
                else:
                    self._slowest = min(self._slowest, float(rtf))
                    self._wall_per_sim.append(1.0 / float(rtf))
        elif parsed.kind == "event" and parsed.ident in self._robots:
            ticks, late = data.get("ticks"), data.get("late")
            if isinstance(ticks, int) and isinstance(late, int):
                self._ticks[parsed.ident] = (ticks, late)

    def timing(self) -> dict[str, Any] | None:
        """What the run achieved against the speed asked for (None without a simulator's
        timing, e.g. in lockstep): ``speed`` asked, ``real_time_factor`` achieved over the
        run, ``slowest_second`` its worst one-second window, and the agents' ``ticks`` and
        ``late_ticks`` (started over half a period late), per robot and in all."""
        if self._speed is None:
            return None
        ticks = {r: t for r, (t, _) in self._ticks.items()}
        late = {r: n for r, (_, n) in self._ticks.items()}
        rtf = self._rtf
        if rtf is None and self._wall_per_sim:  # each window is one second of sim time
            rtf = round(len(self._wall_per_sim) / sum(self._wall_per_sim), 3)
        return {
            "speed": self._speed,
            "real_time_factor": rtf,
            "slowest_second": None if math.isinf(self._slowest) else self._slowest,
            "ticks": sum(ticks.values()),
            "late_ticks": sum(late.values()),
            "late_by_robot": dict(sorted(late.items())),
        }

    # -- results -----------------------------------------------------------------------------

    @property
    def robots(self) -> dict[str, RobotMetrics]:
        """Per robot metrics, with the least distances up to the latest pose."""
        self._near.flush(self._robots)
        return self._robots

    @property
    def min_robot_robot(self) -> float:
        """[m] least distance between two robots' centres so far (inf: none yet)."""
        self._near.flush(self._robots)
        return self._near.robot_robot

    @property
    def min_robot_human(self) -> float:
        """[m] least distance between a robot's and a person's centres so far."""
        self._near.flush(self._robots)
        return self._near.robot_human

    @property
    def collisions(self) -> int:
        return len(self._collisions)

    @property
    def violations(self) -> int:
        return sum(r.violations for r in self.robots.values())

    def summary(self, duration: float | None = None) -> dict[str, Any]:
        """The run's summary (the ``summary.json`` document)."""

        def dist(d: float) -> float | None:
            return None if math.isinf(d) else round(d, 4)

        return {
            "scenario": self.scenario.name,
            "duration": round(self.t if duration is None else duration, 3),
            "collisions": self.collisions,
            "encounters": sum(self.encounters.values()),
            "min_distance": {
                "robot_robot": dist(self.min_robot_robot),
                "robot_human": dist(self.min_robot_human),
            },
            "robots": {rid: m.as_dict() for rid, m in self.robots.items()},
            "timing": self.timing(),
            **({"team": self._team_summary()} if self.scenario.team is not None else {}),
        }

    def _team_summary(self) -> dict[str, Any]:
        from fleet.scene import task_goals

        team = self.scenario.team
        goals = task_goals(team.task, self.scenario.workspace.regions) if team else ()
        return {
            "task": team.task if team else "",
            "goal_visits": {
                g: sum(m.visits.get(g, 0) for m in self.robots.values()) for g in goals
            },
            "reallocations": max(self._team_events.values(), default=0),
            "allocation": dict(self._allocation),
        }

    def progress_line(self) -> str:
        """One line for the launcher: sim time, per robot region, goals visited, conflicts,
        least distance so far."""
        from fleet.scene import task_goals

        parts = [f"t={self.t:6.1f}s"]
        for robot in self.scenario.robots:
            m = self.robots[robot.id]
            goals = task_goals(robot.task, self.scenario.workspace.regions)
            seen = "/".join(f"{g}:{m.visits.get(g, 0)}" for g in goals) or "-"
            least = "-" if math.isinf(m.least_distance) else f"{m.least_distance:.2f}"
            parts.append(
                f"{robot.id} {m.region or '?'} {m.mode or '-'} goals {seen} "
                f"conf {m.conflicts} dmin {least}"
            )
        if self.collisions:
            parts.append(f"COLLISIONS {self.collisions}")
        return " | ".join(parts)
