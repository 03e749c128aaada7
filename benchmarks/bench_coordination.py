"""Coordination benchmark: the encounter suite, safe and live (issue 14).

    python benchmarks/bench_coordination.py [--quick] [--scenarios NAME,...] [--no-distributed]
                                            [--seeds N] [--runs N] [--keep DIR]
                                            [--jitter N]

For every scenario of ``scenarios/encounters/`` (or those named):

* **lockstep**: the whole run in one process (`fleet.lockstep`), deterministic;
* **alone**: each robot alone (no other robot, no people) in lockstep, the same duration;
  with lanes (``planning.keep_right``), also alone on the shortest routes, the lane-free
  robot: the lanes' own cost, which the efficiency against the first does not show; with
  people and more than one robot, also each robot alone among the people: what evading
  people who do not stop for robots costs a robot by itself, apart from what the other
  robots cost it (the efficiency against the first counts both);
* **distributed**: ``ltl-fleet run SCENARIO --speed 1`` (router, simulator, recorder, one
  agent process per robot, in real time), unless ``--no-distributed``;

and prints per scenario: collisions, least distances (robot-robot, robot-human), goal
entries with others and alone, the **efficiency** (goal entries with others / alone, summed
over the robots; the distributed run's too, and its ratio to the lockstep one), the longest
stall with nobody in reach, stops by reason, and for the distributed run what it achieved
(real-time factor, late ticks). For the swaps and the crossing, side by side in the same
run: **ORCA** (`pyrvo`, the RVO2 library: goal reaching only, ORCA has no task) from the
same starts to the same goals at the robots' speed, with the walls as obstacles: success
within the scenario's duration, makespan, least distance (from the exact starts, and from
starts moved by up to 1 cm, which breaks ORCA's symmetric deadlocks); and the optimal
makespan of the grid version from a multi-agent path-finding solver (`cbs-mapf`,
conflict-based search: moves between neighbouring cells, no two robots in one cell or
swapping cells), converted at the robots' speed, as the lower bound. Our makespan is the
time by which every robot has entered its goal (first leg of the crossing's shuttles).
``--quick`` runs 60 s of each.

These runs are chaotic: one seed (`sim.seed`: the people's walks, the robots' random
streams, the slip) is one trajectory: the communication-free crossing served 10 to 18 of
its 28 goal entries over seeds 0-3.
``--seeds N`` runs the lockstep and alone runs at the scenario's seed and the N - 1 after
it and reports the mean efficiency beside the shipped seed's; ``--runs N`` makes N
distributed runs, the k-th at the k-th of those seeds (round robin), and the
distributed/lockstep ratio is of the distributed runs' mean efficiency over the lockstep
runs' at the same seeds (each distributed run is another trajectory still: the processes'
timing differs from run to run). The distributed runs start the packages this script
imported, as the lockstep runs use (`fleet.processes.ltl_fleet_argv`). ``--jitter N``
adds N lockstep runs with the distributed timing (`fleet.lockstep.Jitter`: each agent its
own tick phase, commands in effect a little after the tick), the k-th at the k-th seed
(round robin) with jitter seed k: reproducible runs of the states only distributed runs
otherwise reach (collisions, least distances, efficiency and its ratio to lockstep).

The last line is one JSON object with every figure. Needs the ``bench`` extra
(``pip install '.[bench]'``: pyrvo, cbs-mapf).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fleet.lockstep import Jitter, LockstepRun  # noqa: E402
from fleet.metrics import RunMetrics  # noqa: E402
from fleet.processes import ltl_fleet_argv  # noqa: E402
from fleet.report import task_monitor_factory  # noqa: E402
from fleet.scene import task_goals  # noqa: E402
from protocol.messages import Event  # noqa: E402
from protocol.scenario import Scenario, load_scenario, shipped_scenarios  # noqa: E402

MAKESPAN_SUITES = ("swap", "crossing")
"""scenario names whose robots have one goal each to reach first: ORCA and MAPF compare"""


def lockstep(
    scenario: Scenario, seconds: float, jitter: Jitter | None = None
) -> tuple[dict, dict[str, float]]:
    """The run's summary and, per robot, when it first entered its first goal [s]."""
    run = LockstepRun(scenario, jitter=jitter)
    metrics = RunMetrics(scenario, task_monitor_factory())
    firsts = {r.id: task_goals(r.task, scenario.workspace.regions)[0] for r in scenario.robots}
    reached: dict[str, float] = {}

    def sink(key, message):
        metrics.feed(key, message, run.world.t)
        if isinstance(message, Event) and message.kind == "task":
            rid = message.source
            if message.data.get("entered") == firsts.get(rid) and rid not in reached:
                reached[rid] = message.t

    while run.world.t < seconds - 1e-9:
        run.step(sink)
    return metrics.summary(), reached


def reseeded(scenario: Scenario, seed: int) -> Scenario:
    """``scenario`` with ``sim.seed`` = ``seed``."""
    return replace(scenario, sim=replace(scenario.sim, seed=seed))


def alone(scenario: Scenario, robot: str, people: bool = False) -> Scenario:
    """``scenario`` with ``robot`` its only robot, and no people unless ``people``."""
    return replace(
        scenario,
        robots=tuple(r for r in scenario.robots if r.id == robot),
        humans=scenario.humans if people else (),
    )


def distributed(name: str, seconds: float, seed: int, keep: Path | None = None) -> dict:
    """The summary of ``ltl-fleet run`` of ``name`` at ``seed``, in real time ({} if the run
    wrote none). It runs the packages this process imported (`ltl_fleet_argv`), the same
    code as the lockstep runs. ``keep``: the run's directory (recording, logs, summary),
    kept; else a temporary one."""
    with tempfile.TemporaryDirectory(prefix="bench-coord-") as tmp:
        out = Path(tmp) if keep is None else keep
        cmd = [
            *ltl_fleet_argv(), "run", name, "--speed", "1", "--duration", str(seconds),
            "--seed", str(seed), "--out", str(out), "--quiet",
        ]  # fmt: skip
        subprocess.run(cmd, capture_output=True, text=True, timeout=seconds * 4 + 120)
        path = out / "summary.json"
        return json.loads(path.read_text()) if path.is_file() else {}


def orca(scenario: Scenario, seconds: float, jitter: float = 0.0) -> dict:
    """ORCA from the robots' starts to their first goals (centres), at ``v_max``; ``jitter``
    [m]: starts moved by up to that much (seeded), to break ORCA's exact symmetries as real
    robots never start on the exact centre."""
    import numpy as np
    import pyrvo

    rng = np.random.default_rng(0)
    ws = scenario.workspace
    params = scenario.robots[0].params
    dt = 0.1
    sim = pyrvo.RVOSimulator(dt, 2.0, 10, 2.0, 1.0, params.safe_distance / 2, params.v_max)
    xmin, ymin, xmax, ymax = ws.bounds
    boxes = [ws.box(r) for r in ws.blocked]
    pad = 1.0  # the boundary: four blocks just outside it
    boxes += [
        (xmin - pad, ymin - pad, xmin, ymax + pad),
        (xmax, ymin - pad, xmax + pad, ymax + pad),
        (xmin, ymin - pad, xmax, ymin),
        (xmin, ymax, xmax, ymax + pad),
    ]
    for x0, y0, x1, y1 in boxes:  # counter-clockwise
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        sim.add_obstacle([[x, y] for x, y in corners])
    sim.process_obstacles()
    goals = []
    for r in scenario.robots:
        x, y = ws.center(r.start)
        dx, dy = rng.uniform(-jitter, jitter, 2) if jitter else (0.0, 0.0)
        sim.add_agent([x + float(dx), y + float(dy)])
        goals.append(ws.center(task_goals(r.task, ws.regions)[0]))
    arrived: dict[int, float] = {}
    least = math.inf
    t = 0.0
    n = len(goals)
    while t < seconds and len(arrived) < n:
        for i, (gx, gy) in enumerate(goals):
            px, py = sim.get_agent_position(i).to_tuple()
            dx, dy = gx - px, gy - py
            d = math.hypot(dx, dy)
            if d < 0.1:
                arrived.setdefault(i, t)
                sim.set_agent_pref_velocity(i, [0.0, 0.0])
            else:
                s = min(params.v_max, d / dt) / d
                sim.set_agent_pref_velocity(i, [dx * s, dy * s])
        sim.do_step()
        t += dt
        pos = [sim.get_agent_position(i).to_tuple() for i in range(n)]
        for i in range(n):
            for j in range(i + 1, n):
                least = min(least, math.dist(pos[i], pos[j]))
    return {
        "success": len(arrived) == n,
        "arrived": len(arrived),
        "makespan_s": round(max(arrived.values()), 1) if len(arrived) == n else None,
        "least_distance": round(least, 3),
    }


def mapf_makespan(scenario: Scenario) -> float | None:
    """[s] the optimal makespan of the grid version (conflict-based search over the free
    cells, one cell per step at ``cell / v_max``); None when the solver finds none."""
    from cbs_mapf.agent import Agent
    from cbs_mapf.planner import Planner

    ws = scenario.workspace
    g = 10  # cbs-mapf's integer grid: one workspace cell is g units
    free = set(ws.free_regions)

    def at(region: str) -> tuple[int, int]:  # one cell in from the origin: its hashes want >= 0
        row, col = ws.cell_of(region)
        return ((col + 1) * g, (row + 1) * g)

    static = [(c * g, r * g) for r in range(ws.rows + 2) for c in range(ws.cols + 2)]
    static = [p for p in static if not any(p == at(f) for f in free)]
    planner = Planner(g, g // 2 - 1, static)
    starts = [at(r.start) for r in scenario.robots]
    goals = [at(task_goals(r.task, ws.regions)[0]) for r in scenario.robots]
    paths = planner.plan(
        starts, goals, assign=lambda s, e: [Agent(a, b) for a, b in zip(s, e, strict=True)],
        max_process=1,
    )  # fmt: skip
    if len(paths) == 0:
        return None
    steps = max(len(p) - 1 for p in paths)
    return round(steps * ws.cell / scenario.robots[0].params.v_max, 1)


def mean(values: list[float | None]) -> float | None:
    """The mean of ``values``, None when any is None (a run that produced no summary)."""
    if not values or any(v is None for v in values):
        return None
    return round(sum(values) / len(values), 3)


def efficiency(summary: dict, alone_entries: dict[str, int]) -> float | None:
    """The run's goal entries over ``alone_entries``, summed over the robots; None without a
    summary."""
    if not summary:
        return None
    return entries_ratio(
        {k: r["goal_entries"] for k, r in summary["robots"].items()}, alone_entries
    )


def entries_ratio(entries: dict[str, int], alone_entries: dict[str, int]) -> float | None:
    """Goal entries over ``alone_entries``, summed over the robots (None if those are 0)."""
    total = sum(alone_entries.values())
    return round(sum(entries.values()) / total, 3) if total else None


def row(summary: dict) -> dict:
    """The figures of one run's summary."""
    robots = summary.get("robots", {})
    stops: dict[str, int] = {}
    for r in robots.values():
        for k, v in r["stops"].items():
            stops[k] = stops.get(k, 0) + v
    return {
        "collisions": summary.get("collisions"),
        "least_distance": summary.get("min_distance"),
        "goal_entries": {rid: r["goal_entries"] for rid, r in robots.items()},
        "longest_stall_s": max((r["longest_stall_s"] for r in robots.values()), default=None),
        "stops": stops,
        "timing": summary.get("timing"),
    }


def shortest_routes(scenario: Scenario) -> Scenario:
    """``scenario`` without its lanes (``planning.keep_right`` 0): the shortest routes."""
    return replace(scenario, planning=replace(scenario.planning, keep_right=0.0))


def alone_goal_entries(scenario: Scenario, seconds: float, people: bool = False) -> dict[str, int]:
    """Each robot's goal entries in ``seconds`` alone (no other robot; no people unless
    ``people``)."""
    return {
        r.id: lockstep(alone(scenario, r.id, people), seconds)[0]["robots"][r.id]["goal_entries"]
        for r in scenario.robots
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="60 s of each scenario")
    ap.add_argument("--scenarios", default=None, help="comma-separated names (default: all)")
    ap.add_argument("--no-distributed", action="store_true", help="lockstep and alone only")
    ap.add_argument("--seeds", type=int, default=1, help="lockstep seeds from the shipped one")
    ap.add_argument("--runs", type=int, default=1, help="distributed runs of each scenario")
    ap.add_argument(
        "--jitter", type=int, default=0, help="lockstep runs with the distributed timing"
    )
    ap.add_argument(
        "--keep",
        type=Path,
        default=None,
        help="keep each distributed run's directory (run.mcap, logs) under this one",
    )
    args = ap.parse_args()
    names = args.scenarios.split(",") if args.scenarios else list(shipped_scenarios("encounters"))
    figures: dict[str, dict] = {}
    for name in names:
        scenario = load_scenario(name)
        seconds = 60.0 if args.quick else scenario.duration
        t0 = time.perf_counter()
        summary, reached = lockstep(scenario, seconds)
        wall = time.perf_counter() - t0
        alone_entries = alone_goal_entries(scenario, seconds)
        fig = {"seconds": seconds, "lockstep": row(summary) | {"wall_s": round(wall, 1)}}
        fig["alone_goal_entries"] = alone_entries
        fig["efficiency_lockstep"] = efficiency(summary, alone_entries)
        seeds = [scenario.sim.seed + k for k in range(args.seeds)]
        per_seed, alone_at = [fig["efficiency_lockstep"]], {seeds[0]: alone_entries}
        summaries = [summary]
        for seed in seeds[1:]:
            other = reseeded(scenario, seed)
            alone_at[seed] = alone_goal_entries(other, seconds)
            summaries.append(lockstep(other, seconds)[0])
            per_seed.append(efficiency(summaries[-1], alone_at[seed]))
        fig["efficiency_lockstep_seeds"] = per_seed
        fig["efficiency_lockstep_mean"] = mean(per_seed)
        if scenario.planning.keep_right > 0.0:
            # Lanes slow a robot alone down (a longer route): the fleet's entries against
            # the lane-free robot alone say whether they paid for that.
            shortest = shortest_routes(scenario)
            fig["alone_shortest_goal_entries"] = alone_goal_entries(shortest, seconds)
            fig["efficiency_lockstep_vs_shortest"] = efficiency(
                summary, fig["alone_shortest_goal_entries"]
            )
        if scenario.humans and len(scenario.robots) > 1:
            # People who do not stop for robots slow a robot down by themselves: the fleet's
            # entries against each robot alone among them are what the other robots cost.
            among = [alone_goal_entries(reseeded(scenario, seed), seconds, True) for seed in seeds]
            fig["alone_among_people_goal_entries"] = among[0]
            fig["efficiency_alone_among_people_mean"] = mean(
                [entries_ratio(a, alone_at[seed]) for a, seed in zip(among, seeds, strict=True)]
            )
            fig["efficiency_lockstep_vs_among_people_mean"] = mean(
                [efficiency(su, a) for su, a in zip(summaries, among, strict=True)]
            )
        stem = name.split("/")[-1]
        if args.jitter:
            at = [k % args.seeds for k in range(args.jitter)]
            jittered = [
                lockstep(reseeded(scenario, seeds[k]), seconds, Jitter(i))[0]
                for i, k in enumerate(at)
            ]
            fig["jittered_seeds"] = [seeds[k] for k in at]
            fig["jittered"] = [row(j) for j in jittered]
            fig["efficiency_jittered_runs"] = [
                efficiency(j, alone_at[seeds[k]]) for j, k in zip(jittered, at, strict=True)
            ]
            fig["efficiency_jittered"] = mean(fig["efficiency_jittered_runs"])
            e_l = mean([per_seed[k] for k in at])
            e_j = fig["efficiency_jittered"]
            fig["jittered_over_lockstep"] = round(e_j / e_l, 3) if e_l and e_j else None
        if not args.no_distributed:
            # Run k at the k-th lockstep seed (round robin): the ratio compares the same
            # seeds, so it measures what running as processes in real time changes.
            at = [k % args.seeds for k in range(args.runs)]
            runs = [
                distributed(
                    name, seconds, seeds[k],
                    None if args.keep is None else args.keep / f"{stem}-seed{seeds[k]}-run{i}",
                )
                for i, k in enumerate(at)
            ]  # fmt: skip
            fig["distributed_seeds"] = [seeds[k] for k in at]
            fig["distributed"] = [row(d) for d in runs]
            fig["efficiency_distributed_runs"] = [
                efficiency(d, alone_at[seeds[k]]) for d, k in zip(runs, at, strict=True)
            ]
            fig["efficiency_distributed"] = mean(fig["efficiency_distributed_runs"])
            e_l, e_d = mean([per_seed[k] for k in at]), fig["efficiency_distributed"]
            fig["efficiency_lockstep_at_distributed_seeds"] = e_l
            fig["distributed_over_lockstep"] = round(e_d / e_l, 3) if e_l and e_d else None
        if any(stem.startswith(s) for s in MAKESPAN_SUITES):
            n = len(scenario.robots)
            fig["makespan_s"] = round(max(reached.values()), 1) if len(reached) == n else None
            fig["orca"] = orca(scenario, seconds)
            fig["orca_jittered"] = orca(scenario, seconds, jitter=0.01)
            fig["mapf_makespan_s"] = mapf_makespan(scenario)
        figures[name] = fig
        lk = fig["lockstep"]
        line = (
            f"{name:34s} eff {fig['efficiency_lockstep']} (mean of {args.seeds} seeds "
            f"{fig['efficiency_lockstep_mean']}; distributed {fig.get('efficiency_distributed')}"
            f", ratio {fig.get('distributed_over_lockstep')}) coll {lk['collisions']}"
            f"/{[d['collisions'] for d in fig.get('distributed', [])]} stall "
            f"{lk['longest_stall_s']} s"
        )
        if "efficiency_lockstep_vs_shortest" in fig:
            line += f" | vs lane-free alone {fig['efficiency_lockstep_vs_shortest']}"
        if "efficiency_lockstep_vs_among_people_mean" in fig:
            vs_among = fig["efficiency_lockstep_vs_among_people_mean"]
            line += (
                f" | mean vs alone among the people {vs_among} (alone among them: "
                f"{fig['efficiency_alone_among_people_mean']} of alone)"
            )
        if args.jitter:
            hits = [j["collisions"] for j in fig["jittered"]]
            line += (
                f" | jittered eff {fig['efficiency_jittered']} (ratio "
                f"{fig['jittered_over_lockstep']}) coll {hits}"
            )
        if "orca" in fig:
            line += (
                f" | makespan ours {fig['makespan_s']} s, ORCA {fig['orca']['makespan_s']} s "
                f"({fig['orca']['arrived']}/{len(scenario.robots)} arrived; starts moved 1 cm: "
                f"{fig['orca_jittered']['arrived']} in {fig['orca_jittered']['makespan_s']} s), "
                f"MAPF optimum {fig['mapf_makespan_s']} s"
            )
        print(line, flush=True)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
