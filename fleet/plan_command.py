"""``ltl-fleet plan SCENARIO [--robot ID] [--json]``: plan every robot's task offline.

For each robot: the task, the sizes of its Büchi automaton and product, the optimal plan in
prefix-suffix form as region lists in thesis notation (the prefix without the start region,
the suffix ending where the prefix ends, or at the start when the prefix is empty), its costs
(prefix + gamma * suffix, [m] with the scenario's cell size) and the planning time (task
parsing to plan, product and potential included). ``--json`` prints one object::

    {"regions": {"R1": [xmin, ymin, xmax, ymax], ...},
     "robots": [{"id", "task", "start", "nba": {"states", "edges"},
                 "product": {"states", "edges"}, "prefix": [...], "suffix": [...],
                 "cost": {"prefix", "suffix", "total"}, "plan_ms"}]}

With a ``team`` task the team formula is decomposed and allocated first (see
`agents.planning.team`); each robot's block shows its derived task (own task, team safety,
the subtasks it got), and a team block the allocation (robot -> subtasks), the makespan
(the largest robot plan cost) and the sum. ``--json`` then adds::

    "team": {"task", "safety", "subtasks": [...], "allocation": {robot: derived task},
             "subtasks_of": {robot: [subtask, ...]},
             "cost": {"makespan", "sum", "estimate": {"makespan", "sum"}}, "allocate_ms"}

A robot whose task cannot be planned (a bad formula, an unsatisfiable task, a goal walled in)
gets one line on stderr naming it and why, and the command exits with status 1 (in text mode
the other robots' plans are still printed; ``--json`` prints nothing then).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from typing import Any

from agents.planning.errors import TaskError, UnsatisfiableError
from agents.planning.plan import Plan
from agents.planning.planner import RobotPlanner
from agents.planning.team.team_planner import TeamPlanner
from protocol.scenario import Scenario, load_scenario

__all__ = ["RobotPlanReport", "configure", "describe_team", "main", "plan_robot", "team_dict"]


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario file, or the name of a shipped one (exp1_local)")
    parser.add_argument("--robot", metavar="ID", help="plan only this robot")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


@dataclass(frozen=True)
class RobotPlanReport:
    """One robot's planner, plan and planning time."""

    planner: RobotPlanner
    plan: Plan
    plan_ms: float
    """[ms] from parsing the task to the plan (automaton, wFTS, product, F*, V included)."""


def plan_robot(
    scenario: Scenario, robot_id: str, team: TeamPlanner | None = None
) -> RobotPlanReport:
    """Build the robot's planner and its plan from the start, timed; with ``team``, of its
    derived task in the team's allocation."""
    t0 = time.perf_counter()
    if team is not None:
        planner = team.planner(robot_id)
    else:
        planner = RobotPlanner.from_scenario(scenario, robot_id)
    plan = planner.plan()
    return RobotPlanReport(planner, plan, (time.perf_counter() - t0) * 1e3)


def _number(x: float) -> float | int:
    """Integral floats as ints (``41`` rather than ``41.0``), others rounded to 1e-9."""
    r = round(x, 9)
    return int(r) if r == int(r) else r


def robot_dict(scenario: Scenario, report: RobotPlanReport) -> dict[str, Any]:
    """The JSON object of one robot."""
    planner, plan = report.planner, report.plan
    return {
        "id": planner.robot_id,
        "task": planner.task.text,
        "start": scenario.robot(planner.robot_id).start,
        "nba": {"states": planner.nba.num_states, "edges": planner.nba.num_edges},
        "product": {"states": planner.product.num_states, "edges": planner.product.num_edges},
        "prefix": list(plan.prefix_regions),
        "suffix": list(plan.suffix_regions),
        "cost": {
            "prefix": _number(plan.cost.prefix),
            "suffix": _number(plan.cost.suffix),
            "total": _number(plan.cost.total),
        },
        "plan_ms": round(report.plan_ms, 3),
    }


def describe(scenario: Scenario, report: RobotPlanReport) -> str:
    """The text block of one robot."""
    planner, plan = report.planner, report.plan
    spec = scenario.robot(planner.robot_id)
    nba = planner.nba
    how = "counter automaton" if nba.method == "counter" else "Spot"
    cost = plan.cost
    lines = [
        f"{planner.robot_id}: task {planner.task.text}",
        f"  start      {spec.start}",
        f"  NBA        {nba.num_states} states, {nba.num_edges} edges ({how})",
        f"  product    {planner.product.num_states} states, {planner.product.num_edges} edges",
        f"  prefix     [{', '.join(plan.prefix_regions)}]",
        f"  suffix     [{', '.join(plan.suffix_regions)}]",
        f"  cost       prefix {_number(cost.prefix)} + gamma {_number(cost.gamma)} x suffix "
        f"{_number(cost.suffix)} = {_number(cost.total)}",
        f"  next       {plan.next_action}",
        f"  plan time  {report.plan_ms:.1f} ms",
    ]
    if not nba.stutter_invariant:
        lines.append("  note       the task is not stutter-invariant: each stay is a step")
    return "\n".join(lines)


def team_dict(team: TeamPlanner, reports: list[RobotPlanReport], ms: float) -> dict[str, Any]:
    """The ``team`` object of ``--json``: costs are the planners' (``estimate``: the
    allocation's tour estimates)."""
    alloc = team.baseline
    costs = [r.plan.cost.total for r in reports]
    return {
        "task": team.team.text,
        "safety": team.team.safety_text,
        "subtasks": [s.text for s in team.team.subtasks],
        "allocation": {r.planner.robot_id: r.planner.task.text for r in reports},
        "subtasks_of": {r: list(team.subtask_texts(alloc, r)) for r in team.robots},
        "cost": {
            "makespan": _number(max(costs, default=0.0)),
            "sum": _number(sum(costs)),
            "estimate": {"makespan": _number(alloc.makespan), "sum": _number(alloc.total)},
        },
        "allocate_ms": round(ms, 3),
    }


def describe_team(team: TeamPlanner, reports: list[RobotPlanReport], ms: float) -> str:
    """The team block of the text output."""
    d = team_dict(team, reports, ms)
    lines = [
        f"team: task {d['task']}",
        f"  safety     {d['safety'] or '-'} (every robot)",
        f"  subtasks   {', '.join(d['subtasks']) or '-'}",
        f"  allocation ({ms:.1f} ms): makespan {d['cost']['makespan']}, sum {d['cost']['sum']}",
    ]
    for robot, subtasks in d["subtasks_of"].items():
        lines.append(f"    {robot} -> {', '.join(subtasks) or '(nothing)'}")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    robots = [scenario.robot(args.robot)] if args.robot else list(scenario.robots)
    reports: list[RobotPlanReport] = []
    failures: list[str] = []
    team = None
    team_ms = 0.0
    if scenario.team is not None:
        t0 = time.perf_counter()
        try:
            team = TeamPlanner(scenario)
        except (TaskError, UnsatisfiableError) as exc:
            print(f"ltl-fleet plan: error: {exc}", file=sys.stderr)
            return 1
        team_ms = (time.perf_counter() - t0) * 1e3
    for spec in robots:
        try:
            reports.append(plan_robot(scenario, spec.id, team))
        except (TaskError, UnsatisfiableError) as exc:
            text = str(exc)
            failures.append(text if text.startswith("robot ") else f"robot {spec.id}: {text}")
    if args.json:
        if not failures:
            ws = scenario.workspace
            out = {
                "regions": {r: [_number(v) for v in ws.box(r)] for r in ws.regions},
                "robots": [robot_dict(scenario, r) for r in reports],
            }
            if team is not None:
                out["team"] = team_dict(team, reports, team_ms)
            print(json.dumps(out))
    else:
        planning = scenario.planning
        lanes = (
            f", keep_right {planning.keep_right:g} (right-hand traffic: a move off its lane "
            f"weighs {1.0 + planning.keep_right:g} times its length)"
            if planning.keep_right > 0.0
            else ""
        )
        print(f"scenario {scenario.name} ({scenario.source}), gamma {planning.gamma:g}{lanes}")
        if team is not None:
            print(describe_team(team, reports, team_ms))
        for report in reports:
            print(describe(scenario, report))
    for line in failures:
        print(f"ltl-fleet plan: error: {line}", file=sys.stderr)
    return 1 if failures else 0
