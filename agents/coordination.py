"""Online re-planning on conflicts (thesis chapter 5), one robot's side: who waits for whom,
when localTrajectory (Algorithm 2) runs, how its path is tracked, and deadlock resolution.

Pure: driven by `agents.core.AgentCore` once per tick with the observation and the
robot's executive; it decides a command or leaves the tick to the navigation MPC.

* A **conflict** is another body within the sensing radius R (`agents.replan.conflict`);
  each onset is counted and published (thesis 6: "conflicts are detected 4 times").
* **Priority mode** (5.1): on an onset, a robot with a higher-priority robot in range waits
  (at most ``replan.wait_timeout``) for that robot's broadcast, then runs localTrajectory
  with the neighbours' committed trajectories (timed points) as obstacles, people and
  robots whose broadcasts stopped as bodies seen by mocap; the highest-priority robot in
  range moves freely (its safety filter still on). Lower-priority robots give way to it and
  are no obstacles of its local plan, nor is a robot of any priority whose broadcast says
  it yields into a refuge off our route (`Coordination.yields_to_us`). The path is tracked
  point to point (the thesis uses a
  PID; here the next point of the path is reached by feed-forward plus full correction) and
  broadcast as the committed trajectory.
* **Communication-free mode** (5.2): a robot runs localTrajectory on an onset with every
  body in range as an obstacle (mocap only), and tracks the path's points with the local
  MPC (Eq. 5.1: obstacle and trap-state terms). With ``replan.right_of_way`` (the default)
  the robot that no body in range has the right of way over (`who_yields`, from what it
  senses and the scenario's priorities: no message) keeps its course instead; without it
  every robot re-plans, 5.2 as written.
* **Crossing traffic** (both modes): a robot that would drive into the way of a body moving
  across it (a robot of higher priority or a person in priority mode; any body it gives way
  to communication-free), where standing still keeps the clearance, holds in place and
  drives on once driving on is clear (`agents.replan.crossing`) instead of a local path out
  and back: at an intersection a sidestep costs the way out and back and often lands in the
  crossing body's way.
* **Driving on** (communication-free, ``replan.drive_on``): a conflict with robots only
  whose pass keeps the clearance, driving on at full speed toward where the plan goes with
  every robot in range predicted at its velocity, needs no local path: the robot drives on
  and judges again at every tick while the conflict lasts (`_drives_on`). Without it
  every onset runs localTrajectory, 5.2 as written.
* After a path the task is re-planned from where it ended (the executive's belief followed
  the regions actually entered). No path within ``N_max`` samples: stop, wait
  ``replan.retry_interval``, retry; never a step that makes the task unsatisfiable.
* **Deadlocks**: no progress along the plan for ``replan.deadlock_time`` while in conflict;
  the robot that yields (lower priority; a tie is broken by id; people never yield) backs
  off along a checked path, the other holds its course. Each robot judges who yields from
  its own poses, and two of them can disagree (`Coordination._disagreed`). In priority mode
  a robot that held for the other gives way itself when the other's broadcast goes on
  saying it keeps its course (`AGREE_TIME`). Communication-free, a robot that kept its
  course and has stood, with the other standing in its way, for `AGREE_TIME` decides
  again from those still poses, which both see alike.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from agents.control import Body, BodyTwist, LocalMpc, SafetyFilter
from agents.control.kinematics import world_to_body_command
from agents.control.static_obstacles import static_bodies
from agents.observation import Observation, Other
from agents.planning.errors import UnsatisfiableError
from agents.replan import (
    ConflictMonitor,
    DeadlockDetector,
    LocalPath,
    LocalTrajectory,
    backoff_target,
    body_obstacle,
)
from agents.replan.crossing import CrossingBody, crossing_verdict
from agents.replan.occupancy import STAND_SPEED, Occupancy
from agents.replan.refuge import REFUGE_DEPTH, REFUGE_TOWARD, refuge_route, who_yields
from protocol.messages import RobotState
from protocol.scenario import Scenario
from protocol.sensing import within_reach

if TYPE_CHECKING:
    from agents.executive import Executive

__all__ = [
    "AHEAD_ANGLE",
    "CONFLICT_GAP",
    "CROSSING_HORIZON",
    "EVADE_MARGIN",
    "EVADE_SPEED",
    "GIVE_WAY_TIME",
    "HOLD_MODES",
    "LOCAL_EXITS",
    "LOOKAHEAD",
    "MIN_EVASION",
    "OUTRUN_MARGIN",
    "REFUGE_DEPTH",
    "REFUGE_HOLD",
    "REFUGE_STUCK",
    "REFUGE_TIMEOUT",
    "REFUGE_TOWARD",
    "REFUGE_UNSEEN",
    "RETREAT_FRACTION",
    "RETREAT_TRIES",
    "RIGHT_OF_WAY_ANGLE",
    "SIDESTEP_ANGLES",
    "STALL_LIMIT",
    "STILL_DISTANCE",
    "WAY_AHEAD",
    "Coordination",
    "Decision",
    "latency",
]

_ZERO = BodyTwist(0.0, 0.0, 0.0)

CONFLICT_GAP = 8.0
"""[s] conflicts closer in time than this are one episode for deadlock detection."""
REFUGE_HOLD = 1.0
"""[s] the blocker must be out of reach (or past) this long before the robot leaves its
refuge."""
REFUGE_STUCK = 3.0
"""[s] a blocker that stands still this long while the robot waits in its refuge is not
coming through: the robot stops yielding (and plans around it where it stands)."""
REFUGE_UNSEEN = 1.5
"""[s] a blocker out of reach of the refuge for this long is not coming through (less than
`STALL_LIMIT`: nothing in reach is no reason to wait long)."""
REFUGE_TIMEOUT = 20.0
"""[s] the longest a robot waits in its refuge for the blocker to pass."""
STALL_LIMIT = 2.0
"""[s] the longest the robot stays held (waiting, retrying, yielding) with no body in
reach; then it drops whatever held it and navigates (issue 14: no robot waits when it
could safely move)."""
LOOKAHEAD = 2
"""plan steps (the current one and the next) whose regions are watched for standing bodies
(`agents.replan.occupancy`)."""
HOLD_MODES = frozenset({"wait", "replan", "yield"})
"""the coordination's modes that hold the robot back"""
RETREAT_FRACTION = 0.5
"""a local path that ends farther from where the plan goes than the robot is now, by more
than this fraction of the sensing radius, is a retreat (a sidestep around a body is not): if
every tree found is one, there is no way past and the encounter is a standoff, decided at
once (who yields)."""
AHEAD_ANGLE = math.radians(60.0)
"""[rad] a body within this angle of the way the plan goes is ahead"""
RIGHT_OF_WAY_ANGLE = math.radians(45.0)
"""[rad] a robot that gives way to us within this angle of our way is still assumed to come
at us (`AgentCore.bodies_in_range`): it may have nowhere to go. Measured on the encounter
suite's priority variants (goal entries in 120 s, lockstep): 30-45 deg keep the corridor
swap at 8 and the crossing at 19; 60 deg gives the crossing 15, 15 deg the corridor 6, and
no exception (every angle beside the way) pushes the corridor swap's yielding robot back
down the corridor, 7."""
SIDESTEP_ANGLES = (math.radians(45.0), math.radians(30.0), math.radians(60.0))
"""[rad] to the right of the way ahead, tried in turn for the right-hand sidestep"""
WAY_AHEAD = 3
"""cells along a moving body's velocity that count as its way ahead (no refuge there)"""
EVADE_MARGIN = 0.15
"""[m] beyond the safe distance from a walking person's line that an evasion aims for, and
from a robot beside its step"""
OUTRUN_MARGIN = 0.05
"""[m] beyond the safe distance from a robot beside an evasion's step, while the person is
one the robot cannot outrun: the safety filter then lets it close on other robots down to
the safe distance (`SafetyFilter.outrun`), so a robot 0.7 m beside the way out no longer
sends the evasion across the walk, twice as far, where the person catches it"""
MIN_EVASION = 0.25
"""[m] the shortest evasion step"""
EVADE_SPEED = 0.1
"""[m/s] a person walking at least this fast toward the robot is evaded across its walk"""
RETREAT_TRIES = 3
"""local trees grown before a retreat counts as no way past"""
LOCAL_EXITS = 4
"""ways out of the sensing ball a local tree collects before the one nearest where the plan
goes is taken (Algorithm 2 takes the first; the first is mostly backwards with a body close
ahead)"""
GIVE_WAY_TIME = 10.0
"""[s] after a standoff decided in our favour, the other body gives way: its onsets do not
make us re-plan around it for this long (we keep our course, the safety filter keeps the
distance)."""
AGREE_TIME = 1.0
"""[s] after a standoff decided in our favour, how long the other robot's broadcast may go
on saying it keeps its course (``navigate``, priority mode), or the two of us stand still
nose to nose (communication-free), before we take it that it decided the other way
(`_disagreed`): priority mode, we give way ourselves; communication-free, we decide again
from the still poses."""
STILL_DISTANCE = 0.03
"""[m] a robot that has moved less than this since it stopped stands (`Coordination._disagreed`)"""
LEAVING_SPEED = 0.05
"""[m/s] a body moving away from us faster than this is going on its way (`_leaving`)"""
CROSSING_HORIZON = 3.0
"""[s] how far ahead a body crossing our way is predicted (`crossing_verdict`)"""


@dataclass(frozen=True, slots=True)
class Decision:
    """The coordination's say in a tick: ``command`` None leaves it to the navigation MPC
    (toward ``goal`` when given, else the plan's step); otherwise the body twist [m/s,
    rad/s] (before the safety filter), the mode, and the committed trajectory to broadcast."""

    command: BodyTwist | None
    mode: str
    trajectory: tuple[tuple[float, float, float], ...] = ()
    goal: str | None = None
    """with ``command`` None: navigate to this region instead of the plan's (a detour)."""
    reason: str = ""
    """why the robot is held (``wait``, ``replan``, ``yield``), for its mode event"""


_NAVIGATE = Decision(None, "navigate")


class Coordination:
    """Conflict handling of one robot (see the module docstring)."""

    def __init__(
        self,
        scenario: Scenario,
        robot_id: str,
        executive: Executive,
        emit: Callable[..., None],
        timer: Callable[[], float] | None,
        shield: SafetyFilter | None = None,
    ) -> None:
        self.scenario = scenario
        self.shield = shield
        """the robot's safety filter, which the evasions count on (`_step_clear`, `_escapes`)"""
        self._bodies: list[Body] = []
        self.id = robot_id
        self.spec = scenario.robot(robot_id)
        self.params = self.spec.params
        self.ex = executive
        self.planner = executive.planner
        self.ws = scenario.workspace
        self.emit = emit
        self.timer = timer
        self.priority_mode = scenario.coordination == "priority"
        self.dt = 1.0 / scenario.control.rate
        rp = scenario.replan
        self.rp = rp
        self.conflicts = ConflictMonitor(
            self.params.sensing_radius, rp.conflict_hysteresis, rp.sensing
        )
        # A region is seen when a person standing at its centre would be sensed.
        self.occupancy = Occupancy(self.ws, self.params.sensing_radius + 0.25)
        self.deadlock = DeadlockDetector(rp.deadlock_time, rp.progress_distance)
        tracker = "navigation" if self.priority_mode else "local_mpc"
        self.local = LocalTrajectory.from_scenario(
            scenario, robot_id, self.planner, tracker=tracker
        )
        self.local_mpc = (
            None
            if self.priority_mode
            else LocalMpc(self.params, scenario.control, scenario.local_mpc, bounds=self.ws.bounds)
        )
        index = [r.id for r in scenario.robots].index(robot_id)
        self.rng = np.random.default_rng([scenario.sim.seed, index])
        self.priorities = {r.id: r.priority for r in scenario.robots}
        self.path: LocalPath | None = None
        self.last_path: LocalPath | None = None
        self._path_kind = ""
        self._retry_at: float | None = None
        self._waiting_since: float | None = None
        self._pending = False
        self._last_conflict = -math.inf
        self._refuge: list[str] = []
        self._refuge_blocker = ""
        self._clear_since: float | None = None
        self._deadlocks_with: dict[str, int] = {}
        self._deadlock_pending = False
        self._yield_from = (0.0, 0.0, 1.0, 0.0, 0.0)
        self._blocker_still: tuple[float, float, float] | None = None
        self._aside: set[str] = set()
        """people standing in held regions, or judged in wanted ones: no conflict
        (`_stands_aside`)"""
        self._blocker_seen = 0.0
        """[s] when the blocker of the current yield was last sensed"""
        self._gives_way: dict[str, float] = {}
        """body -> until when [s] it gives way to us (a standoff decided for us)"""
        self._held_for: dict[str, float] = {}
        """robot -> when [s] we decided it gives way to us (`_disagreed`)"""
        self._still = (0.0, math.inf, math.inf)
        """(since [s], x, y [m]): where the robot has stood, within `STILL_DISTANCE`, since
        when (`_disagreed`, communication-free)"""
        self._held_alone_since: float | None = None
        self._around_revision = -1
        self._crossing_hold = False

    # -- the tick ----------------------------------------------------------------------------

    @property
    def following(self) -> bool:
        """Whether a local path (or a back-off) is being tracked: region entries along it
        are expected, not deviations."""
        return self.path is not None

    def sensed(self, obs: Observation) -> list[Other]:
        """The other bodies the robot senses (the scenario's sensing rule)."""
        x, y = obs.pose[0], obs.pose[1]
        reach, rule = self.params.sensing_radius, self.rp.sensing
        return [o for o in obs.others if within_reach(x, y, o.x, o.y, o.radius, reach, rule)]

    def step(self, obs: Observation, bodies: list[Body]) -> Decision:
        """One tick: conflict bookkeeping, regions held by standing bodies, then a decision.
        ``bodies`` are the bodies in range as the safety filter and the local MPC take them.
        A decision that holds the robot back (`HOLD_MODES`) while it senses nobody is
        dropped after `STALL_LIMIT` s: nothing in reach can be a reason to wait."""
        self._bodies = bodies
        sensed = self.sensed(obs)
        self._occupancy(obs, sensed)
        decision = self._decide(obs, bodies)
        if not self._holds_still(decision, obs) or sensed:
            self._held_alone_since = None
            return decision
        if self._held_alone_since is None:
            self._held_alone_since = obs.t
        if obs.t - self._held_alone_since < STALL_LIMIT:
            return decision
        self._held_alone_since = None
        self.abandon()
        self._retry_at = None
        self._waiting_since = None
        self._pending = False
        self._finish_path(obs)
        self.emit("replan", reason="nothing in reach", **latency(self.ex.last_replan_ms))
        return _NAVIGATE

    def _holds_still(self, decision: Decision, obs: Observation) -> bool:
        """Whether ``decision`` keeps the robot where it is on purpose: waiting, retrying,
        or holding in its refuge (driving into it is not holding)."""
        if decision.mode not in HOLD_MODES:
            return False
        if decision.mode == "yield" and self._refuge:
            return self.ws.region_at(obs.pose[0], obs.pose[1]) == self._refuge[-1]
        return True

    def _occupancy(self, obs: Observation, sensed: list[Other]) -> None:
        """Serve the task around the plan's next regions that a standing body holds, and
        back through them once they are seen free again (`agents.replan.occupancy`,
        `RobotPlanner.plan_around`): re-plan when that changed anything."""
        pose = obs.pose
        wanted = self.ex.upcoming(LOOKAHEAD)
        up = self.occupancy.update(obs.t, (pose[0], pose[1]), sensed, wanted)
        ex = self.ex
        if not up.changed:
            if ex.goal in ex.avoid and ex.revision != self._around_revision:
                # The plan made around a held region leads into it now: around it again
                # (the next other goal), while it stays held.
                self._around_revision = ex.revision
                ex.replan()
                self._around_revision = ex.revision
            return
        ex.avoid = frozenset(self.occupancy.blocked)
        try:
            self.ex.replan()
        except UnsatisfiableError as exc:  # never expected: avoiding only postpones
            self.emit("replan_failed", status="unsatisfiable", reason=str(exc)[:200])
            return
        for region, holder in zip(up.block, up.holders, strict=True):
            self.emit("task", held=region, by=holder, action="around")
        for region in up.unblock:
            self.emit("task", freed=region)
        self.emit("replan", reason="occupancy", **latency(self.ex.last_replan_ms))

    def _decide(self, obs: Observation, bodies: list[Body]) -> Decision:
        pose = obs.pose
        t = obs.t
        if math.hypot(pose[0] - self._still[1], pose[1] - self._still[2]) > STILL_DISTANCE:
            self._still = (t, pose[0], pose[1])
        up = self.conflicts.update(t, (pose[0], pose[1]), obs.others)
        for body in up.onsets:
            self.emit("conflict", other=body, count=up.count)
            # escalation counts one encounter only: a deadlock detected just after the last
            # one ended (the detector's window spans it) is not this encounter's
            self._deadlocks_with.pop(body, None)
        for body in up.ended:
            self.emit("conflict_end", other=body)
            self._deadlocks_with.pop(body, None)  # escalation counts one encounter only
        others = {o.id: o for o in obs.others}
        # A body standing in a region the plan already goes around (held, `_occupancy`) is
        # no conflict: the plan keeps out of its region, the safety filter keeps the
        # distance, and re-planning around it at every pass would only make the robot dance.
        aside = {i for i, o in others.items() if self._stands_aside(o)}
        active = [others[i] for i in sorted(up.active) if i in others and i not in aside]
        stirred = (self._aside - aside) & up.active  # no longer aside: a conflict from now
        self._aside = aside
        self._gives_way = {b: until for b, until in self._gives_way.items() if until > t}
        if any(b not in self._gives_way and b not in aside for b in (*up.onsets, *stirred)):
            self._pending = True  # a new body in range: localTrajectory (5.1, 5.2)

        if active:
            self._last_conflict = t
        balker = self._disagreed(obs, active, t)
        if balker is not None:
            why = "it kept its course" if self.priority_mode else "it stood in our way"
            decision = self._on_deadlock(obs, [balker], t, retake=not self.priority_mode, why=why)
            if decision is not None:
                return decision
        if self._refuge:
            if not self._evasions(obs, active):
                return self._yield(obs, active, t)
            # A person walks at us while we give way: out of the person's way first (people
            # do not stop for robots; holding on to the refuge route, the robot fled along
            # the walk ahead of a faster person and was caught: the crowd, 3 of 20 seeds).
            self._refuge = []
            self._pending = True
            self._finish_path(obs)
            self.emit("replan", reason="a person walks at us", **latency(self.ex.last_replan_ms))
        # Progress is getting closer to acceptance (`Executive.progress`: re-plans and
        # back-and-forth are not progress) or to the current step's region centre;
        # a conflict that comes and goes within CONFLICT_GAP counts as one.
        contested = t - self._last_conflict <= CONFLICT_GAP and not self.ex.holding
        gx, gy = self.ws.center(self.ex.goal)
        dl = self.deadlock.update(
            t, self.ex.progress, math.hypot(gx - pose[0], gy - pose[1]), contested
        )
        if dl.onset:
            self._deadlock_pending = True
        elif not dl.deadlocked:
            self._deadlock_pending = False
        near = active or self._nearby(obs)
        if self._deadlock_pending and near:  # resolved with the blocker in view
            self._deadlock_pending = False
            decision = self._on_deadlock(obs, near, t)
            if decision is not None:
                return decision
        if self.path is not None:
            if self._pending and self._path_kind == "local":
                self.path = None  # re-plan around the newcomer
            elif t >= self.path.t0 + self.path.duration - 1e-9:
                self._finish_path(obs)
                if self._evasions(obs, active):
                    self._pending = True  # still walking at us: out of its way again
            elif self._in_a_walk(obs, active, self.path):
                # The path ends in the walk of a person coming at us (it turned, or came
                # faster than predicted): a robot tracking it flees along the walk and is
                # caught (the crowd). Out of the person's way instead.
                self.path = None
                self._pending = True
            else:
                return self._track(obs, bodies)
        if not active:
            self._pending = False
            self._crossing_hold = False
            self._waiting_since = None
            self._retry_at = None
            return _NAVIGATE
        if not self._pending and self._evasions(obs, active):
            self._pending = True  # a person walks at us: out of its way, not on as planned
        if self._retry_at is not None:
            if t < self._retry_at:
                # No checked path yet; standing still in the walk of a person who does not
                # stop for robots is the worst choice: step across it (safety over task,
                # the safety filter still keeps walls and bodies).
                return self._evade(obs, active) or Decision(
                    _ZERO, "replan", reason="no local path yet"
                )
            self._retry_at = None
            self._pending = True
        if not self._pending:
            return _NAVIGATE
        return self._replan(obs, active, bodies)

    def _stands_aside(self, o: Other) -> bool:
        """Whether ``o``, a person, stands (`STAND_SPEED`) in a region held (`Occupancy`), or
        in one the plan needs next while the occupancy judges whether they hold it (standing
        there for `STAND_TIME`). A local path around a person standing in our goal, at first
        sight, only backed the robot off, to come back and find the goal held (the walker,
        distributed). The safety filter keeps the distance meanwhile, and a person who walks
        on is a conflict from then (``stirred``). Robots are not set aside: a robot's
        broadcast is waited for (5.1) wherever it is."""
        if not o.is_human or (o.tracked and math.hypot(o.vx, o.vy) > STAND_SPEED):
            return False
        region = self.ws.region_at(o.x, o.y)
        return region is not None and (
            region in self.occupancy.blocked or self.occupancy.judging.get(o.id) == region
        )

    def way(self, x: float, y: float) -> float:
        """[rad] the heading (world frame) from ``(x, y)`` [m] to where the plan goes: the
        centre of its step `LOOKAHEAD` ahead."""
        gx, gy = self.ws.center(self.ex.upcoming(LOOKAHEAD + 1)[-1])
        return math.atan2(gy - y, gx - x)

    def ahead(self, x: float, y: float, ox: float, oy: float, angle: float = AHEAD_ANGLE) -> bool:
        """Whether a body at ``(ox, oy)`` is ahead of us at ``(x, y)`` (world, m): within
        ``angle`` [rad] of the way the plan goes (`way`)."""
        return abs(_angle(math.atan2(oy - y, ox - x) - self.way(x, y))) <= angle

    def gives_way(self, other: str, neighbours: Mapping[str, RobotState]) -> bool:
        """Whether robot ``other`` gives way to us (priority mode, 5.1): a lower-priority
        robot whose broadcast is fresh in ``neighbours``, so its agent is alive, yields and
        keeps its own safety filter (`agents.control.safety_filter`: its row assumes that we
        come at it, ours need not assume that it comes at us)."""
        if not self.priority_mode or other not in neighbours:
            return False
        theirs = self.priorities.get(other)
        return theirs is not None and theirs > self.spec.priority

    def yields_to_us(self, other: str, neighbours: Mapping[str, RobotState]) -> bool:
        """Whether robot ``other`` is giving way (priority mode): its fresh broadcast says
        it yields, into a refuge off our route (`route`). Its conflict then needs no local
        path of ours, whatever its priority: a local path around a robot driving into a
        side bay took the corridor swap's robot 3.5 s for a cell, and the one in the bay,
        out of sight of the corridor, gave up waiting before it came past."""
        state = neighbours.get(other) if self.priority_mode else None
        return (
            state is not None
            and state.mode == "yield"
            and bool(state.route)
            and state.route[-1] not in self.route()
        )

    # -- decisions ---------------------------------------------------------------------------

    def _obstacles(self, obs: Observation, active: list[Other]) -> list | None:
        """The obstacles of localTrajectory, or None while waiting for a broadcast."""
        mine = self.spec.priority
        if not self.priority_mode:
            return [body_obstacle(o, self.params, self.scenario.safety, self.rp) for o in active]
        higher = [o for o in active if o.id in self.priorities and self.priorities[o.id] < mine]
        missing = [o.id for o in higher if o.id not in obs.neighbours]
        if missing:
            if self._waiting_since is None:
                self._waiting_since = obs.t
            if obs.t - self._waiting_since < self.rp.wait_timeout:
                return None  # wait for the higher-priority robots' broadcasts (5.1)
        self._waiting_since = None
        out = []
        for o in active:
            if self.gives_way(o.id, obs.neighbours):
                continue  # a cooperating lower-priority robot gives way to us
            state = obs.neighbours.get(o.id)
            trajectory = (
                state.trajectory
                if (state is not None and o.id in self.priorities and self.priorities[o.id] < mine)
                else ()
            )
            out.append(
                body_obstacle(o, self.params, self.scenario.safety, self.rp, trajectory=trajectory)
            )
        return out

    def _replan(self, obs: Observation, active: list[Other], bodies: list[Body]) -> Decision:
        mine = self.spec.priority
        if self.priority_mode and not any(
            o.is_human
            or o.id not in self.priorities
            or (self.priorities[o.id] < mine and not self.yields_to_us(o.id, obs.neighbours))
            or o.id not in obs.neighbours  # uncooperative: an obstacle for everyone
            for o in active
        ):
            self._pending = False
            # the highest-priority robot in range moves freely (5.1), unless the robot ahead
            # is cornered (a dead end of a corridor) and it has the way out: it gives way
            return self._standoff(obs, active) or _NAVIGATE
        if (
            not self.priority_mode
            and self.rp.right_of_way
            and not any(self._yields_to(obs, o) for o in active)
        ):
            # Communication-free, no body in range has the right of way over us: keep our
            # course (the safety filter on) rather than every robot re-planning around every
            # other at once (a four-way crossing: all four wandered off for 10 s, then
            # deadlocked in turn), unless the robot ahead is cornered (`_standoff`).
            self._pending = False
            decision = self._standoff(obs, active)
            if decision is not None or self._refuge:
                return decision or _NAVIGATE
            x, y, _ = obs.pose
            for o in active:  # each gives way to us, as we judge: watch that it agrees
                if not o.is_human and o.id in self.priorities and self.ahead(x, y, o.x, o.y):
                    self._held_for.setdefault(o.id, obs.t)
            return _NAVIGATE
        obstacles = self._obstacles(obs, active)
        if obstacles is None:
            return Decision(_ZERO, "wait", reason="a higher-priority broadcast")
        verdict = self._crossing(obs, active)
        if verdict == "hold":
            self._crossing_hold = True  # judged again at the next tick
            return Decision(_ZERO, "wait", reason="crossing traffic")
        was_holding, self._crossing_hold = self._crossing_hold, False
        if verdict == "go" and self._drives_on(active):
            # Driving on keeps the clearance to every robot in range as they move: no local
            # path out and back. Judged again at the next tick while the conflict lasts: a
            # hold or a local path once driving on is not clear.
            return _NAVIGATE
        self._pending = False
        if verdict == "go" and was_holding:
            return _NAVIGATE
        timer = self.timer or _no_timer
        t0 = timer()
        res = self._sidestep(obs, active, obstacles)
        # localTrajectory's tree ends wherever it first leaves the sensing ball; a path that
        # leaves backwards says little about whether a way past exists, so a retreat is
        # confirmed by `RETREAT_TRIES` trees before the encounter counts as a standoff. Its
        # goal bias pulls toward where the plan goes (`LOOKAHEAD` steps on), not toward the
        # current step's region, which the other body may stand in.
        ahead = self.ws.center(self.ex.upcoming(LOOKAHEAD + 1)[-1])
        for _ in range(0 if res is not None else RETREAT_TRIES):
            res = self.local.solve(
                obs.pose, self.ex.belief, obstacles, rng=self.rng, t=obs.t, goal=ahead,
                exits=LOCAL_EXITS,
            )  # fmt: skip
            if not res.ok or not (
                self._retreats(obs, res.path) or self._in_a_walk(obs, active, res.path)
            ):
                break
        if res is not None and res.ok and self._in_a_walk(obs, active, res.path):
            # Every tree ended in the walk of a person coming at us: out of its way, now.
            evade = self._evade(obs, active)
            if evade is not None:
                self._pending = False
                return evade
        if not res.ok:
            self._retry_at = obs.t + self.rp.retry_interval
            self.emit("replan_failed", status=res.status.value, samples=res.samples)
            return self._evade(obs, active) or Decision(_ZERO, "replan", reason="no local path")
        if self._retreats(obs, res.path):
            # No way past: only away. A standoff (a corridor, a doorway): one of the two
            # gives way into a refuge now, rather than both backing off and coming back.
            decision = self._on_deadlock(obs, active, obs.t)
            if decision is not None:
                return decision
            if self.path is not None:
                return self._track(obs, bodies)  # backing off along a checked path
            return _NAVIGATE  # the other gives way: keep our course
        # Re-plan the task from where the path ends (cached; the executive re-plans again
        # from the belief it actually tracks when the path is done).
        self.planner.plan(res.end_belief)
        measured = (timer() - t0) * 1e3 if self.timer is not None else None
        self.emit(
            "replan", reason="conflict", samples=res.samples, nodes=res.nodes, **latency(measured)
        )
        self._start(res.path, "local")
        return self._track(obs, bodies)

    def _crossing(self, obs: Observation, active: list[Other]) -> str:
        """`crossing_verdict` against the bodies in range we must keep out of the way of
        (priority mode: all but the cooperating lower-priority robots, which give way to
        us), driving on meaning full speed toward where the plan goes (`way`)."""
        x, y, _ = obs.pose
        bodies = [
            CrossingBody(o.x, o.y, o.vx if o.tracked else 0.0, o.vy if o.tracked else 0.0)
            for o in active
            if not self.gives_way(o.id, obs.neighbours)
        ]
        if not bodies:
            return "go"
        way = self.way(x, y)
        v = self.params.v_max
        clearance = self.params.safe_distance + EVADE_MARGIN
        return crossing_verdict(
            x, y, v * math.cos(way), v * math.sin(way), bodies, clearance, CROSSING_HORIZON
        )

    def _drives_on(self, active: list[Other]) -> bool:
        """Whether a conflict that driving on passes with the clearance (`_crossing` says
        ``go``) is driven past instead of a local path (`replan.drive_on`):
        communication-free (priority mode plans around the higher robot's committed
        trajectory, 5.1) and with no person in range (people turn where they like and do not
        stop for robots: driving on past them, the jittered crowd had a robot boxed in and
        walked into at 2 of 60 seeds)."""
        return (
            self.rp.drive_on
            and not self.priority_mode
            and not any(o.is_human or o.id not in self.priorities for o in active)
        )

    def _yields_to(self, obs: Observation, o: Other) -> bool:
        """Whether we give way to body ``o`` in an encounter (`who_yields`: the shorter way
        out of the other's way, a tie by priority, always to a person), judged from the
        regions the two stand in, with the regions of the other bodies sensed as taken."""
        if o.is_human or o.id not in self.priorities:
            return True
        x, y, _ = obs.pose
        here = {self.ws.region_at(x, y), self.ws.region_at(o.x, o.y)}
        taken = {
            r for b in obs.others if b.id != o.id and (r := self.ws.region_at(b.x, b.y)) is not None
        }
        me = (self.id, self.spec.priority, (x, y))
        them = (o.id, self.priorities[o.id], (o.x, o.y))
        return who_yields(self.ws, me, them, taken - here)

    def _standoff(self, obs: Observation, active: list[Other]) -> Decision | None:
        """For a robot free to move on: the deadlock decision (`_on_deadlock`) when a robot
        ahead of it (within `AHEAD_ANGLE` of where the plan goes) should not be the one to
        give way (`who_yields`: ours is the shorter way out), decided at the encounter's
        onset rather than after the deadlock detector's window; None otherwise."""
        x, y, _ = obs.pose
        for o in active:
            if o.is_human or o.id not in self.priorities:
                continue
            if self.ahead(x, y, o.x, o.y) and self._yields_to(obs, o):
                return self._on_deadlock(obs, [o], obs.t)
        return None

    def route(self) -> tuple[str, ...]:
        """The regions the robot is about to go to: its refuge route while yielding, else
        its plan's next steps (`LOOKAHEAD` + 1 of them)."""
        if self._refuge:
            return tuple(self._refuge)
        return self.ex.upcoming(LOOKAHEAD + 1)

    def _way_of(self, obs: Observation, body: Other) -> set[str]:
        """The regions ``body`` is about to go to, so a refuge keeps out of them: its
        broadcast route (priority mode), and the regions along its velocity for `WAY_AHEAD`
        cells."""
        way = set()
        state = obs.neighbours.get(body.id)
        if state is not None:
            way.update(state.route)
        speed = math.hypot(body.vx, body.vy)
        if body.tracked and speed > 0.05:
            ux, uy = body.vx / speed, body.vy / speed
            for k in range(1, 2 * WAY_AHEAD + 1):  # the regions along its walk, half cells
                s = 0.5 * k * self.ws.cell
                ahead = self.ws.region_at(body.x + ux * s, body.y + uy * s)
                if ahead is not None:
                    way.add(ahead)
        return way

    def _sidestep(self, obs: Observation, active: list[Other], obstacles: list):
        """Out of the way by a straight step, checked like a tree edge (task, walls,
        obstacles at matching times; `LocalTrajectory.connect`), to a point just out of the
        sensing circle: first across the walk of a person coming at us (`_evasions`), then,
        with a body ahead (within `AHEAD_ANGLE` of the way the plan goes), `SIDESTEP_ANGLES`
        to the right of that way. Every robot keeps to its own right, so two that meet pass
        each other without talking (both modes). None when no such step passes (the random
        tree is grown then)."""
        x, y, _ = obs.pose
        reach = self.params.sensing_radius + 0.05  # just out of the ball, as a tree's end
        # (heading, length): out of a person's way by as much as it takes first (a short
        # step squeezes past a robot beside us), then by a whole step of the ball.
        steps = [(h, length) for h, need in self._evasions(obs, active) for length in (need, reach)]
        if any(self.ahead(x, y, o.x, o.y) for o in active):
            way = self.way(x, y)
            steps += [(way - angle, reach) for angle in SIDESTEP_ANGLES]
        for heading, length in steps:
            target = (x + length * math.cos(heading), y + length * math.sin(heading))
            res = self.local.connect(obs.pose, self.ex.belief, target, obstacles, t=obs.t)
            if res.ok and res.path.size > 1 and not self._in_a_walk(obs, active, res.path):
                return res
        return None

    def _in_a_walk(self, obs: Observation, active: list[Other], path: LocalPath) -> bool:
        """Whether ``path`` ends ahead of a person walking at us, within the safe distance
        plus `EVADE_MARGIN` of its line of walk: a way it will still be in, as the person
        does not stop."""
        ex, ey, _ = path.end_pose
        return self._walked_into(obs, active, ex, ey, self.params.safe_distance + EVADE_MARGIN)

    def _walked_into(
        self, obs: Observation, active: list[Other], ex: float, ey: float, clear: float
    ) -> bool:
        """Whether the point ``(ex, ey)`` [m] lies ahead of a person walking at us (from
        where they are now), within ``clear`` [m] of their line of walk."""
        for o in active:
            speed = math.hypot(o.vx, o.vy)
            if not (o.is_human and o.tracked) or speed < EVADE_SPEED:
                continue
            rx, ry = obs.pose[0] - o.x, obs.pose[1] - o.y
            if rx * o.vx + ry * o.vy <= 0.0:
                continue  # walking away from us
            dx, dy = ex - o.x, ey - o.y
            ahead = (dx * o.vx + dy * o.vy) / speed
            side = (o.vx * dy - o.vy * dx) / speed
            if ahead > 0.0 and abs(side) < clear:
                return True
        return False

    def _evade(self, obs: Observation, active: list[Other]) -> Decision | None:
        """Full speed along a heading of `_evasions` whose next half cell lies in free
        space: the shortest whose step is clear of the other bodies (`_step_clear`), else
        the first; but the first in that order that, rolled out through the safety filter
        (`_escapes`), ends out of the walk. No task check: safety over task (the safety
        filter keeps walls, blocked regions and bodies). None when nobody walks at us."""
        x, y, theta = obs.pose
        outrun = self.shield is not None and self.shield.outrun(obs.pose, self._bodies)
        beside = OUTRUN_MARGIN if outrun else EVADE_MARGIN
        clear, blocked = [], []
        for heading, need in self._evasions(obs, active):
            ux, uy = math.cos(heading), math.sin(heading)
            probe = self.ws.region_at(x + 0.5 * self.ws.cell * ux, y + 0.5 * self.ws.cell * uy)
            if probe is None or probe in self.ws.blocked:
                continue
            # The shortest clear way out, on either side of the walk: with the robot near
            # the line of walk the other side is as near, and holding on to ours with a
            # robot beside us there, it was boxed in and caught (the crowd).
            fits = self._step_clear(obs, ux, uy, need, beside)
            (clear if fits else blocked).append((need, ux, uy))
        ways = sorted(clear, key=lambda way: way[0]) + blocked  # stable: our side first
        if not ways:
            return None
        _, ux, uy = next((w for w in ways if self._escapes(obs, active, *w)), ways[0])
        speed = self.params.v_max
        cmd = world_to_body_command(theta, speed * ux, speed * uy, 0.0, self.dt)
        return Decision(cmd, "local", reason="out of a walking person's way")

    def _escapes(
        self, obs: Observation, active: list[Other], need: float, ux: float, uy: float
    ) -> bool:
        """Whether the step of ``need`` [m] along the unit ``(ux, uy)``, asked for at full
        speed and rolled out through the safety filter for as long as it takes
        (`SafetyFilter.rollout`, every body moving on at its estimated velocity), keeps the
        safe distance and ends out of the walk (beyond the safe distance of its line).

        Rolled out, not judged from the straight step alone: with a person coming from
        behind and a robot beside the way out, the filter turns the step along the walk,
        beside the robot, and the person catches the robot there (the crowd at seed 45,
        jittered without the staggered start: r3 stepped south toward r0, was turned west
        beside it and touched)."""
        if self.shield is None:
            return True
        speed = self.params.v_max
        end = self.shield.rollout(
            obs.pose, (speed * ux, speed * uy), self._bodies, need / speed, self._walls
        )
        return end.least >= 0.0 and not self._walked_into(
            obs, active, end.x, end.y, self.params.safe_distance
        )

    def _step_clear(
        self, obs: Observation, ux: float, uy: float, length: float, beside: float
    ) -> bool:
        """Whether a straight step of ``length`` [m] along the unit (ux, uy), at full speed,
        keeps the safe distance plus `EVADE_MARGIN` from every body not walking at us (each
        moving on at its estimated velocity), plus ``beside`` [m] from a robot: an evasion
        that runs into a robot beside us is stopped by the safety filter half way, still in
        the person's walk (`OUTRUN_MARGIN` while the filter lets us close on robots)."""
        x, y, _ = obs.pose
        v = self.params.v_max
        duration = length / v
        for o in obs.others:
            if o.is_human and math.hypot(o.vx, o.vy) >= EVADE_SPEED:
                continue  # a walker: what the evasion is for
            clear = self.params.safe_distance + (EVADE_MARGIN if o.is_human else beside)
            # closest approach over the step, relative motion (v u - v_o) from (x - o)
            rx, ry = x - o.x, y - o.y
            wx, wy = v * ux - o.vx, v * uy - o.vy
            ww = wx * wx + wy * wy
            s = 0.0 if ww < 1e-12 else min(max(-(rx * wx + ry * wy) / ww, 0.0), duration)
            closest = math.hypot(rx + wx * s, ry + wy * s)
            if closest < clear and closest < math.hypot(rx, ry) - 1e-9:
                return False  # closer than the safe distance, and closing
        return True

    def _walls(self, x: float, y: float) -> list[Body]:
        """The walls and blocked regions the safety filter keeps at ``(x, y)`` [m]."""
        return static_bodies(self.ws, x, y, self.params.sensing_radius, self.params.footprint)[0]

    def _evasions(self, obs: Observation, active: list[Other]) -> list[tuple[float, float]]:
        """Headings [rad] out of the way of the person walking at us soonest, with how far
        [m] the robot must go to be clear of its walk (safe distance plus `EVADE_MARGIN`):
        across its line of walk, on the side of it the robot is on (people do not stop for
        robots, and a robot cannot outrun one straight ahead of it), straight across first,
        then 30 degrees off that either way; then the same to its other side, for when ours
        is taken (`_step_clear`)."""
        x, y, _ = obs.pose
        best, soonest = None, math.inf
        for o in active:
            speed = math.hypot(o.vx, o.vy)
            if not (o.is_human and o.tracked) or speed < EVADE_SPEED:
                continue
            rx, ry = x - o.x, y - o.y
            toward = (rx * o.vx + ry * o.vy) / speed  # how far ahead of it we are
            if toward <= 0.0:
                continue  # walking away from us
            side = (o.vx * ry - o.vy * rx) / speed  # > 0: we are on its left
            if abs(side) > 2.0 * self.params.safe_distance:
                continue  # its line passes well clear of us
            if toward / speed < soonest:
                best, soonest = (o, side), toward / speed
        if best is None:
            return []
        o, side = best
        walk = math.atan2(o.vy, o.vx)
        across = walk + (math.pi / 2 if side >= 0.0 else -math.pi / 2)
        lean = math.pi / 6
        need = max(self.params.safe_distance + EVADE_MARGIN - abs(side), MIN_EVASION)
        far = self.params.safe_distance + EVADE_MARGIN + abs(side)
        back = across + math.pi  # across its walk to its other side: when ours is taken
        return [
            (across, need),
            (across - lean, need / math.cos(lean)),
            (across + lean, need / math.cos(lean)),
            (back, far),
            (back + lean, far / math.cos(lean)),
            (back - lean, far / math.cos(lean)),
        ]

    def _retreats(self, obs: Observation, path: LocalPath) -> bool:
        """Whether ``path`` ends farther than the robot is now (`RETREAT_FRACTION` of the
        sensing radius) from where the plan goes next: the centre of the region
        `LOOKAHEAD` steps ahead (the current step's region may be the very one the other
        body stands in)."""
        gx, gy = self.ws.center(self.ex.upcoming(LOOKAHEAD + 1)[-1])
        ex, ey, _ = path.end_pose
        now = math.hypot(gx - obs.pose[0], gy - obs.pose[1])
        away = math.hypot(gx - ex, gy - ey) - now
        return away > RETREAT_FRACTION * self.params.sensing_radius

    def _nearby(self, obs: Observation) -> list[Other]:
        pose = obs.pose
        reach = self.params.sensing_radius + 0.5
        return [o for o in obs.others if math.hypot(o.x - pose[0], o.y - pose[1]) <= reach]

    def _on_deadlock(
        self, obs: Observation, active: list[Other], t: float, retake: bool = False, **why: str
    ) -> Decision | None:
        """A deadlock: the robot that yields (`yields`) moves out of the way into a side
        region (a refuge) and holds there until the other has passed; the other holds its
        course. Without a refuge it backs off along a checked path (`backoff_target`).
        ``retake``: the decision taken again from still poses because the other did not
        agree (`_disagreed`, communication-free): not a second deadlock with it (no
        escalation), and a hold is not watched again. ``why`` goes into the deadlock
        event."""
        if not active:
            return None
        pose = obs.pose
        other = min(active, key=lambda o: math.hypot(o.x - pose[0], o.y - pose[1]))
        other_prio = (
            None if other.is_human or other.id not in self.priorities else self.priorities[other.id]
        )
        # Who yields: the robot with the shorter way out of the other's way, a tie by
        # priority (then id); always to a person (`who_yields`: both robots decide alone and
        # agree). If that did not resolve it (the yielder found no route live for its task:
        # a second deadlock with the same body), this robot yields too, so a dead end
        # cannot block forever.
        if not retake:
            self._deadlocks_with[other.id] = self._deadlocks_with.get(other.id, 0) + 1
        escalated = not retake and self._deadlocks_with[other.id] >= 2
        taken = {
            r
            for o in obs.others
            if o.id != other.id and (r := self.ws.region_at(o.x, o.y)) is not None
        }
        me = (self.id, self.spec.priority, (pose[0], pose[1]))
        them = (other.id, other_prio, (other.x, other.y))
        if not (who_yields(self.ws, me, them, taken) or escalated):
            self.emit("deadlock", other=other.id, action="hold", **why)
            self._gives_way[other.id] = t + GIVE_WAY_TIME
            if not retake and (other.id in obs.neighbours or not self.priority_mode):
                self._held_for[other.id] = t
            return None
        self._deadlocks_with[other.id] = 0
        self._held_for.pop(other.id, None)
        self._gives_way.pop(other.id, None)
        refuge = self._find_refuge(obs, other)
        if refuge:
            self.emit("deadlock", other=other.id, action="yield", refuge=refuge[-1], **why)
            self._refuge = refuge
            self._refuge_blocker = other.id
            self._clear_since = None
            self._blocker_still = None
            self._blocker_seen = t
            self._yield_from = (pose[0], pose[1], other.x - pose[0], other.y - pose[1], t)
            self.path = None
            return self._yield(obs, active, t)
        obstacles = [
            body_obstacle(o, self.params, self.scenario.safety, self.rp)
            for o in active
            if o.id != other.id
        ]
        bt = backoff_target(
            self.local,
            pose,
            self.ex.belief,
            (other.x, other.y),
            obstacles=obstacles,
            path=self.last_path,
            t=t,
        )
        self.emit(
            "deadlock",
            other=other.id,
            action="back off" if bt.ok else "hold",
            gain=round(bt.gain, 3),
            **why,
        )
        if bt.ok and bt.path is not None:
            self._start(bt.path, "backoff")
        return None

    def _disagreed(self, obs: Observation, active: list[Other], t: float) -> Other | None:
        """The robot we decided gives way to us (a ``hold``, or keeping our course with it
        ahead) that does not, `AGREE_TIME` s later, ahead of us: it decided the other way.
        Each robot judges `who_yields` from its own poses, and two robots near a region's
        edge can see different regions, so both may keep their course (the corridor swap,
        distributed: 6 s nose to nose, until the deadlock detector).

        * Priority mode: its broadcast still says ``navigate``. We give way then, as the
          deadlock's escalation would; a robot yielding (``yield``) or planning around us
          (``local``) agrees, and one going on its way ahead of us (`_leaving`) is none.
        * Communication-free: it has stood still (`STAND_SPEED`) in our way while we have
          stood (within `STILL_DISTANCE`) for `AGREE_TIME` s. The decision is taken again
          then, from poses that are still, which both robots see alike (not an
          escalation: the first decisions were each taken from its own moving view).

        None while it agrees, or once it is out of our way."""
        if not self._held_for:
            return None
        x, y, _ = obs.pose
        by_id = {o.id: o for o in active}
        for other, since in list(self._held_for.items()):
            o = by_id.get(other)
            if self.priority_mode:
                state = obs.neighbours.get(other)
                if o is None or state is None or state.mode != "navigate" or self._refuge:
                    del self._held_for[other]  # out of range, silent, agreeing, or we yield
                elif (
                    t - since >= AGREE_TIME and self.ahead(x, y, o.x, o.y) and not _leaving(o, x, y)
                ):
                    del self._held_for[other]
                    self._deadlocks_with[other] = max(self._deadlocks_with.get(other, 0), 1)
                    return o
                continue
            if o is None or self._refuge:
                del self._held_for[other]  # out of range, or we yield
            elif (
                t - max(since, self._still[0]) >= AGREE_TIME
                and o.tracked
                and math.hypot(o.vx, o.vy) <= STAND_SPEED
                and self.ahead(x, y, o.x, o.y)
            ):
                del self._held_for[other]
                return o
        return None

    def _find_refuge(self, obs: Observation, blocker: Other) -> list[str]:
        """The shortest route to a refuge from ``blocker`` (`agents.replan.refuge`), free of
        other bodies and out of the blocker's way ahead (`_way_of`), every region on the way
        live for the task (Büchi states tracked along it, finite potential). Empty when
        there is none within `REFUGE_DEPTH` steps."""
        pose = obs.pose
        taken = {self.ws.region_at(o.x, o.y) for o in obs.others}
        way = self._way_of(obs, blocker)
        if blocker.is_human:
            taken |= way  # never through a person's walk: it does not stop for us

        def live(belief, region: str):
            after = self.planner.advance(belief, region)
            ok = not after.violated and self.planner.is_live(region, after)
            return after if ok else None

        return refuge_route(
            self.ws,
            (pose[0], pose[1]),
            (blocker.x, blocker.y),
            taken,
            self.ex.belief,
            live,
            avoid=way,
        )

    def _blocker_passed(self, obs: Observation, t: float) -> bool:
        """Whether the yield, held in the refuge, is over: the blocker has gone past the
        refuge (as last seen), or has stood still for `REFUGE_STUCK` s or been out of reach
        for `REFUGE_UNSEEN` s (it is not coming through: the occupancy rule then plans
        around it), or `REFUGE_TIMEOUT` s have passed."""
        _, _, ux, uy, t0 = self._yield_from
        if t - t0 >= REFUGE_TIMEOUT:
            return True
        blocker = next((o for o in self.sensed(obs) if o.id == self._refuge_blocker), None)
        if blocker is None:
            # Out of reach from the refuge: a bay's mouth can be out of the ball while the
            # blocker passes it, so it counts as still in the way until it has been out of
            # sight for `REFUGE_UNSEEN` s, or was last seen past the refuge.
            if self._blocker_still is None:
                return True
            bx, by, _ = self._blocker_still
            blocker = Other(self._refuge_blocker, bx, by)
            if t - self._blocker_seen >= REFUGE_UNSEEN:
                return True
        else:
            self._blocker_seen = t
        # Past the refuge: beyond its far side along the way the blocker was coming.
        rx, ry = self.ws.center(self._refuge[-1])
        norm = math.hypot(ux, uy) or 1.0
        along = ((blocker.x - rx) * ux + (blocker.y - ry) * uy) / norm
        if along < -(0.5 * self.ws.cell + self.params.radius):
            return True
        still = self._blocker_still
        if t > self._blocker_seen:
            return False  # out of sight, last seen short of the refuge
        if still is None or math.hypot(blocker.x - still[0], blocker.y - still[1]) > 0.1:
            self._blocker_still = (blocker.x, blocker.y, t)
            return False
        return t - still[2] >= REFUGE_STUCK

    def _yield(self, obs: Observation, active: list[Other], t: float) -> Decision:
        """Drive into the refuge region by region (the navigation MPC keeps the footprint
        in each start+goal box), then hold; the yield is over when the blocker has been out
        of reach, or (in the refuge) past or standing, for `REFUGE_HOLD` s; then re-plan
        the task from there."""
        here = self.ws.region_at(obs.pose[0], obs.pose[1])
        if here in self._refuge:  # on the route (perhaps ahead of it): the rest remains
            del self._refuge[: min(self._refuge.index(here) + 1, len(self._refuge) - 1)]
        elif here is None or not self.ws.adjacent(here, self._refuge[0]):
            # Moved off the route (a person drove it away): the refuge no longer leads
            # anywhere from here, so the task is re-planned from where the robot is.
            self._refuge = []
            self._finish_path(obs)
            self.emit("replan", reason="off the refuge route", **latency(self.ex.last_replan_ms))
            return _NAVIGATE
        # Over, on the way to the refuge, once the blocker is out of reach (there is nothing
        # to give way to), or, holding in the refuge, once it has passed, stands still or
        # stays out of sight (`_blocker_passed`).
        in_refuge = here == self._refuge[-1]
        out_of_reach = not any(o.id == self._refuge_blocker for o in self.sensed(obs))
        if (out_of_reach and not in_refuge) or (in_refuge and self._blocker_passed(obs, t)):
            if self._clear_since is None:
                self._clear_since = t
            if t - self._clear_since >= REFUGE_HOLD:
                self._refuge = []
                self._finish_path(obs)
                return _NAVIGATE
        else:
            self._clear_since = None
        return Decision(None, "yield", goal=self._refuge[0], reason=f"to {self._refuge_blocker}")

    def abandon(self) -> None:
        """Forget the local path and the refuge: a person drove the robot, so they no longer
        start from where it is. A conflict still in range is planned for again from here."""
        self.path = None
        self._refuge = []
        self._pending = True

    def _start(self, path: LocalPath, kind: str) -> None:
        self.path = path
        self.last_path = path
        self._path_kind = kind

    def _finish_path(self, obs: Observation) -> None:
        """The path (or the refuge) is over: re-plan the task from where it ended, of
        equally short routes one out of the regions of the bodies in range and of their way
        ahead (`_way_of`). After a sidestep into the next lane, the search's route led the
        robot back into the lane of the robot it had just passed, and backwards along it
        (the crossing)."""
        self.path = None
        shun: set[str] = set()
        for body in self.sensed(obs):
            shun.update(self._way_of(obs, body))
            region = self.ws.region_at(body.x, body.y)
            if region is not None:
                shun.add(region)
        try:
            self.ex.replan(shun)  # from xi_f: the belief the executive tracked along the path
        except UnsatisfiableError as exc:  # never expected after a checked path
            self.emit("replan_failed", status="unsatisfiable", reason=str(exc)[:200])

    def _track(self, obs: Observation, bodies: list[Body]) -> Decision:
        path = self.path
        x, y, theta = obs.pose
        trajectory = path.trajectory(self.dt)
        if self.local_mpc is not None:
            # Every trap region: the local MPC keeps the nearest (a set has no order to cut).
            traps = [self.ws.box(r) for r in self.planner.trap_regions(self.ex.belief)]
            res = self.local_mpc.solve(
                obs.pose, path.waypoint(obs.t, 0.5)[:2], obstacles=bodies, traps=traps, t=obs.t
            )
            return Decision(res.command, "local", trajectory)
        # Point to point: reach the path's pose one period ahead (feed-forward + correction).
        rx, ry, rth = path.pose_at(obs.t + self.dt)
        vx_w, vy_w = (rx - x) / self.dt, (ry - y) / self.dt
        w = max(-self.params.w_max, min(self.params.w_max, _angle(rth - theta) / self.dt))
        cmd = world_to_body_command(theta, vx_w, vy_w, w, self.dt)
        scale = max(abs(cmd.vx), abs(cmd.vy)) / self.params.v_max
        if scale > 1.0:
            cmd = BodyTwist(cmd.vx / scale, cmd.vy / scale, cmd.w)
        return Decision(cmd, "local", trajectory)


def latency(ms: float | None) -> dict[str, float]:
    """An event's ``latency_ms`` field [ms], absent when not measured (no timer)."""
    return {} if ms is None else {"latency_ms": round(ms, 3)}


def _leaving(o: Other, x: float, y: float) -> bool:
    """Whether body ``o`` moves away from ``(x, y)`` [m] (faster than `LEAVING_SPEED`): going
    on its way ahead of us, not standing in it."""
    d = math.hypot(o.x - x, o.y - y) or 1.0
    return o.tracked and ((o.x - x) * o.vx + (o.y - y) * o.vy) / d > LEAVING_SPEED


def _no_timer() -> float:
    return 0.0


def _angle(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi
