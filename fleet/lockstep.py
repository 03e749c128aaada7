"""``ltl-fleet run SCENARIO --lockstep``: the world and every agent core in one process.

Deterministic and as fast as the CPU allows: the simulator's `World` steps at ``sim.rate``;
every ``1 / control.rate`` s each robot's `AgentCore` ticks on the observation its node would
have built (`agents.observer`, from the same mocap poses, neighbour states, liveliness and
e-stop), and its outputs are the messages its node would have published. Everything is
encoded and recorded as on the bus, so the run directory holds the same ``run.mcap`` and
``summary.json`` as a distributed run (the summary is computed while the run goes, from the
samples as the recording holds them: what `fleet.report.summarize` reads back from it). Two
runs with the same seed make the same recording and summary; re-planning latencies are not
measured here (``replan_ms`` is null): they depend on the machine, and the distributed runner
and the benchmarks measure them.

Simplifications against the distributed runner, all in the direction of determinism:
commands take effect at the next world step (no transport delay) and agents tick in robot
order at the same instant. Since every agent takes every mocap frame at the same instants,
one `agents.observer.MocapIntake` tracks the bodies for all of them.

``--jitter SEED`` (`Jitter`) gives the run the distributed runner's timing, reproducibly:
each agent ticks at its own phase within the control period (drawn from the seed, as
independent processes do), starts up to `START_SPREAD` late (whole control periods, drawn
too: processes come up one after another, so the robots do not move in step) and its
command takes effect `COMMAND_DELAY` after its tick. The
distributed runs reach states that the plain lockstep runs of the same scenario and seed do
not (issue 14: a collision in a distributed crowd run, none in 40 lockstep seeds); a
jittered run reaches such states and can be replayed.
"""

from __future__ import annotations

import logging
import random
import time
from dataclasses import dataclass
from pathlib import Path

from agents.core import AgentCore
from agents.observer import MocapIntake, ObservationBuilder, tick_messages
from agents.planning.team.team_planner import TeamPlanner
from agents.team_member import TeamMember
from fleet.metrics import RunMetrics
from fleet.recording import RecordingWriter
from fleet.report import task_monitor_factory
from fleet.scene import to_ns
from hil.script import load_script
from hil.teleop import TeleopStream
from protocol import keys
from protocol.messages import Clock, Event, Message, MocapFrame, Pose, decode, encode
from protocol.scenario import Scenario
from sim.world import World

log = logging.getLogger("ltl-fleet.lockstep")

__all__ = ["COMMAND_DELAY", "START_SPREAD", "TELEOP_RATE", "Jitter", "LockstepRun", "run_lockstep"]

TELEOP_RATE = 50.0
"""[Hz] scripted operators publish at the joystick node's rate."""
COMMAND_DELAY = 0.02
"""[s] from a jittered agent's tick to its command taking effect: two world steps at the
default 100 Hz, for the tick's computation and the command's way to the simulator (a
chosen figure, not a measured one)."""
START_SPREAD = 0.15
"""[s] how late into the run a jittered agent may start ticking (whole control periods,
drawn for each): distributed runs' agents go from ``idle`` to ``navigate`` 0.1 to 0.2 s
into the run, one after another (a chosen figure from those). A world that starts
symmetric stays so in a run whose robots start together: two robots meeting head-on then
see mirrored scenes at every instant and never judge the encounter differently, as
distributed robots do."""
_FLAT = (Pose, MocapFrame)
"""Message types whose decoding of their own encoding is an equal message."""


@dataclass(frozen=True, slots=True)
class Jitter:
    """A jittered lockstep run's timing (module docstring): ``seed`` draws each agent's
    phase, a whole number of world steps within the control period, and its start, a whole
    number of control periods within ``start_spread`` [s]; ``delay`` [s] from a tick to its
    command taking effect, rounded to world steps."""

    seed: int
    delay: float = COMMAND_DELAY
    start_spread: float = START_SPREAD


class LockstepRun:
    """One deterministic in-process run (see the module docstring)."""

    def __init__(
        self, scenario: Scenario, seed: int | None = None, jitter: Jitter | None = None
    ) -> None:
        self.scenario = scenario
        self.world = World.from_scenario(scenario, seed=seed)
        # No timer: re-planning latencies are machine measurements, and a lockstep run must
        # not depend on the machine (they are measured by the distributed runner).
        self.members: dict[str, TeamMember] = {}
        if scenario.team is not None:  # one allocation, computed once, shared by the members
            team = TeamPlanner(scenario)
            self.members = {r.id: TeamMember(scenario, r.id, team) for r in scenario.robots}
            for member in self.members.values():  # every agent of a lockstep run is alive
                for r in scenario.robots:
                    member.on_alive(r.id, True, 0.0)
        self.cores = {
            r.id: AgentCore(
                scenario,
                r.id,
                planner=self.members[r.id].initial_planner() if self.members else None,
            )
            for r in scenario.robots
        }
        # Every agent takes every frame at the same instants: one mocap intake serves all.
        self.mocap = MocapIntake()
        self.inputs = {
            r.id: ObservationBuilder(scenario, r.id, self.mocap) for r in scenario.robots
        }
        self.seq = dict.fromkeys(self.cores, 0)
        self.ns = scenario.namespace
        self.sim_dt = 1.0 / scenario.sim.rate
        self.ticks_per_control = max(1, round(scenario.sim.rate / scenario.control.rate))
        self.ticks_per_teleop = max(1, round(scenario.sim.rate / TELEOP_RATE))
        hil = scenario.hil
        self.operators = [
            (
                op.robot,
                load_script(op.script, hil.v_max, hil.w_max),
                TeleopStream(op.robot, hil.v_max, hil.w_max),
            )
            for op in scenario.teleop
        ]
        self._step = 0
        # Each agent's phase and first tick [world steps] and its commands not yet in effect,
        # (step, robot, command); without jitter every phase is 0, every agent starts at
        # once and a command takes effect at once.
        self.phase = dict.fromkeys(self.cores, 0)
        self.start = dict.fromkeys(self.cores, 0)
        self.delay_steps = 0
        self._pending: list[tuple[int, str, tuple[float, float, float]]] = []
        if jitter is not None:
            draw = random.Random(jitter.seed)
            self.phase = {rid: draw.randrange(self.ticks_per_control) for rid in self.cores}
            self.delay_steps = max(0, round(jitter.delay / self.sim_dt))
            periods = int(jitter.start_spread * scenario.control.rate + 1e-9) + 1
            self.start = {
                rid: self.phase[rid] + self.ticks_per_control * draw.randrange(periods)
                for rid in self.cores
            }

    def _deliver(self, key: str, message: Message, sink) -> None:
        """What the bus would do: hand the message to its subscribers and the recorder."""
        if message.KIND == "state" and self.scenario.coordination == "priority":
            for b in self.inputs.values():
                b.on_state(message)
        sink(key, message)

    def _team_tick(self, rid: str, core: AgentCore, now: float, obs, sink) -> None:
        """Team tasks: what the agent's node does before its core's step (every robot is
        alive in lockstep; verdicts go straight to the other members)."""
        member = self.members.get(rid)
        if member is None:
            return
        decision = member.decide(now, core, obs.pose, obs.others)
        if decision.status is not None:
            for other, m in self.members.items():
                if other != rid:
                    m.on_status(decision.status)
            sink(keys.team(self.ns, rid), decision.status)
        for kind, data in member.apply(decision, core):
            sink(keys.event(self.ns, rid), Event(now, rid, kind, data))

    def step(self, sink) -> None:
        """One world step; every ``ticks_per_control`` steps, a control tick of every agent.
        ``sink(key, message)`` receives every message the run publishes."""
        world = self.world
        if self._step == 0:  # the poses at t = 0, as the simulator publishes them first
            self._publish_world(sink)
        if self.operators and self._step % self.ticks_per_teleop == 0:
            for robot, script, stream in self.operators:
                msg = stream.step(world.t, script.sample(world.t))
                if msg is not None:
                    self.inputs[robot].on_teleop(msg)
                    sink(keys.teleop(self.ns, robot), msg)
        now = world.t
        for rid, core in self.cores.items():
            if (
                self._step < self.start[rid]
                or (self._step - self.phase[rid]) % self.ticks_per_control
            ):
                continue
            obs = self.inputs[rid].build(now)
            self._team_tick(rid, core, now, obs, sink)
            out = core.step(obs)
            self.seq[rid] += 1
            plan = core.plan_summary() if out.plan_changed else None
            for key, msg in tick_messages(
                self.scenario, rid, core.spec.priority, now, self.seq[rid], out, obs.pose, plan
            ):
                self._deliver(key, msg, sink)
            self._pending.append((self._step + self.delay_steps, rid, (out.vx, out.vy, out.w)))
        if self._pending:  # in tick order: a robot's later command overrides its earlier one
            due = [p for p in self._pending if p[0] <= self._step]
            self._pending = [p for p in self._pending if p[0] > self._step]
            for _, rid, (vx, vy, w) in due:
                world.set_command(rid, vx, vy, w, now)
        for c in world.step(self.sim_dt):
            for me, other in ((c.a, c.b), (c.b, c.a)):
                if world.has_robot(me):
                    sink(
                        keys.event(self.ns, me),
                        Event(c.t, "sim", "collision", {"other": other, "distance": c.distance}),
                    )
        self._publish_world(sink)
        self._step += 1

    def _publish_world(self, sink) -> None:
        """Every body's pose and the clock, as the simulator publishes them each step: the
        agents take the step's mocap frame (as on the bus), the recording each body's pose
        (the figures are computed from those)."""
        t = self.world.t
        poses = self.world.poses()
        frame = MocapFrame.of(t, poses)
        self.mocap.on_frame(frame)
        for p in poses:
            sink(keys.mocap(self.ns, p.body), Pose(t, p.body, p.x, p.y, p.yaw, p.tracked))
        sink(keys.clock(self.ns), Clock(t, 1.0))  # no real-time factor in lockstep


def run_lockstep(
    scenario: Scenario,
    scenario_path: Path,
    out: Path,
    duration: float | None = None,
    seed: int | None = None,
    quiet: bool = False,
    jitter: Jitter | None = None,
) -> dict:
    """Run, record into ``out/run.mcap`` and return the summary."""
    duration = scenario.duration if duration is None else duration
    run = LockstepRun(scenario, seed, jitter)
    # The figures of summary.json, fed live as `summarize` would feed them from the
    # recording: the same samples in the same order, decoded from the same bytes, at their
    # log times (`tests/fleet/test_lockstep.py` checks the two summaries are equal).
    metrics = RunMetrics(scenario, task_monitor_factory())
    writer = RecordingWriter(
        out / "run.mcap",
        scenario,
        scenario_path.read_text(encoding="utf-8"),
        {
            "scenario": scenario.name,
            "namespace": scenario.namespace,
            "clock": "sim",
            "runner": "lockstep",
            **({} if jitter is None else {"jitter": f"{jitter.seed}, {jitter.delay:g} s"}),
        },
    )

    def sink(key: str, message: Message) -> None:
        payload = encode(message)
        # A pose and a frame are flat: each decodes to an equal message (and they are most
        # of the samples; a NaN of an untracked body decodes to NaN).
        recorded = message if type(message) in _FLAT else decode(payload)
        writer.write_decoded(key, payload, run.world.t, recorded)
        metrics.feed(key, recorded, to_ns(run.world.t) / 1e9)

    t0 = time.perf_counter()
    next_print = 10.0
    try:
        while run.world.t < duration - 1e-9:
            run.step(sink)
            if not quiet and run.world.t >= next_print:
                next_print += 10.0
                print(metrics.progress_line(), flush=True)
    finally:
        writer.finish()
    wall = time.perf_counter() - t0
    log.info(
        "lockstep: %.1f s of sim time in %.1f s (x%.1f)",
        run.world.t,
        wall,
        run.world.t / max(wall, 1e-9),
    )
    return metrics.summary()
