"""One robot's control tick, pure: ``AgentCore.step(observation) -> TickOutput``.

The tick of ARCHITECTURE.md, "The agent's control tick":

    own pose -> region -> tracked Büchi states (the executive's belief)
    -> executive: the current step of the prefix-suffix plan; re-plan from the current
       belief when the observed run leaves the plan
    -> coordination (`agents.coordination`): conflicts, priority waits, localTrajectory and
       its tracking, deadlock detection and yielding
    -> navigation MPC for ``goto_<region>`` (start+goal box, terminal set, input bounds)
    -> human in the loop: u = u_auto + kappa * u_human (`hil.mixing`)
    -> safety filter (bodies in range, walls, blocked and trap regions)   ->  command

No Zenoh, no clock: the observation carries the time; the node (`agents.node`) and the
lockstep runner (`fleet.lockstep`) build observations and publish the outputs. A stale or
untracked own pose, a pose outside the workspace, an e-stop or a violated task all give a
controlled stop (zero command, source ``stop``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from agents.control import Body, BodyTwist, FilterStatus, NavigationMpc, SafetyFilter
from agents.control.mpc import check_drivable
from agents.control.static_obstacles import static_bodies
from agents.coordination import RIGHT_OF_WAY_ANGLE, Coordination, latency
from agents.executive import Executive
from agents.observation import Observation, Other
from agents.planning.errors import PlanningError, UnsatisfiableError
from agents.planning.planner import RobotPlanner
from agents.planning.tracking import Belief
from hil.mixing import MixedInitiative
from protocol.messages import RobotState
from protocol.scenario import Scenario
from protocol.sensing import within_reach

__all__ = [
    "ACTION_DWELL",
    "AgentCore",
    "CoreEvent",
    "Observation",
    "Other",
    "TickOutput",
]

ACTION_DWELL = 1.0
"""[s] an action step (``pick``, ``drop``) holds the robot at its region's centre this long."""

_ZERO = BodyTwist(0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class CoreEvent:
    """Something to publish on the robot's event key: an `protocol.messages.EVENT_KINDS`
    kind and flat data."""

    kind: str
    data: dict[str, Any]


@dataclass(frozen=True, slots=True)
class TickOutput:
    """The tick's results: the body-frame command [m/s, rad/s] and who produced it, the
    mode and region to broadcast, the committed trajectory ``((t, x, y), ...)``, whether the
    plan changed (publish it), and events."""

    vx: float
    vy: float
    w: float
    source: str
    mode: str
    region: str
    trajectory: tuple[tuple[float, float, float], ...]
    plan_changed: bool
    events: tuple[CoreEvent, ...]
    route: tuple[str, ...] = ()
    """the regions the robot is about to go to (broadcast with its state)"""


class AgentCore:
    """The pure control loop of one robot (see the module docstring)."""

    def __init__(
        self,
        scenario: Scenario,
        robot_id: str,
        *,
        planner: RobotPlanner | None = None,
        timer: Callable[[], float] | None = None,
    ) -> None:
        check_drivable(scenario)
        self.scenario = scenario
        self.spec = scenario.robot(robot_id)
        self.id = robot_id
        self.ws = scenario.workspace
        self.params = self.spec.params
        self.dt = 1.0 / scenario.control.rate
        self.planner = planner or RobotPlanner.from_scenario(scenario, robot_id)
        self.executive = Executive(self.planner, timer=timer)
        self._timer = timer
        self.nav = NavigationMpc(self.params, scenario.control)
        self.shield = SafetyFilter(
            self.params, scenario.safety, self.dt, sensing_rule=scenario.replan.sensing
        )
        self.mixer = MixedInitiative.from_scenario(scenario, robot_id)
        self.coord = Coordination(
            scenario, robot_id, self.executive, self._emit, timer, self.shield
        )
        self.mode = "idle"
        self.region = self.spec.start
        self._nav_key: tuple[str, str] | None = None
        self._step_start = self.spec.start
        self._step_revision = -1
        self._action_since: float | None = None
        self._plan_revision = -1
        self._driven = False
        self._events: list[CoreEvent] = []

    # -- helpers -----------------------------------------------------------------------------

    def _emit(self, kind: str, **data: Any) -> None:
        self._events.append(CoreEvent(kind, data))

    def _set_mode(self, mode: str, **why: Any) -> None:
        if mode != self.mode:
            self._emit("mode", **{"from": self.mode, "to": mode, **why})
            self.mode = mode

    def _stop(self, mode: str, region: str, **why: Any) -> TickOutput:
        self._set_mode(mode, **why)
        return self._output(_ZERO, "stop", region, ())

    def _output(self, cmd: BodyTwist, source: str, region: str, trajectory: tuple) -> TickOutput:
        plan_changed = self.executive.revision != self._plan_revision
        self._plan_revision = self.executive.revision
        events, self._events = tuple(self._events), []
        route = self.coord.route()
        return TickOutput(
            cmd.vx,
            cmd.vy,
            cmd.w,
            source,
            self.mode,
            region,
            trajectory,
            plan_changed,
            events,
            route,
        )

    def bodies_in_range(
        self,
        pose: tuple[float, float, float],
        others: tuple[Other, ...],
        neighbours: Mapping[str, RobotState] | None = None,
    ) -> list[Body]:
        """Other bodies the robot senses (`protocol.sensing.within_reach`, the scenario's
        ``replan.sensing`` rule), as the safety filter takes them. A robot that gives way to
        us (`Coordination.gives_way`, from the fresh ``neighbours``) and is not ahead of us
        (within `RIGHT_OF_WAY_ANGLE` of our way) is assumed not to come at us (``max_speed =
        0``): its own filter keeps its half of the barrier with the full assumed speed, so
        the two rows still add up to one that holds (the safety filter's two-robot
        argument), and the robot with the right of way is not slowed by one that yields to
        it beside its way, as the thesis' Rosie 0 is not (6.3). One ahead keeps the assumed
        speed: it may have nowhere to go (a corridor), and we would push it back down it."""
        x, y, _ = pose
        reach, rule = self.params.sensing_radius, self.scenario.replan.sensing
        out = []
        for o in others:
            if within_reach(x, y, o.x, o.y, o.radius, reach, rule):
                velocity = (o.vx, o.vy) if o.tracked else None
                yields = (
                    neighbours is not None
                    and self.coord.gives_way(o.id, neighbours)
                    and not self.coord.ahead(x, y, o.x, o.y, RIGHT_OF_WAY_ANGLE)
                )
                out.append(
                    Body(
                        x=o.x,
                        y=o.y,
                        radius=o.radius,
                        velocity=velocity,
                        max_speed=0.0 if yields else None,
                        is_human=o.is_human,
                        id=o.id,
                    )
                )
        return out

    # -- the tick ----------------------------------------------------------------------------

    def step(self, obs: Observation) -> TickOutput:
        """One control tick at time ``obs.t`` [s]."""
        if obs.pose is None:
            return self._stop("stop", self.region, reason="no fresh pose", detail=obs.pose_problem)
        if obs.estop:
            return self._stop("stop", self.region, reason="e-stop")
        x, y, _ = obs.pose
        region = self.ws.region_at(x, y)
        if region is None:
            return self._stop("fault", self.region, reason="outside the workspace")
        if region != self.region:
            self._on_region(region)
        if self.executive.belief.violated:
            return self._stop("fault", region, reason="task violated")
        self._advance_steps(obs.t, x, y)
        if obs.teleop is None and self._driven:
            # The human let go: re-plan from where the robot is (issue 7); local paths and
            # refuges made before the takeover start elsewhere.
            self._driven = False
            self.coord.abandon()
            self.replan_now()
        bodies = self.bodies_in_range(obs.pose, obs.others, obs.neighbours)
        decision = self.coord.step(obs, bodies)
        if decision.command is None:
            cmd, source, trajectory = self._navigate(obs.t, obs.pose, decision.goal)
        else:
            cmd, source, trajectory = decision.command, "auto", decision.trajectory
        mode, why = decision.mode, {"reason": decision.reason} if decision.reason else {}
        if obs.teleop is not None:
            cmd, source = self._mix(obs, cmd)
            mode, why = "teleop", {}
        # Every command passes the hard filter, whoever produced it: it saturates to the
        # input box and keeps the safe distance to every body in range.
        cmd = self._filter(obs.pose, cmd, bodies)
        self._set_mode(mode, **why)
        return self._output(cmd, source, region, trajectory)

    def _filter(
        self, pose: tuple[float, float, float], cmd: BodyTwist, bodies: list[Body]
    ) -> BodyTwist:
        """The hard safety filter against the bodies in range, the walls and blocked regions
        (hard) and the trap regions of the current belief (soft: dropped when keeping them
        would leave no safe command, since no collision is traded for a task)."""
        hard, soft = static_bodies(
            self.ws, pose[0], pose[1], self.params.sensing_radius, self.params.footprint,
            self.planner.trap_regions(self.executive.belief),
        )  # fmt: skip
        res = self.shield.solve(pose, cmd, [*bodies, *hard, *soft])
        if res.status is FilterStatus.BRAKE and soft:
            res = self.shield.solve(pose, cmd, [*bodies, *hard])
        return res.command

    def _mix(self, obs: Observation, u_r: BodyTwist) -> tuple[BodyTwist, str]:
        """Thesis 5.3: u = u_r + kappa u_h, kappa from the distances to every body and to
        every trap region of the current belief; published as a ``hil`` event (Fig. 6.21)."""
        self._driven = True
        traps = self.planner.trap_regions(self.executive.belief)
        mix = self.mixer.step(obs.t, obs.pose, u_r, obs.teleop, obs.others, traps)
        self._emit("hil", **mix.event_data())
        return BodyTwist(*mix.command), mix.source

    def _on_region(self, region: str) -> None:
        seen = self.executive.observe(region)
        self.region = region
        if seen.untrackable:
            self._emit("fault", what="untrackable move", region=region)
        elif seen.violated:
            self._emit("fault", what="task violated", region=region)
        else:
            self._emit(
                "task",
                entered=region,
                on_plan=seen.on_plan,
                suffix_cycles=self.executive.suffix_cycles,
            )
            if not seen.on_plan and not self.coord.following:  # along a local path: expected
                self._emit(
                    "replan", reason="left the plan", **latency(self.executive.last_replan_ms)
                )

    def _advance_steps(self, t: float, x: float, y: float) -> None:
        ex = self.executive
        for _ in range(len(ex.plan.prefix) + len(ex.plan.suffix) + 1):
            if ex.holding:
                return
            step = ex.step
            if self.region != step.region:
                return
            cx, cy = self.ws.center(step.region)
            near = math.hypot(x - cx, y - cy) <= self.scenario.control.goal_tolerance
            if step.action.startswith("goto_") or step.action == "stay":
                if not near and self.scenario.control.advance == "centre":
                    return  # ("region": in the step's region is enough, thesis 6.3)
            else:  # an action of the action dimension, performed at the region's centre
                if not near:
                    return
                if self._action_since is None:
                    self._action_since = t
                if t - self._action_since < ACTION_DWELL:
                    return
                self._action_since = None
                ex.observe(step.region, step.load)
            ex.complete_step()
            self._emit(
                "task", reached=step.region, action=step.action, suffix_cycles=ex.suffix_cycles
            )

    def _navigate(
        self, t: float, pose: tuple[float, float, float], detour: str | None = None
    ) -> tuple[BodyTwist, str, tuple[tuple[float, float, float], ...]]:
        ex = self.executive
        if ex.revision != self._step_revision:
            self._step_revision = ex.revision
            self._step_start = self.region
        if detour is not None:  # a coordination detour, region by region
            self._step_revision = -1
            self._step_start = self.region
        goal = ex.goal if detour is None else detour
        off = goal != self.region and not self.ws.adjacent(self.region, goal)
        if off and (detour is not None or not self.ws.adjacent(self._step_start, goal)):
            # Not where the step assumed (driven by hand, pushed): a goal that shares no
            # edge with this region has no safe box, so re-plan from here instead.
            self.replan_now()
            self._step_revision, self._step_start = ex.revision, self.region
            goal = ex.goal
            if goal != self.region and not self.ws.adjacent(self.region, goal):
                self._emit("fault", what="no plan step from here", region=self.region)
                return _ZERO, "stop", ()
        start = self._step_start if self.ws.adjacent(self._step_start, goal) else self.region
        key = (start, goal)
        if key != self._nav_key:
            self.nav.set_task(self.ws, start, goal)
            self._nav_key = key
        res = self.nav.solve(pose, t)
        return res.command, "auto", res.trajectory()

    # -- introspection (plan message, state persistence) -------------------------------------

    @property
    def driven(self) -> bool:
        """Whether a person's input was blended in the last tick (a takeover)."""
        return self._driven

    def plan_summary(self) -> dict[str, Any]:
        """The current plan for `protocol.messages.Plan`."""
        ex = self.executive
        return {
            "prefix": ex.plan.prefix_regions,
            "suffix": ex.plan.suffix_regions,
            "action": ex.action,
            "buchi": tuple(sorted(ex.belief.states)),
            "replans": ex.replans,
            "cost": ex.plan.cost.total,
        }

    def snapshot(self, t: float) -> dict[str, Any]:
        """What a restarted agent needs to resume its task where it was (JSON-able)."""
        b = self.executive.belief
        return {
            "robot": self.id,
            "task": self.planner.task.text,
            "t": t,
            "belief": {"region": b.region, "load": b.load, "states": sorted(b.states)},
            "suffix_cycles": self.executive.suffix_cycles,
        }

    def restore(self, snapshot: Mapping[str, Any]) -> bool:
        """Resume from `snapshot` (of the same robot and task). False when it does not fit
        this robot's automaton or no plan exists from it; then the core keeps its start."""
        try:
            b = snapshot["belief"]
            states = frozenset(int(s) for s in b["states"])
            region, load = str(b["region"]), b["load"]
            cycles = int(snapshot["suffix_cycles"])
        except (KeyError, TypeError, ValueError):
            return False
        if snapshot.get("robot") != self.id or snapshot.get("task") != self.planner.task.text:
            return False
        if region not in self.ws or not states or max(states) >= self.planner.nba.num_states:
            return False
        previous = (self.executive.belief, self.executive.suffix_cycles)
        try:
            self.executive.restore(Belief(region, load, states), cycles)
        except (UnsatisfiableError, PlanningError):
            self.executive.belief, self.executive.suffix_cycles = previous
            return False
        self.region = region
        self._emit("task", resumed=region, buchi=tuple(sorted(states)), suffix_cycles=cycles)
        return True

    def swap_task(self, planner: RobotPlanner) -> None:
        """Plan for another task from where the robot is (a team re-allocation):
        ``planner``'s product must be built from the current region and load; the task
        starts at its initial belief there. Local paths and refuges of the old task are
        dropped with the coordination state. `UnsatisfiableError` (and nothing changed)
        when the new task has no plan from here."""
        self.executive.swap(planner, planner.initial_belief())
        self.planner = planner
        self.coord = Coordination(
            self.scenario, self.id, self.executive, self._emit, self._timer, self.shield
        )
        self._nav_key = None
        self._step_revision = -1
        self._action_since = None

    def replan_now(self) -> bool:
        """Re-plan from the current belief; False (and a fault event) when none exists."""
        try:
            self.executive.replan()
        except UnsatisfiableError as exc:
            self._emit("replan_failed", reason=str(exc)[:200])
            return False
        self._emit("replan", reason="requested", **latency(self.executive.last_replan_ms))
        return True
