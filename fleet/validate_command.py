"""``ltl-fleet validate SCENARIO``: check a scenario file and print what was understood.

Beyond the schema (`protocol.scenario`), it parses every robot's LTL task against the
scenario's propositions and every scripted operator's teleop file, so a typo in a formula or
a script line is reported before anything runs, naming the field or the file and line. It
warns (standard error; the exit status stays 0) of every robot a person who does not stop
for robots can walk into whatever the robot does (`protocol.outpacing`)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

from agents.control.mpc import check_drivable
from agents.planning.errors import TaskError
from agents.planning.ltl import parse_task
from agents.planning.planner import task_propositions
from agents.planning.team.team_planner import team_task
from hil.script import load_script
from protocol.outpacing import outpaced
from protocol.scenario import HumanSpec, Scenario, ScenarioError, load_scenario


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario file, or the name of a shipped one (exp1_local)")
    parser.add_argument("--json", action="store_true", help="print the parsed scenario as JSON")


def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {
            f.name: _jsonable(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if not f.name.startswith("_")
        }
    if isinstance(value, (tuple, list, frozenset, set)):
        items = [_jsonable(v) for v in value]
        return sorted(items) if isinstance(value, (frozenset, set)) else items
    if isinstance(value, dict) or hasattr(value, "items"):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, Path):
        return str(value)
    return value


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The parsed scenario as plain JSON-able data."""
    return _jsonable(scenario)


def describe(scenario: Scenario) -> str:
    """A readable summary: grid map (top row first), robots, humans, parameters."""
    ws = scenario.workspace
    xmin, ymin, xmax, ymax = ws.bounds
    lines = [
        f"scenario {scenario.name} ({scenario.source})",
        f"  namespace {scenario.namespace}, duration {scenario.duration:g} s, "
        f"coordination {scenario.coordination}",
        f"  workspace {ws.rows} x {ws.cols} regions of {ws.cell:g} m; origin at the centre of "
        f"{ws.origin}; x in [{xmin:g}, {xmax:g}] m, y in [{ymin:g}, {ymax:g}] m",
        "  map (top row = largest y; ## = blocked; * = a robot's start):",
    ]
    starts = {r.start for r in scenario.robots}
    width = max(len(n) for n in ws.regions) + 1
    for row in reversed(range(ws.rows)):
        cells = []
        for col in range(ws.cols):
            name = ws.name_at(row, col)
            shown = "#" * (width - 1) if name in ws.blocked else name
            cells.append((shown + ("*" if name in starts else "")).ljust(width))
        lines.append("    " + " ".join(cells).rstrip())
    if ws.labels:
        lines.append("  labels: " + ", ".join(f"{r}: {list(p)}" for r, p in ws.labels.items()))
    if scenario.actions is not None:
        acts = ", ".join(
            f"{a.name} at {a.region} ({a.from_state} -> {a.to_state})"
            for a in scenario.actions.actions
        )
        lines.append(f"  actions (initial {scenario.actions.initial}): {acts}")
    lines.append("  robots:")
    for r in scenario.robots:
        x, y = ws.center(r.start)
        p = r.params
        lines.append(
            f"    {r.id:<10} start {r.start:<4} ({x:+.2f}, {y:+.2f})  priority {r.priority}  "
            f"task {r.task}"
        )
        lines.append(
            f"    {'':<10} v_max {p.v_max:g} m/s, w_max {p.w_max:g} rad/s, "
            f"sensing {p.sensing_radius:g} m, safe {p.safe_distance:g} m, "
            f"radius {p.radius:g} m, footprint {p.footprint:g} m"
        )
    for h in scenario.humans:
        lines.append(f"  human {h.id}: radius {h.radius:g} m, {_walk(h)}")
    for t in scenario.teleop:
        lines.append(f"  teleop {t.robot}: script {t.script}")
    if scenario.team is not None:
        lines.append(
            f"  team task {scenario.team.task} (re-allocated after "
            f"{scenario.team.reallocate_after:g} s out)"
        )
    return "\n".join(lines)


def check_semantics(scenario: Scenario) -> None:
    """Tasks parse over the scenario's propositions, teleop scripts parse and the robots can
    drive its plans (`check_drivable`); the first problem is raised as a `ScenarioError`
    naming the field (or the script's file:line)."""
    check_drivable(scenario)
    props = task_propositions(scenario)
    for i, robot in enumerate(scenario.robots):
        try:
            parse_task(robot.task, props)
        except TaskError as exc:
            raise ScenarioError(scenario.source, f"robots[{i}].task", str(exc)) from None
    if scenario.team is not None:
        try:
            team_task(scenario)
        except TaskError as exc:
            raise ScenarioError(scenario.source, "team.task", str(exc)) from None
    for teleop in scenario.teleop:
        load_script(teleop.script, scenario.hil.v_max, scenario.hil.w_max)


def main(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    check_semantics(scenario)
    if args.json:
        print(json.dumps(scenario_to_dict(scenario), indent=2))
    else:
        print(describe(scenario))
    for pair in outpaced(scenario):
        print(f"warning: {scenario.source}: {pair.message()}", file=sys.stderr)
    return 0


def _walk(h: HumanSpec) -> str:
    """How a scenario's person moves, in words: a path, a random walk or the crowd."""
    if h.path:
        return f"path of {len(h.path)} points, {h.path[0][2]:g}..{h.path[-1][2]:g} s"
    if h.social_force is not None:
        sf = h.social_force
        robots = "avoids robots" if sf.avoid_robots else "does not yield to robots"
        return f"social-force walk {' -> '.join(sf.goals)} at {sf.speed:g} m/s, {robots}"
    rw = h.random_walk
    manner = "polite" if rw.yields else "oblivious"
    return f"{manner} random walk at {rw.speed:g} m/s (seed {rw.seed})"
