"""``ltl-fleet agent --scenario S --robot ID``: one robot's agent process on the bus.

Subscribes the mocap frames (every body in one message, latest only; per-body poses until
the first frame arrives, for pose sources that publish no frames, e.g. ROS 2 bridges), its
own teleop, the e-stop, the clock (simulation: it follows the frames' stamps between the
clock's messages, which come at ``sim.clock_rate``), and in priority mode the other robots'
states; runs `AgentCore.step` at ``control.rate`` (10 Hz) of the clock, each robot at its
own phase of the period (`tick_phase`: the agents of a host do not all wake on the same
frame and queue for its cores); publishes ``cmd_vel`` every tick, its state every tick, its
plan when it changes and events. It holds the liveliness token ``<ns>/alive/agent/<id>``
once its planner is built (the simulator waits for it).

Safety in the shell: the robot is commanded to stop (zero, source ``stop``) when its own pose
is older than `agents.observer.STALE_POSE` (0.3 s) or untracked, on e-stop, and on exit
(SIGTERM/SIGINT), after which it undeclares everything and closes the session; and while it
has had no router for longer than `ROUTER_LOST` (its session keeps retrying the router, at
most a second apart, and the loop sleeps on the clock: nothing spins), it commands stops
only, and reports the outage as a ``fault`` event when the router is back. Malformed or
foreign messages are rejected and counted per key, reported as ``reject`` events once a
second. Each tick waits for the next own mocap sample after its due time, so the command
answers the freshest pose.
"""

from __future__ import annotations

import argparse
import gc
import logging
import threading
import time
from collections import deque

import numpy as np

from agents.core import AgentCore, TickOutput
from agents.observation import Observation
from agents.observer import ObservationBuilder, tick_messages
from agents.state_store import StateStore
from agents.team_member import TeamMember
from protocol import keys
from protocol.bus import (
    add_bus_arguments,
    declare_publisher,
    declare_token,
    publish,
    session_from_args,
    subscribe,
    watch_liveliness,
)
from protocol.clock import SimClock, add_clock_argument, clock_from_args, is_foreign
from protocol.messages import (
    Clock,
    DecodeError,
    EStop,
    Event,
    MocapFrame,
    Pose,
    RobotState,
    TeamStatus,
    Teleop,
    Twist,
)
from protocol.process import stop_on_signals
from protocol.scenario import Scenario, load_scenario

log = logging.getLogger("ltl-fleet.agent")

TIMING_PERIOD = 5.0
"""[s of clock time] between two ``timing`` events (ticks and late ticks so far)."""
STATE_MAX_AGE = 3600.0
"""[s] a saved task state older than this (clock time) belongs to another run."""
ROUTER_LOST = 1.0
"""[s of wall time] without a router after which the agent commands stops only."""
LINK_POLL = 0.2
"""[s of wall time] between two looks at the session's router link."""


def tick_phase(scenario: Scenario, robot_id: str) -> float:
    """[s] where in the control period this robot ticks: spread evenly over the fleet in
    scenario order, so a host's agents share its cores instead of all answering one frame
    at once (which delays the last of them by the others' work)."""
    ids = [r.id for r in scenario.robots]
    return ids.index(robot_id) / len(ids) / scenario.control.rate


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", required=True, help="scenario file or shipped name")
    parser.add_argument("--robot", required=True, help="the robot id this agent drives")
    add_clock_argument(parser)
    parser.add_argument(
        "--state-dir",
        metavar="DIR",
        default=None,
        help="keep the tracked task state here, so a restarted agent resumes its task "
        "(default: none, a restart starts the task afresh)",
    )
    parser.add_argument(
        "--start-timeout",
        type=float,
        default=60.0,
        help="wall seconds to wait for the first clock message in sim mode (default 60)",
    )
    add_bus_arguments(parser)


class AgentNode:
    """The agent's shell around one `AgentCore`: Zenoh inputs feed an
    `ObservationBuilder` (under a lock), the loop ticks the core and publishes."""

    def __init__(
        self, scenario: Scenario, core: AgentCore, session, clock, member: TeamMember | None = None
    ) -> None:
        self.scenario = scenario
        self.core = core
        self.member = member
        self.id = core.id
        self.ns = scenario.namespace
        self.session = session
        self.clock = clock
        self._lock = threading.Lock()
        self.inputs = ObservationBuilder(scenario, core.id)
        self._arrival: float | None = None
        self._fresh_pose = threading.Event()
        self.rejected: dict[str, list] = {}
        self.tick_ms: deque[float] = deque(maxlen=10_000)
        self.latency_ms: deque[float] = deque(maxlen=10_000)
        self.waited_out = 0
        """ticks whose own pose did not come within two mocap periods of their start"""
        self.seq = 0
        self.ticks = self.late_ticks = 0
        self._pubs: dict[str, object] = {}
        self._frames = False
        """whether mocap frames arrive (then the per-body subscription is dropped)"""
        self._body_poses = subscribe(
            session, keys.mocap_all(self.ns), self._on_pose, Pose, self._reject
        )
        self.router_lost_since: float | None = None
        """[s of `time.monotonic`] when the router link was found gone, None while up"""
        self._subs = [
            subscribe(session, keys.mocap_frame(self.ns), self._on_frame, MocapFrame, self._reject),
            subscribe(
                session, keys.teleop(self.ns, self.id), self._on_teleop, Teleop, self._reject
            ),
            subscribe(session, keys.estop(self.ns), self._on_estop, EStop, self._reject),
            watch_liveliness(session, self.ns, self._on_alive, role="agent"),
        ]
        self._follows_frames = isinstance(clock, SimClock)
        if self._follows_frames:
            self._subs.append(
                subscribe(session, keys.clock(self.ns), self._on_clock, Clock, self._reject)
            )
        if self.inputs.priority_mode:
            self._subs.append(
                subscribe(
                    session, keys.state_all(self.ns), self._on_state, RobotState, self._reject
                )
            )
        robot_keys = [
            keys.cmd_vel(self.ns, self.id),
            keys.state(self.ns, self.id),
            keys.plan(self.ns, self.id),
            keys.event(self.ns, self.id),
        ]
        if member is not None:  # a team task: the others' verdicts, and our own
            self._subs.append(
                subscribe(session, keys.team_all(self.ns), self._on_team, TeamStatus, self._reject)
            )
            robot_keys.append(keys.team(self.ns, self.id))
        for key in robot_keys:
            self._pubs[key] = declare_publisher(session, key)
        self._token = declare_token(session, self.ns, "agent", self.id)

    # -- inputs (Zenoh threads) --------------------------------------------------------------

    def _reject(self, key: str, err: DecodeError | str) -> None:
        with self._lock:
            entry = self.rejected.setdefault(key, [0, ""])
            entry[0] += 1
            entry[1] = str(err)

    def _ident(self, key: str) -> str:
        return keys.parse(key).ident

    def _on_pose(self, key: str, msg: Pose) -> None:
        body = self._ident(key)
        if msg.body != body:
            self._reject(key, f"pose of {msg.body!r} on {body!r}'s key")
            return
        now = self.clock.now()
        if is_foreign(now, msg.t):
            self._reject(key, f"pose stamped {msg.t:.3f} in the future of {now:.3f}")
            return
        with self._lock:
            self.inputs.on_pose(msg)
            if body == self.id and msg.tracked:
                self._arrival = time.perf_counter()
        if body == self.id:
            self._fresh_pose.set()

    def _on_frame(self, key: str, msg: MocapFrame) -> None:
        now = self.clock.now()
        if is_foreign(now, msg.t):
            self._reject(key, f"frame stamped {msg.t:.3f} in the future of {now:.3f}")
            return
        if self._follows_frames:  # the simulator's clock comes less often than its frames
            self.clock.follow(msg.t)
        with self._lock:
            self.inputs.on_frame(msg)
            own = self.id in msg.bodies and msg.tracked[msg.bodies.index(self.id)]
            if own:
                self._arrival = time.perf_counter()
            self._frames = True
        if own:
            self._fresh_pose.set()

    def drop_body_poses(self) -> None:
        """Once frames arrive, stop taking every body's pose one message at a time (the
        same poses again, at a cost per agent that grows with the fleet)."""
        if self._frames and self._body_poses is not None:
            self._body_poses.undeclare()
            self._body_poses = None
            log.info("%s: reading mocap frames on %s", self.id, keys.mocap_frame(self.ns))

    def watch_router(self, stop: threading.Event) -> None:
        """Until ``stop``: note when the session has had no router for `ROUTER_LOST` [s]
        (the robot is then commanded to stop) and when it is back (a ``fault`` event)."""
        gone = None
        while not stop.wait(LINK_POLL):
            linked = bool(list(self.session.info.routers_zid()))
            mono = time.monotonic()
            if not linked:
                gone = gone or mono
                if self.router_lost_since is None and mono - gone >= ROUTER_LOST:
                    self.router_lost_since = gone
                    log.warning(
                        "%s: no router for %.1f s: commanding stops; reconnecting",
                        self.id,
                        mono - gone,
                    )
            elif gone is not None:
                lost, gone = mono - gone, None
                if self.router_lost_since is not None:
                    self.router_lost_since = None
                    log.warning("%s: router back after %.1f s", self.id, lost)
                    now = self.clock.now()
                    self._event(now, "fault", {"what": "router lost", "seconds": round(lost, 2)})

    def _on_state(self, key: str, msg: RobotState) -> None:
        ident = self._ident(key)
        if msg.robot != ident:
            self._reject(key, f"state of {msg.robot!r} on {ident!r}'s key")
        elif ident != self.id:
            with self._lock:
                self.inputs.on_state(msg)

    def _on_teleop(self, key: str, msg: Teleop) -> None:
        if msg.robot != self.id:
            self._reject(key, f"teleop for {msg.robot!r} on {self.id!r}'s key")
            return
        with self._lock:
            self.inputs.on_teleop(msg)

    def _on_estop(self, key: str, msg: EStop) -> None:
        with self._lock:
            if msg.engaged != self.inputs.estop:
                log.warning("e-stop %s by %s", "ENGAGED" if msg.engaged else "released", msg.source)
            self.inputs.estop = msg.engaged

    def _on_clock(self, key: str, msg: Clock) -> None:
        if not self.clock.feed(msg.t, msg.speed):
            self._reject(key, f"clock {msg.t:.3f} is not a continuation of {self.clock.now():.3f}")

    def _on_alive(self, role: str, ident: str, alive: bool) -> None:
        with self._lock:
            was_lost = ident in self.inputs.lost
            self.inputs.on_alive(ident, alive)
            if self.member is not None:
                self.member.on_alive(ident, alive, self.clock.now())
        if (
            ident == self.id
            or alive == (not was_lost)
            or keys.event(self.ns, self.id) not in self._pubs
        ):
            return
        # A robot whose agent vanished (its host or its router down) is an uncooperative
        # obstacle from now on, seen through mocap only; say so, and when it is back.
        log.warning("%s: %s's agent %s", self.id, ident, "is back" if alive else "is gone")
        what = "neighbour back" if alive else "neighbour lost"
        self._event(self.clock.now(), "info" if alive else "fault", {"what": what, "robot": ident})

    def _on_team(self, key: str, msg: TeamStatus) -> None:
        ident = self._ident(key)
        if msg.robot != ident:
            self._reject(key, f"team status of {msg.robot!r} on {ident!r}'s key")
        elif ident != self.id and self.member is not None:
            with self._lock:
                self.member.on_status(msg)

    def team_tick(self, now: float, obs: Observation) -> None:
        """Team tasks: publish the robot's verdict; when the team changed, re-allocate,
        swap the task if it changed and publish the ``team`` event."""
        if self.member is None:
            return
        with self._lock:
            decision = self.member.decide(now, self.core, obs.pose, obs.others)
        if decision.status is not None:
            publish(self._pubs[keys.team(self.ns, self.id)], decision.status)
        for kind, data in self.member.apply(decision, self.core):
            log.warning("%s: team %s %s", self.id, kind, data)
            self._event(now, kind, data)

    # -- the tick ----------------------------------------------------------------------------

    def observe(self, now: float) -> tuple[Observation, float | None]:
        """The core's observation at clock time ``now`` [s] and when the own pose arrived."""
        with self._lock:
            return self.inputs.build(now), self._arrival

    def publish(self, now: float, out: TickOutput, pose) -> None:
        self.seq += 1
        plan = self.core.plan_summary() if out.plan_changed else None
        messages = tick_messages(
            self.scenario, self.id, self.core.spec.priority, now, self.seq, out, pose, plan
        )
        for key, message in messages:
            publish(self._pubs[key], message)

    def _event(self, now: float, kind: str, data: dict) -> None:
        publish(self._pubs[keys.event(self.ns, self.id)], Event(now, self.id, kind, data))

    def report_rejections(self, now: float) -> None:
        with self._lock:
            rejected, self.rejected = self.rejected, {}
        for key, (count, reason) in rejected.items():
            log.warning("rejected %d message(s) on %s: %s", count, key, reason)
            self._event(now, "reject", {"key": key, "count": count, "reason": reason[:200]})

    def stop_robot(self) -> None:
        """Send a zero command (exit, fault)."""
        self.seq += 1
        twist = Twist(self.clock.now(), self.seq, self.id, 0.0, 0.0, 0.0, "stop")
        publish(self._pubs[keys.cmd_vel(self.ns, self.id)], twist)

    def resume(self, store: StateStore) -> None:
        """Resume the task from the store's snapshot if it belongs to this run: saved at a
        clock time not after now (a new simulation restarts its clock at 0) and less than
        `STATE_MAX_AGE` ago."""
        snapshot = store.load()
        now = self.clock.now()
        if snapshot is None:
            return
        t = snapshot.get("t")
        if not isinstance(t, (int, float)) or t > now + 1.0 or now - t > STATE_MAX_AGE:
            log.info("%s: ignoring %s from another run", self.id, store.path)
            return
        if self.core.restore(snapshot):
            b = self.core.executive.belief
            log.warning(
                "%s: resumed the task at %s with Büchi states %s (%d suffix cycles done)",
                self.id,
                b.region,
                sorted(b.states),
                self.core.executive.suffix_cycles,
            )
        else:
            log.warning("%s: %s does not fit this task; starting afresh", self.id, store.path)

    def run(self, stop: threading.Event, store: StateStore | None = None) -> None:
        period = 1.0 / self.scenario.control.rate
        saved = None
        failure = ""
        skew_warned = False
        next_tick = self.clock.now()
        next_report = next_tick + 1.0
        pose_period = 1.0 / self.scenario.sim.rate
        ticks = late = 0
        next_timing = next_tick + TIMING_PERIOD
        next_tick += (tick_phase(self.scenario, self.id) - next_tick) % period
        watch = threading.Thread(target=self.watch_router, args=(stop,), daemon=True)
        watch.start()
        while self.clock.sleep_until(next_tick, stop):
            self.drop_body_poses()
            if self.router_lost_since is not None:  # nothing we see is current
                self.stop_robot()
                next_tick = max(next_tick + period, self.clock.now())
                continue
            # A tick that starts more than half a period after it was due is late: its
            # command answers a world that has moved on (a busy machine, a fast simulator).
            ticks += 1
            if self.clock.now() - next_tick > 0.5 * period:
                late += 1
            # Tick on the next own mocap sample, so the command answers the freshest pose
            # (latency = the core's work, not the pose's age); a missing sample only delays
            # the tick by two mocap periods, then the core sees a stale pose and stops.
            self._fresh_pose.clear()
            in_time = self._fresh_pose.wait(
                2 * pose_period / max(getattr(self.clock, "speed", 1.0), 1e-3)
            )
            now = self.clock.now()
            obs, arrival = self.observe(now)
            t0 = time.perf_counter()
            try:
                self.team_tick(now, obs)
                out = self.core.step(obs)
            except Exception as exc:  # the core must never take the robot down uncontrolled
                error = f"{type(exc).__name__}: {exc}"[:200]
                if error != failure:  # once per distinct failure, not at 10 Hz
                    failure = error
                    log.exception("control tick failed; stopping the robot")
                    self._event(now, "fault", {"what": "control tick failed", "error": error})
                self.stop_robot()
                next_tick += period
                continue
            failure = ""
            if obs.pose is None and "ahead" in obs.pose_problem and not skew_warned:
                skew_warned = True  # on hardware: the mocap host's clock runs ahead of ours
                log.warning(
                    "%s: own pose %s; are the hosts' clocks synced? (chronyc tracking)",
                    self.id,
                    obs.pose_problem,
                )
            self.publish(now, out, obs.pose)
            if store is not None:
                ex = self.core.executive
                key = (ex.belief, ex.suffix_cycles)
                if key != saved:
                    store.save(self.core.snapshot(now))
                    saved = key
            t1 = time.perf_counter()
            self.tick_ms.append((t1 - t0) * 1e3)
            # pose->cmd_vel answers "how soon after a pose comes is it answered": measured on
            # the ticks whose pose came in time; a tick that waited out the pose (a late
            # frame, the simulator gone) is counted on its own instead of as a latency of
            # the wait (`timing`).
            if not in_time:
                self.waited_out += 1
            elif arrival is not None and obs.pose is not None:
                self.latency_ms.append((t1 - arrival) * 1e3)
            if now >= next_report:
                next_report = now + 1.0
                self.report_rejections(now)
            if now >= next_timing:
                next_timing = now + TIMING_PERIOD
                self._event(now, "timing", {"ticks": ticks, "late": late})
            next_tick += period
            if next_tick < self.clock.now() - 5 * period:
                next_tick = self.clock.now()  # fell far behind (suspended): resynchronise
        self.ticks, self.late_ticks = ticks, late

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        if self._body_poses is not None:
            self._body_poses.undeclare()
        self._token.undeclare()

    def timing(self) -> str:
        if not self.tick_ms:
            return "no ticks"
        tick = np.percentile(np.array(self.tick_ms), [50, 99])
        lat = (
            np.percentile(np.array(self.latency_ms), [50, 99])
            if self.latency_ms
            else (np.nan, np.nan)
        )
        return (
            f"{len(self.tick_ms)} ticks; step p50 {tick[0]:.2f} ms p99 {tick[1]:.2f} ms; "
            f"pose->cmd_vel p50 {lat[0]:.2f} ms p99 {lat[1]:.2f} ms; "
            f"{self.waited_out} waited out the pose"
        )


def main(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    scenario.robot(args.robot)  # unknown id: one clear error before any work
    stop = stop_on_signals()
    member = TeamMember(scenario, args.robot) if scenario.team is not None else None
    planner = member.initial_planner() if member is not None else None
    # latencies measured here
    core = AgentCore(scenario, args.robot, planner=planner, timer=time.perf_counter)
    clock = clock_from_args(args)
    session = session_from_args(args, identity=args.robot)
    node = None
    try:
        node = AgentNode(scenario, core, session, clock, member)
        plan = core.executive.plan
        log.info(
            "%s: task %s; plan prefix %s suffix %s (cost %.1f)",
            args.robot,
            core.planner.task.text,
            list(plan.prefix_regions),
            list(plan.suffix_regions),
            plan.cost.total,
        )
        waiting = isinstance(clock, SimClock)
        if waiting and not clock.wait_started(args.start_timeout, stop) and not stop.is_set():
            log.error(
                "no clock on %s within %g s; is `ltl-fleet sim` running?",
                keys.clock(scenario.namespace),
                args.start_timeout,
            )
            return 1
        store = None
        if args.state_dir is not None:
            store = StateStore(args.state_dir, scenario.name, args.robot)
            node.resume(store)
        # The planner's and solvers' objects live for the whole run: move them out of the
        # collector's way so its pauses stay short during ticks.
        gc.freeze()
        node.run(stop, store)
        node.report_rejections(clock.now())
        node._event(clock.now(), "timing", {"ticks": node.ticks, "late": node.late_ticks})
        log.info("%s stopping: %s", args.robot, node.timing())
    finally:
        if node is not None:
            node.stop_robot()
            node.close()
        session.close()
    return 0
