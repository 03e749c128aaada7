"""The plan executive (thesis 4.1.1: "the planner node monitors the execution of the plan and
provides the next action"): which step of the prefix-suffix plan is next, when it is done,
and re-planning from the *current* tracked belief when the observed run leaves the plan.

Pure: it is told which region the robot is observed in and when a step is reached; it owns
the `RobotPlanner`'s belief. Region entries are tracked whatever drove the robot (the plan, a
local trajectory, a human), so the task's progress is never lost. Re-planning latency is
measured with an injected ``timer`` (a measurement only, never an input to a decision; none
in the deterministic lockstep runner, whose summaries must not depend on the machine).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from dataclasses import dataclass

from agents.planning.errors import TrackingError, UnsatisfiableError
from agents.planning.plan import Plan, PlanStep
from agents.planning.planner import RobotPlanner
from agents.planning.tracking import Belief

__all__ = ["Executive", "Observed"]


@dataclass(frozen=True, slots=True)
class Observed:
    """What entering a region meant for the task."""

    entered: bool
    """the region changed"""
    on_plan: bool
    """the region entered is the current step's"""
    violated: bool
    """no accepting run remains possible (the belief is empty)"""
    untrackable: bool = False
    """the move was not a transition of the workspace (a jump the tracker cannot read)"""


class Executive:
    """Executes a `RobotPlanner`'s plans for one robot."""

    def __init__(
        self,
        planner: RobotPlanner,
        belief: Belief | None = None,
        timer: Callable[[], float] | None = None,
    ) -> None:
        self.planner = planner
        self._timer = timer
        self.belief = belief if belief is not None else planner.initial_belief()
        self.plan: Plan = planner.plan(self.belief)
        self._index = 0
        self._in_suffix = not self.plan.prefix
        self.suffix_cycles = 0
        self.progress = 0
        """counts genuine progress toward acceptance: entering a region whose potential V
        (Def. 3.2.5, the distance to a self-reachable accepting state) is below every value
        since the last accepting visit; going back and forth is not progress"""
        self._best_potential = math.inf
        self.replans = 0
        self.revision = 0
        """incremented whenever the plan or the current step changes"""
        self.last_replan_ms: float | None = None
        """latency of the last re-plan [ms]; None without a timer (deterministic runs)"""
        self._entries = 0
        self._entered: dict[str, int] = {}
        """region -> the count of region entries when it was last entered"""
        self.avoid: frozenset[str] = frozenset()
        """regions a standing body holds for now: re-plans serve the task around them first
        (`RobotPlanner.plan_around`); set by the coordination's occupancy rule"""

    # -- queries -----------------------------------------------------------------------------

    @property
    def steps(self) -> tuple[PlanStep, ...]:
        """The steps currently being walked (the prefix, then the suffix forever)."""
        return self.plan.suffix if self._in_suffix else self.plan.prefix

    @property
    def step(self) -> PlanStep:
        """The current step."""
        return self.steps[self._index]

    @property
    def action(self) -> str:
        """The current command: ``goto_<region>``, ``stay`` or an action name."""
        return self.step.action

    @property
    def goal(self) -> str:
        """The region of the current step (where the robot must be to complete it)."""
        return self.step.region

    def upcoming(self, n: int) -> tuple[str, ...]:
        """The regions of the current step and the ``n - 1`` after it (into the suffix,
        around it), for looking ahead: where the robot is about to go."""
        out = [self.step.region]
        steps, index = self.steps, self._index
        while len(out) < n:
            index += 1
            if index >= len(steps):
                steps, index = self.plan.suffix, 0
            out.append(steps[index].region)
        return tuple(out)

    @property
    def holding(self) -> bool:
        """The plan's suffix is a single stay: the task is to remain in this region."""
        return (
            self._in_suffix and len(self.plan.suffix) == 1 and self.plan.suffix[0].action == "stay"
        )

    # -- events ------------------------------------------------------------------------------

    def observe(self, region: str, load: str | None = None) -> Observed:
        """The robot is observed in ``region`` (and ``load``). Tracks the belief; a region
        that is not the current step's is a deviation, after which the plan is re-made from
        the new belief."""
        if region == self.belief.region and (load is None or load == self.belief.load):
            return Observed(entered=False, on_plan=True, violated=self.belief.violated)
        try:
            self.belief = self.planner.advance(self.belief, region, load)
        except TrackingError:
            # A jump the tracker cannot read (a mocap dropout across regions, a restart in
            # another region): re-seat the belief at the region seen, keeping the Büchi
            # states that can hold there, and re-plan from it.
            states = self.planner.states_at(region, self.belief.states, load)
            self.belief = Belief(region, self.belief.load if load is None else load, states)
            if not self.belief.violated:
                self.replan()
            return Observed(
                entered=True, on_plan=False, violated=self.belief.violated, untrackable=True
            )
        if self.belief.violated:
            return Observed(entered=True, on_plan=False, violated=True)
        self._entries += 1
        self._entered[region] = self._entries
        self._track_progress()
        on_plan = region == self.goal
        if not on_plan:
            self.replan()
        return Observed(entered=True, on_plan=on_plan, violated=False)

    def _track_progress(self) -> None:
        v = self.planner.potential(self.belief.region, self.belief.states, self.belief.load)
        if v < self._best_potential - 1e-9:
            self.progress += 1
            self._best_potential = v
        if v <= 1e-9:  # an accepting visit: the next cycle starts afresh
            self._best_potential = math.inf

    def complete_step(self) -> None:
        """The current step is done (the robot reached its region's centre, or performed its
        action): move to the next one; finishing the suffix counts one cycle."""
        if self.holding:
            return
        self._index += 1
        if self._index >= len(self.steps):
            if self._in_suffix:
                self.suffix_cycles += 1
            self._in_suffix = True
            self._index = 0
        self.revision += 1

    def replan(self, shun: Collection[str] = ()) -> Plan:
        """A new optimal plan from the current belief (never from the automaton's initial
        state), around the regions in `avoid` first; of equally short routes one out of
        ``shun`` where it can (`RobotPlanner.plan`). Raises `UnsatisfiableError` when no
        plan exists from here."""
        t0 = self._timer() if self._timer is not None else 0.0
        try:
            self.plan = self.planner.plan_around(self.belief, self.avoid, self._entered, shun)
        finally:
            if self._timer is not None:
                self.last_replan_ms = (self._timer() - t0) * 1e3
        self._index = 0
        self._in_suffix = not self.plan.prefix
        self.replans += 1
        self.revision += 1
        return self.plan

    def swap(self, planner: RobotPlanner, belief: Belief) -> Plan:
        """Execute another task from now on (a team re-allocation): ``planner``'s task
        from ``belief`` (normally its initial belief at the current region). Counters of
        re-plans carry on; cycles and progress start afresh with the new automaton.
        `UnsatisfiableError` when no plan exists from there (nothing is changed then)."""
        plan = planner.plan(belief)
        self.planner, self.belief = planner, belief
        self.suffix_cycles = 0
        self._best_potential = math.inf
        self.plan = plan
        self._index = 0
        self._in_suffix = not plan.prefix
        self.revision += 1
        return plan

    def restore(self, belief: Belief, suffix_cycles: int) -> None:
        """Resume from a belief saved before a restart (and the cycles done so far), then
        re-plan from it. `UnsatisfiableError` when no plan exists from there."""
        self.belief = belief
        self.suffix_cycles = suffix_cycles
        self.replan()

    def can_plan(self) -> bool:
        """Whether a plan exists from the current belief."""
        try:
            self.planner.plan(self.belief)
        except UnsatisfiableError:
            return False
        return True
