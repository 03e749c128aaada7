"""From bus messages to the core's `Observation`, and from its `TickOutput` back to bus
messages (pure): the agent node and the lockstep runner share both directions, so the
distributed and the in-process runs feed the cores identically.

Staleness rules, all by the one freshness rule of `protocol.clock.is_fresh` (at most the
bound old, at most `protocol.clock.CLOCK_SKEW` ahead of the agent's clock): the robot's own
pose counts only if tracked and fresh within ``STALE_POSE`` [s] (else the core stops the
robot, and the observation says why); another body's pose not fresh within ``STALE_OTHER``
[s], or untracked, is its last known position with zero velocity; in priority mode a
neighbour's state not fresh within ``replan.neighbour_timeout``, or of a robot whose
liveliness token vanished, is ignored (it is then an uncooperative obstacle, seen through
mocap only); teleop not fresh within ``hil.teleop_timeout`` or with the deadman released is
no input.
"""

from __future__ import annotations

from dataclasses import dataclass

from agents.core import TickOutput
from agents.observation import Observation, Other
from agents.perception import BodyTracker
from protocol import keys
from protocol.clock import CLOCK_SKEW, is_fresh
from protocol.messages import Event, Message, MocapFrame, Plan, Pose, RobotState, Teleop, Twist
from protocol.scenario import Scenario

__all__ = [
    "HUMAN_RADIUS",
    "STALE_OTHER",
    "STALE_POSE",
    "BodyKinds",
    "MocapIntake",
    "ObservationBuilder",
    "tick_messages",
]

STALE_POSE = 0.3
"""[s] the robot stops when its own pose is older than this."""
STALE_OTHER = 1.0
"""[s] another body's pose older than this is its last known position (kept as an obstacle)."""
HUMAN_RADIUS = 0.25
"""[m] radius assumed for tracked bodies the scenario does not know (a person with a marker)."""


@dataclass(frozen=True)
class BodyKinds:
    """What a scenario says of the bodies mocap tracks: disc radii [m] by id (a body it does
    not know: `HUMAN_RADIUS`), and which are people (those it names as people, and any body
    that is not one of its robots)."""

    radius: dict[str, float]
    humans: frozenset[str]
    robots: frozenset[str]

    @classmethod
    def of(cls, scenario: Scenario) -> BodyKinds:
        radius = {r.id: r.params.radius for r in scenario.robots}
        return cls(
            radius | {h.id: h.radius for h in scenario.humans},
            frozenset(h.id for h in scenario.humans),
            frozenset(r.id for r in scenario.robots),
        )


class MocapIntake:
    """The mocap side of an observation: a `BodyTracker` fed pose by pose or frame by frame.

    Builders that receive the same stream may share one: the lockstep runner's agents all
    take every frame at the same instants, so one intake tracks every body for all of them
    (one tracker update per frame instead of one per agent) and each observes what its own
    would have given it. The bodies as `Other` are built once per tracker state and clock
    time for all of them (`bodies`)."""

    def __init__(self) -> None:
        self.tracker = BodyTracker()
        self._revision = 0
        """counts the tracker's updates (the cache of `bodies` holds for one)"""
        self._cached: tuple[int, float, BodyKinds | None, tuple] = (-1, 0.0, None, ())
        self._earliest_anchor = -float("inf")
        """[s] the earliest velocity baseline of the bodies tracked in the last frame taken"""
        self._last_frame: MocapFrame | None = None
        self._pending: MocapFrame | None = None
        """the newest frame not taken yet, taken when an observation is built"""

    def on_pose(self, pose: Pose) -> None:
        self._revision += 1
        self.tracker.update(pose.body, pose.t, pose.x, pose.y, pose.yaw, pose.tracked)

    def on_frame(self, frame: MocapFrame) -> None:
        """Every body of one mocap frame, as `on_pose` of each would, with less work (100
        frames a second, 10 ticks): the tracker takes at once the frames that move a
        velocity baseline (the earliest one is due) or change who is tracked (with the
        frame before it: the last known position of a body being lost), and of the frames
        between only the newest, when an observation is built. What it estimates is the
        same as from every frame."""
        last, self._last_frame = self._last_frame, frame
        changed = last is None or frame.bodies != last.bodies or frame.tracked != last.tracked
        if changed and self._pending is not None:
            self._take_frame(self._pending)
        if changed or not 0.0 <= frame.t - self._earliest_anchor < self.tracker.baseline:
            self._take_frame(frame)
        elif self._pending is None or frame.t >= self._pending.t:
            self._pending = frame

    def _take_frame(self, frame: MocapFrame) -> None:
        self._revision += 1
        self._pending = None
        self._earliest_anchor = self.tracker.update_frame(
            frame.bodies, frame.t, frame.x, frame.y, frame.yaw, frame.tracked
        )

    def columns(self) -> tuple[list, ...]:
        """Every body's estimate up to the newest frame (`BodyTracker.columns`)."""
        if self._pending is not None:
            self._take_frame(self._pending)
        return self.tracker.columns()

    def bodies(self, now: float, kinds: BodyKinds) -> tuple[list, list, tuple[Other, ...]]:
        """Every body with a pose at clock time ``now`` [s]: the columns of `columns` and one
        `Other` per body in the same order (its last known position with zero velocity when
        its pose is untracked or not fresh within ``STALE_OTHER``). Built once for every
        builder that asks at the same time and tracker state (the lockstep runner's 50
        agents took 5 % of its time building the same objects)."""
        if self._pending is not None:
            self._take_frame(self._pending)
        revision, t, cached_kinds, out = self._cached
        if revision == self._revision and t == now and kinds == cached_kinds:
            return out
        cols = self.tracker.columns()
        ids, ts, xs, ys, _, vxs, vys, trackeds = cols
        others = []
        for i, body in enumerate(ids):
            fresh = trackeds[i] and is_fresh(now, ts[i], STALE_OTHER)
            others.append(
                Other(
                    body,
                    xs[i],
                    ys[i],
                    vxs[i] if fresh else 0.0,
                    vys[i] if fresh else 0.0,
                    kinds.radius.get(body, HUMAN_RADIUS),
                    body in kinds.humans or body not in kinds.robots,
                    fresh,
                )
            )
        out = (ids, cols, tuple(others))
        self._cached = (self._revision, now, kinds, out)
        return out


class ObservationBuilder:
    """Keeps the latest inputs of one agent and builds its observation at a given time;
    ``mocap``: an intake shared with other builders fed the same stream (default: its own)."""

    def __init__(self, scenario: Scenario, robot_id: str, mocap: MocapIntake | None = None) -> None:
        self.scenario = scenario
        self.id = robot_id
        self.priority_mode = scenario.coordination == "priority"
        self.kinds = BodyKinds.of(scenario)
        self.mocap = MocapIntake() if mocap is None else mocap
        self.states: dict[str, RobotState] = {}
        self.teleop: Teleop | None = None
        self.estop = False
        self.lost: set[str] = set()

    @property
    def tracker(self) -> BodyTracker:
        return self.mocap.tracker

    def on_pose(self, pose: Pose) -> None:
        self.mocap.on_pose(pose)

    def on_frame(self, frame: MocapFrame) -> None:
        self.mocap.on_frame(frame)

    def on_state(self, state: RobotState) -> None:
        if state.robot != self.id:
            self.states[state.robot] = state

    def on_teleop(self, teleop: Teleop) -> None:
        self.teleop = teleop

    def on_alive(self, robot_id: str, alive: bool) -> None:
        if alive:
            self.lost.discard(robot_id)
        elif robot_id != self.id:
            self.lost.add(robot_id)

    def build(self, now: float) -> Observation:
        """The observation at clock time ``now`` [s]."""
        ids, (_, ts, xs, ys, yaws, _, _, trackeds), bodies = self.mocap.bodies(now, self.kinds)
        own = ids.index(self.id) if self.id in ids else None
        pose = None
        problem = ""
        if own is None:
            problem = "no pose yet"
        elif not trackeds[own]:
            problem = "untracked"
        elif is_fresh(now, ts[own], STALE_POSE):
            pose = (xs[own], ys[own], yaws[own])
        elif ts[own] > now:
            problem = f"stamped {ts[own] - now:.3f} s ahead (clock skew over {CLOCK_SKEW} s)"
        else:
            problem = f"{now - ts[own]:.3f} s old"
        others = bodies if own is None else bodies[:own] + bodies[own + 1 :]
        neighbours = {}
        if self.priority_mode:
            timeout = self.scenario.replan.neighbour_timeout
            for rid, st in self.states.items():
                if is_fresh(now, st.t, timeout) and rid not in self.lost:
                    neighbours[rid] = st
        teleop = None
        tele = self.teleop
        if (
            tele is not None
            and tele.deadman
            and is_fresh(now, tele.t, self.scenario.hil.teleop_timeout)
        ):
            teleop = (tele.vx, tele.vy, tele.w)
        return Observation(now, pose, others, neighbours, teleop, self.estop, pose_problem=problem)


def tick_messages(
    scenario: Scenario,
    robot_id: str,
    priority: int,
    now: float,
    seq: int,
    out: TickOutput,
    pose: tuple[float, float, float] | None,
    plan: dict | None,
) -> list[tuple[str, Message]]:
    """The messages one tick publishes, with their keys: the command, the state (when the
    pose is known), the plan (``plan`` given when it changed) and the events."""
    ns = scenario.namespace
    msgs: list[tuple[str, Message]] = [
        (keys.cmd_vel(ns, robot_id), Twist(now, seq, robot_id, out.vx, out.vy, out.w, out.source))
    ]
    if pose is not None:
        state = RobotState(
            now,
            seq,
            robot_id,
            pose[0],
            pose[1],
            pose[2],
            out.region,
            out.mode,
            priority,
            out.trajectory[:64],
            out.route,
        )
        msgs.append((keys.state(ns, robot_id), state))
    if plan is not None:
        msgs.append(
            (
                keys.plan(ns, robot_id),
                Plan(
                    now,
                    robot_id,
                    plan["prefix"],
                    plan["suffix"],
                    plan["action"],
                    plan["buchi"],
                    plan["replans"],
                    plan["cost"],
                ),
            )
        )
    event_key = keys.event(ns, robot_id)
    msgs.extend((event_key, Event(now, robot_id, e.kind, e.data)) for e in out.events)
    return msgs
