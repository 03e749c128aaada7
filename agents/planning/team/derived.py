"""A robot's derived task: its own task, the team's safety and the subtasks it was given,
as one formula and one `RobotPlanner`.

``own && G !forbidden && subtask_1 && ... && subtask_k``. When the whole conjunction is a
surveillance task (``GF`` goals over single propositions and ``G !`` safety, the usual
warehouse case) its automaton is the counter automaton built with the goals in the order
the allocation chose (the tour of `agents.planning.team.allocation`): the counter visits
goals in a fixed order (`agents.planning.counter_automaton`), and Spot's operand order
depends on which formulas the process parsed before, so the order is set here, the same in
every process. Otherwise the formula goes through `agents.planning.translation.translate`.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass

from agents.planning.counter_automaton import Surveillance, counter_automaton, surveillance_pattern
from agents.planning.errors import TaskError
from agents.planning.ltl import Task, parse_task
from agents.planning.planner import RobotPlanner, task_propositions
from agents.planning.product import build_product
from agents.planning.team.decomposition import Subtask, TeamTask, decompose
from agents.planning.transition_system import TransitionSystem, build_transition_system
from agents.planning.translation import translate
from protocol.scenario import Scenario

__all__ = ["DerivedTask", "derive", "derived_planner", "invariant_planner", "invariant_task"]


@dataclass(frozen=True)
class DerivedTask:
    """The formula a robot plans for, and its goals in tour order when it is a
    surveillance task."""

    robot: str
    text: str
    subtasks: tuple[str, ...]
    """the subtasks given to the robot (Spot syntax), in tour order."""
    surveillance: Surveillance | None


def _own_conjuncts(own: Task) -> list[str]:
    return [] if own.spot_text == "1" else [f"({own.spot_text})"]


def invariant_task(scenario: Scenario, team: TeamTask, robot_id: str) -> str:
    """What the robot must keep whatever it is given: its own task and the team's safety
    (``true`` when both are empty). Violations are counted against this formula."""
    own = parse_task(scenario.robot(robot_id).task, task_propositions(scenario))
    parts = _own_conjuncts(own) + ([team.safety_text] if team.forbidden else [])
    return " & ".join(parts) or "true"


def derive(
    scenario: Scenario,
    team: TeamTask,
    robot_id: str,
    subtasks: Sequence[Subtask],
    goal_order: Sequence[str] = (),
) -> DerivedTask:
    """The derived task of ``robot_id`` given ``subtasks``; ``goal_order``: the order in
    which a surveillance task's goals are visited (goals not listed follow, in formula
    order)."""
    try:
        own = parse_task(scenario.robot(robot_id).task, task_propositions(scenario))
    except TaskError as exc:
        raise TaskError(f"robot {robot_id}: {exc}") from None
    parts = _own_conjuncts(own)
    if team.forbidden:
        parts.append(team.safety_text)
    parts += [f"({s.text})" for s in subtasks]
    text = " & ".join(parts) or "true"
    surveillance = None
    own_pattern = surveillance_pattern(own.formula) if own.spot_text != "1" else None
    own_ok = own.spot_text == "1" or own_pattern is not None
    if own_ok and all(s.kind == "recurrence" and s.goal is not None for s in subtasks):
        goals = list(own_pattern.goals) if own_pattern else []
        goals += [s.goal for s in subtasks if s.goal not in goals]
        if goals:
            ordered = [g for g in goal_order if g in goals]
            ordered += [g for g in goals if g not in ordered]
            forbidden = list(own_pattern.forbidden) if own_pattern else []
            forbidden += [p for p in team.forbidden if p not in forbidden]
            surveillance = Surveillance(tuple(ordered), tuple(forbidden))
            text = " & ".join([f"GF{g}" for g in ordered] + [f"G!{p}" for p in forbidden])
    return DerivedTask(robot_id, text, tuple(s.text for s in subtasks), surveillance)


def derived_planner(
    scenario: Scenario,
    derived: DerivedTask,
    start: str | None = None,
    load: str | None = None,
    ts: TransitionSystem | None = None,
    blocked: Collection[str] = (),
) -> RobotPlanner:
    """The planner of a derived task, its product built from ``start`` (default: the
    robot's start region) and ``load`` (default: the initial load). ``ts``: the
    scenario's wFTS when already built (it does not depend on the task); ``blocked``:
    regions blocked from the start (`RobotPlanner.block`)."""
    try:
        task = parse_task(derived.text, task_propositions(scenario))
    except TaskError as exc:
        raise TaskError(f"robot {derived.robot}: {exc}") from None
    if derived.surveillance is not None:
        nba = counter_automaton(derived.surveillance, task.spot_text)
    else:
        nba = translate(task)
    ts = ts if ts is not None else build_transition_system(scenario)
    region = start if start is not None else scenario.robot(derived.robot).start
    product = build_product(ts, nba, ts.state(region, load))
    planning = scenario.planning
    return RobotPlanner(
        task, nba, ts, product, planning.gamma, derived.robot, blocked, planning.ties
    )


def invariant_planner(scenario: Scenario, robot_id: str) -> RobotPlanner:
    """The planner of `invariant_task` for a scenario with a team task (the task monitor's
    judge of violations)."""
    if scenario.team is None:
        raise ValueError(f"{scenario.source}: the scenario has no team task")
    team = decompose(scenario.team.task, task_propositions(scenario))
    text = invariant_task(scenario, team, robot_id)
    return derived_planner(scenario, DerivedTask(robot_id, text, (), None))
