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
from protocol.scenario import Scenario, load_scenario

__all__ = ["RobotPlanReport", "configure", "main", "plan_robot"]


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


def plan_robot(scenario: Scenario, robot_id: str) -> RobotPlanReport:
    """Build the robot's planner and its plan from the start, timed."""
    t0 = time.perf_counter()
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


def main(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    robots = [scenario.robot(args.robot)] if args.robot else list(scenario.robots)
    reports: list[RobotPlanReport] = []
    failures: list[str] = []
    for spec in robots:
        try:
            reports.append(plan_robot(scenario, spec.id))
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
            print(json.dumps(out))
    else:
        print(f"scenario {scenario.name} ({scenario.source}), gamma {scenario.planning.gamma:g}")
        for report in reports:
            print(describe(scenario, report))
    for line in failures:
        print(f"ltl-fleet plan: error: {line}", file=sys.stderr)
    return 1 if failures else 0
