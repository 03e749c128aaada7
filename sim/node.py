"""``ltl-fleet sim``: the simulator process, the lab's stand-in on the bus.

Integrates every robot at ``sim.rate`` (100 Hz) from its latest ``cmd_vel``, moves the people,
and publishes what the Qualisys system would: every step one frame holding every body on
``<ns>/mocap_frame`` (what the agents read) and each body's pose on ``<ns>/mocap/<body>``
(for tools, the recorder and the figures), plus the simulated clock on ``<ns>/clock`` at
``sim.clock_rate`` (every step with ``--no-frames``: the agents follow the frames' stamps
between clock messages), optionally ``--speed K`` times faster than real time. Like the
HEBI bridge it stops a robot whose command is older than ``sim.watchdog`` and every robot
while the e-stop is engaged. Collisions and watchdog stops (a ``fault`` ``cmd_vel_stale``,
as a bridge reports it) are published as events of the robots involved.

Commands are checked before use: the message's robot must match its key and be known,
its time must be neither stale nor in the future; rejections are counted per key and
reported as ``reject`` events once a second.
"""

from __future__ import annotations

import argparse
import logging
import threading
import time
from collections import Counter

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
from protocol.clock import is_foreign
from protocol.messages import Clock, DecodeError, EStop, Event, MocapFrame, Pose, Twist
from protocol.process import stop_on_signals
from protocol.scenario import Scenario, load_scenario
from sim.world import World

log = logging.getLogger("ltl-fleet.sim")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", required=True, help="scenario file or shipped name")
    parser.add_argument(
        "--speed", type=float, default=1.0, help="real-time factor K (default 1: real time)"
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="stop after this much sim time [s] (default: run until stopped)",
    )
    parser.add_argument("--seed", type=int, default=None, help="override the scenario's sim.seed")
    parser.add_argument(
        "--no-frames",
        action="store_true",
        help="publish per-body poses only, no <ns>/mocap_frame (agents then read the "
        "per-body poses; for comparison with the frame design)",
    )
    parser.add_argument(
        "--ready-timeout",
        type=float,
        default=60.0,
        help="wall seconds to wait for every robot's agent before the clock starts (0: don't)",
    )
    add_bus_arguments(parser)


class CommandInbox:
    """Commands received from Zenoh's threads, applied by the sim loop at its next step."""

    def __init__(self, robot_ids: tuple[str, ...], now, watchdog: float) -> None:
        self._lock = threading.Lock()
        self._pending: dict[str, Twist] = {}
        self._robots = set(robot_ids)
        self._now = now
        self._watchdog = watchdog
        self.rejected: Counter[str] = Counter()
        self.reasons: dict[str, str] = {}

    def on_message(self, key: str, msg: Twist) -> None:
        robot = keys.parse(key).ident
        if msg.robot != robot or robot not in self._robots:
            self.reject(key, f"command for {msg.robot!r} on {robot!r}'s key")
            return
        # Checked on arrival, so a bad command can never displace a good one waiting for
        # the next step.
        now = self._now()
        if msg.t < now - self._watchdog:
            self.reject(key, f"stale command stamped {msg.t:.3f} at {now:.3f}")
            return
        if is_foreign(now, msg.t):
            self.reject(key, f"command stamped {msg.t:.3f} in the future of {now:.3f}")
            return
        with self._lock:
            self._pending[robot] = msg

    def on_reject(self, key: str, err: DecodeError) -> None:
        self.reject(key, str(err))

    def reject(self, key: str, reason: str) -> None:
        with self._lock:
            self.rejected[key] += 1
            self.reasons[key] = reason

    def take(self) -> dict[str, Twist]:
        with self._lock:
            pending, self._pending = self._pending, {}
            return pending

    def take_rejections(self) -> dict[str, tuple[int, str]]:
        with self._lock:
            out = {k: (n, self.reasons.get(k, "")) for k, n in self.rejected.items()}
            self.rejected.clear()
            return out


class SimNode:
    """The simulator's event loop around a `World` (see module docstring)."""

    def __init__(
        self, scenario: Scenario, world: World, session, speed: float, frames: bool = True
    ) -> None:
        if not speed > 0:
            raise ValueError(f"--speed must be positive, got {speed}")
        self.scenario = scenario
        self.world = world
        self.session = session
        self.speed = speed
        self.ns = scenario.namespace
        self.dt = 1.0 / scenario.sim.rate
        self.inbox = CommandInbox(world.robot_ids, lambda: self.world.t, world.watchdog)
        self.alive: set[str] = set()
        self._pose_pubs = {
            body: declare_publisher(session, keys.mocap(self.ns, body))
            for body in scenario.body_ids()
        }
        self._frame_pub = declare_publisher(session, keys.mocap_frame(self.ns)) if frames else None
        self._clock_pub = declare_publisher(session, keys.clock(self.ns))
        every = max(1, round(scenario.sim.rate / scenario.sim.clock_rate))
        self.clock_every = every if frames else 1
        """steps from one clock message to the next: the agents follow the frames' stamps
        in between (`protocol.clock.SimClock.follow`); without frames, every step"""
        self._event_pubs = {
            r: declare_publisher(session, keys.event(self.ns, r)) for r in world.robot_ids
        }
        self._node_events = declare_publisher(session, keys.node_event(self.ns, "sim", "sim"))
        self._subs = [
            subscribe(
                session,
                keys.cmd_vel_all(self.ns),
                self.inbox.on_message,
                Twist,
                self.inbox.on_reject,
            ),
            subscribe(session, keys.estop(self.ns), self._on_estop, EStop, self._on_bad_estop),
            watch_liveliness(session, self.ns, self._on_alive, role="agent"),
        ]
        self._token = declare_token(session, self.ns, "sim", "sim")

    def _on_estop(self, key: str, msg: EStop) -> None:
        changed = msg.engaged != self.world.estop
        self.world.estop = msg.engaged
        if changed:
            log.warning(
                "e-stop %s by %s: %s",
                "ENGAGED" if msg.engaged else "released",
                msg.source,
                msg.reason,
            )
            # When the world obeyed it, in sim time: the operator's log and the fault tests
            # measure the stop from here (the transport's delay is the bus's, not ours).
            publish(
                self._node_events,
                Event(
                    self.world.t,
                    "sim",
                    "estop",
                    {"engaged": msg.engaged, "by": msg.source, "stamped": msg.t},
                ),
            )

    def _on_bad_estop(self, key: str, err: DecodeError) -> None:
        self.inbox.reject(key, str(err))

    def _on_alive(self, role: str, ident: str, alive: bool) -> None:
        if alive:
            self.alive.add(ident)
        else:
            self.alive.discard(ident)

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._token.undeclare()

    # -- loop --------------------------------------------------------------------------------

    def publish_world(self, clock: bool = True) -> None:
        """Publish the world at its time: the frame, each body's pose and, if ``clock``,
        the clock message (`run` sends it every `clock_every` steps)."""
        t = self.world.t
        poses = self.world.poses()
        if self._frame_pub is not None:  # first: the agents wait for it
            publish(self._frame_pub, MocapFrame.of(t, poses))
        for pose in poses:
            publish(
                self._pose_pubs[pose.body],
                Pose(t=t, body=pose.body, x=pose.x, y=pose.y, yaw=pose.yaw, tracked=pose.tracked),
            )
        if clock:
            publish(self._clock_pub, Clock(t=t, speed=self.speed))

    def wait_for_agents(self, timeout: float, stop: threading.Event) -> None:
        """Publish poses at t = 0 until every robot's agent is alive, so no sim time passes
        while agents start (they need poses to start)."""
        wanted = set(self.world.robot_ids)
        deadline = time.monotonic() + timeout
        while not stop.is_set() and not wanted <= self.alive and time.monotonic() < deadline:
            self.publish_world()
            stop.wait(0.1)
        missing = sorted(wanted - self.alive)
        if missing and not stop.is_set():
            log.warning("starting without agents for %s", ", ".join(missing))

    def apply_commands(self) -> None:
        now = self.world.t
        for robot, msg in self.inbox.take().items():
            self.world.set_command(robot, msg.vx, msg.vy, msg.w, now)

    def report_collisions(self, collisions) -> None:
        for c in collisions:
            log.error("COLLISION %s <-> %s at t=%.2f (d=%.3f m)", c.a, c.b, c.t, c.distance)
            for me, other in ((c.a, c.b), (c.b, c.a)):
                pub = self._event_pubs.get(me)
                if pub is not None:
                    publish(
                        pub,
                        Event(
                            t=c.t,
                            source="sim",
                            kind="collision",
                            data={"other": other, "distance": c.distance},
                        ),
                    )

    def report_watchdog_stops(self) -> None:
        """Each time the watchdog stops a robot, the event a hardware bridge publishes then
        (`protocol.bridge_shell`): a ``fault`` ``cmd_vel_stale`` on the robot's event key, at
        the sim time [s] of the stop, with the time its last command arrived."""
        for robot, t, last in self.world.watchdog_stops:
            log.warning("stopped %s at t=%.2f: no command since t=%.2f", robot, t, last)
            pub = self._event_pubs.get(robot)
            if pub is not None:
                data = {"what": "cmd_vel_stale", "age_ms": round(1000.0 * (t - last), 1)}
                publish(pub, Event(t, "sim", "fault", data | {"last_command": last}))
        self.world.watchdog_stops.clear()

    def report_rejections(self) -> None:
        for key, (count, reason) in self.inbox.take_rejections().items():
            log.warning("rejected %d message(s) on %s: %s", count, key, reason)
            publish(
                self._node_events,
                Event(
                    t=self.world.t,
                    source="sim",
                    kind="reject",
                    data={"key": key, "count": count, "reason": reason[:200]},
                ),
            )

    def report_timing(self, wall0: float, sim0: float, final: bool = False) -> None:
        """A ``timing`` event: the real-time factor achieved since ``(wall0, sim0)`` (wall
        [s] of `time.monotonic`, sim [s]) against the one asked for; ``final`` for the
        whole run."""
        wall = time.monotonic() - wall0
        rtf = (self.world.t - sim0) / wall if wall > 0 else None
        data = {"speed": self.speed, "rtf": None if rtf is None else round(rtf, 3)}
        if final:
            data["final"] = True
        publish(self._node_events, Event(self.world.t, "sim", "timing", data))

    def run(self, stop: threading.Event, duration: float | None) -> None:
        period = self.dt / self.speed
        start = next_wall = time.monotonic()
        start_t = self.world.t
        last = (start, start_t)
        next_report = 1.0
        behind_warned = False
        steps, clocked = 0, True
        while not stop.is_set():
            if duration is not None and self.world.t >= duration - 1e-9:
                break
            self.apply_commands()
            self.report_collisions(self.world.step(self.dt))
            self.report_watchdog_stops()
            steps += 1
            final_step = duration is not None and self.world.t >= duration - 1e-9
            clocked = final_step or steps % self.clock_every == 0
            self.publish_world(clock=clocked)
            if self.world.t >= next_report:
                next_report += 1.0
                self.report_rejections()
                self.report_timing(*last)
                last = (time.monotonic(), self.world.t)
            next_wall += period
            lag = next_wall - time.monotonic()
            if lag > 0:
                stop.wait(lag)
            elif lag < -0.5:
                if not behind_warned:
                    log.warning(
                        "the simulator cannot keep up with --speed %g; running slower", self.speed
                    )
                    behind_warned = True
                next_wall = time.monotonic()
        if not clocked:  # stopped between two clock messages: the clock ends where the world does
            publish(self._clock_pub, Clock(t=self.world.t, speed=self.speed))
        self.report_rejections()  # what arrived since the last report
        self.report_timing(start, start_t, final=True)


def main(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    world = World.from_scenario(scenario, seed=args.seed)
    stop = stop_on_signals()
    session = session_from_args(args, identity="sim")
    node = None
    try:
        node = SimNode(scenario, world, session, args.speed, frames=not args.no_frames)
        log.info(
            "simulating %s: %d robots, %d people at %g Hz, speed x%g",
            scenario.name,
            len(world.robot_ids),
            len(world.humans),
            scenario.sim.rate,
            args.speed,
        )
        if args.ready_timeout > 0:
            node.wait_for_agents(args.ready_timeout, stop)
        node.run(stop, args.duration)
        st = world.stats
        print(
            f"sim stopped at t={world.t:.2f} s: {st.collisions} collisions, least distance "
            f"robot-robot {st.min_robot_robot:.3f} m, robot-human {st.min_robot_human:.3f} m",
            flush=True,
        )
    finally:
        if node is not None:
            node.close()
        session.close()
    return 0
