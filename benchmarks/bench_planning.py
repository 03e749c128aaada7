"""Planning benchmarks: our planner against the naive P_MAS_TG planner, in the same run.

    python benchmarks/bench_planning.py [--quick] [--repeat N]

Prints readable lines, then one JSON line with every figure. Scenarios (built in memory):

* ``surveillance-RxC``: ``[]<> a && []<> b && [] !c`` on an R x C grid of 1 m cells, ``a``
  near the bottom-left corner, ``b`` near the top-right one, ``c`` on a wall across the
  middle column with a two-cell gap at the top; the robot starts in R1.
* ``goals10-50x50``: ``[]<> g0 && ... && []<> g9``, goals on random free cells (seed 7).

Timings are medians over ``--repeat`` runs [ms]; "end to end" is task parsing, the Büchi
automaton, the wFTS, the product, F*, V and the plan. The naive planner (networkx product
over all pairs, one Dijkstra per reachable accepting state) is timed the same way over 3
runs (1 with ``--quick``, which also skips it at 100 x 100). Incremental repair: random
blocks/unblocks at 100 x 100, each checked against a full rebuild.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from agents.planning import liveness
from agents.planning.errors import UnsatisfiableError
from agents.planning.incremental import PotentialField
from agents.planning.ltl import parse_task
from agents.planning.naive_planner import naive_plan
from agents.planning.plan import make_plan
from agents.planning.planner import RobotPlanner, task_propositions
from agents.planning.prefix_suffix import optimal_lasso
from agents.planning.product import build_product
from agents.planning.transition_system import build_transition_system
from agents.planning.translation import translate, translate_with_spot
from protocol.scenario import Scenario, load_scenario, parse_scenario


def surveillance(rows: int, cols: int) -> Scenario:
    """``[]<> a && []<> b && [] !c`` with a wall of ``c`` (see the module docstring)."""

    def name(r: int, c: int) -> str:
        return f"R{r * cols + c + 1}"

    labels: dict[str, list[str]] = {name(1, 1): ["a"], name(rows - 2, cols - 2): ["b"]}
    for r in range(rows - 3):
        labels.setdefault(name(r, cols // 2), []).append("c")
    doc = {
        "name": f"surveillance-{rows}x{cols}",
        "workspace": {"rows": rows, "cols": cols, "cell": 1.0, "labels": labels},
        "robots": [{"id": "r0", "start": "R1", "task": "[]<> a && []<> b && [] !c"}],
    }
    return parse_scenario(doc, doc["name"])


def goals(n_goals: int, rows: int, cols: int, seed: int = 7) -> Scenario:
    """``[]<> g0 && ... `` with goals on random distinct cells (never R1)."""
    rng = np.random.default_rng(seed)
    cells = rng.choice(np.arange(1, rows * cols), size=n_goals, replace=False)
    labels = {f"R{int(c) + 1}": [f"g{i}"] for i, c in enumerate(cells)}
    task = " && ".join(f"[]<> g{i}" for i in range(n_goals))
    doc = {
        "name": f"goals{n_goals}-{rows}x{cols}",
        "workspace": {"rows": rows, "cols": cols, "cell": 1.0, "labels": labels},
        "robots": [{"id": "r0", "start": "R1", "task": task}],
    }
    return parse_scenario(doc, doc["name"])


def median_ms(fn: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    """Median wall time [ms] of ``fn`` over ``repeat`` runs (after one warm-up) and its
    last result."""
    out = fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), out


def end_to_end(scenario: Scenario) -> tuple[RobotPlanner, Any]:
    planner = RobotPlanner.from_scenario(scenario, scenario.robots[0].id)
    return planner, planner.plan()


def stages(scenario: Scenario, repeat: int) -> dict[str, float]:
    """Median time of each stage [ms]."""
    spec = scenario.robots[0]
    out: dict[str, float] = {}
    out["parse"], task = median_ms(
        lambda: parse_task(spec.task, task_propositions(scenario)), repeat
    )
    out["nba"], nba = median_ms(lambda: translate(task), repeat)
    out["wfts"], ts = median_ms(lambda: build_transition_system(scenario), repeat)
    start = ts.state(spec.start)
    out["product"], product = median_ms(lambda: build_product(ts, nba, start), repeat)
    out["fstar_v"], field = median_ms(lambda: PotentialField(product), repeat)
    out["plan"], _ = median_ms(
        lambda: optimal_lasso(field, product.initial, scenario.planning.gamma), repeat
    )
    return out


def planning_case(
    scenario: Scenario, repeat: int, run_naive: bool, naive_repeat: int = 3
) -> dict[str, Any]:
    ms, (planner, plan) = median_ms(lambda: end_to_end(scenario), repeat)
    case: dict[str, Any] = {
        "case": scenario.name,
        "regions": len(scenario.workspace.regions),
        "nba": [planner.nba.num_states, planner.nba.num_edges],
        "product": [planner.product.num_states, planner.product.num_edges],
        "fstar": int(np.count_nonzero(planner.fstar)),
        "ours_ms": round(ms, 3),
        "ours_cost": plan.cost.total,
        "stages_ms": {k: round(v, 3) for k, v in stages(scenario, repeat).items()},
    }
    if run_naive:
        spec = scenario.robots[0]

        def naive_end_to_end() -> Any:
            task = parse_task(spec.task, task_propositions(scenario))
            ts = build_transition_system(scenario)
            return naive_plan(ts, task, ts.state(spec.start), scenario.planning.gamma)

        # A median on both sides; the naive planner is slow, so fewer runs of it.
        naive_ms, naive = median_ms(naive_end_to_end, naive_repeat)
        case.update(
            naive_ms=round(naive_ms, 1),
            naive_cost=naive.cost,
            naive_dijkstras=naive.dijkstras,
            naive_product=[naive.product_states, naive.product_edges],
            speedup=round(naive_ms / ms, 1),
        )
        if plan.cost.total > naive.cost + 1e-9:
            raise SystemExit(f"{scenario.name}: our cost {plan.cost.total} > naive {naive.cost}")
    return case


def translation_times(quick: bool) -> dict[str, Any]:
    out: dict[str, Any] = {"counter_ms": {}, "spot_ms": {}}
    props = [f"g{i}" for i in range(30)]
    for n in (10, 20, 30):
        task = parse_task(" && ".join(f"[]<> g{i}" for i in range(n)), props)
        ms, nba = median_ms(lambda task=task: translate(task), 5)
        out["counter_ms"][n] = [round(ms, 3), nba.num_states, nba.num_edges]
    for n in (2, 5, 8) if quick else (2, 5, 8, 10):
        task = parse_task(" && ".join(f"[]<> g{i}" for i in range(n)), props)
        ms, nba = median_ms(lambda task=task: translate_with_spot(task), 1)
        out["spot_ms"][n] = [round(ms, 3), nba.num_states, nba.num_edges]
    return out


def incremental_case(n: int, steps: int, seed: int) -> dict[str, Any]:
    """Random block/unblock sequence on an n x n surveillance grid, half of the blocks on
    the current plan, each repair checked against a full rebuild."""
    rng = np.random.default_rng(seed)
    scenario = surveillance(n, n)
    planner = RobotPlanner.from_scenario(scenario, "r0")
    belief = planner.initial_belief()
    plan = planner.plan(belief)
    gc.collect()  # drop the earlier cases' garbage (networkx graphs) before timing
    t0 = time.perf_counter()
    planner.field.prepare()  # one-time conversion to Python lists, else paid by repair 1
    prepare_ms = (time.perf_counter() - t0) * 1e3
    free = [r for r in scenario.workspace.free_regions if r != "R1"]
    blocked: list[str] = []
    repair_ms, plan_ms, full_ms, replans, fallbacks, unsat = [], [], [], 0, 0, 0
    for _ in range(steps):
        if blocked and (len(blocked) >= 6 or rng.random() < 0.4):
            region = blocked.pop(int(rng.integers(len(blocked))))
            t0 = time.perf_counter()
            rep = planner.unblock(region)
        else:
            on_plan = [s.region for s in plan.steps if s.region not in blocked] if plan else []
            pool = on_plan if on_plan and rng.random() < 0.5 else free
            region = pool[int(rng.integers(len(pool)))]
            if region in blocked or region == "R1":
                continue
            blocked.append(region)
            t0 = time.perf_counter()
            rep = planner.block(region)
        t1 = time.perf_counter()
        try:
            new_plan = planner.repair(plan, belief) if plan else planner.plan(belief)
        except UnsatisfiableError:  # a goal blocked in: no plan until it is freed
            new_plan = None
            unsat += 1
        t2 = time.perf_counter()
        repair_ms.append((t1 - t0) * 1e3)
        plan_ms.append((t2 - t1) * 1e3)
        replans += new_plan is not plan
        fallbacks += rep.full
        plan = new_plan
        t3 = time.perf_counter()
        fresh = planner.field.rebuilt()
        full_ms.append((time.perf_counter() - t3) * 1e3)
        same_v = np.array_equal(np.isinf(fresh.V), np.isinf(planner.V)) and np.allclose(
            np.nan_to_num(fresh.V, posinf=0), np.nan_to_num(planner.V, posinf=0)
        )
        if not (same_v and np.array_equal(fresh.fstar, planner.fstar)):
            raise SystemExit(f"incremental repair differs from a rebuild after {region}")
        if plan is not None:
            rebuilt_cost = optimal_lasso(fresh, planner.product.initial, planner.gamma).cost
            if abs(rebuilt_cost - plan.lasso.cost) > 1e-6:
                raise SystemExit(f"repaired plan cost {plan.lasso.cost} != rebuilt {rebuilt_cost}")

    def summary(xs: list[float]) -> dict[str, float]:
        return {
            "median": round(statistics.median(xs), 3),
            "p95": round(float(np.percentile(xs, 95)), 3),
            "max": round(max(xs), 3),
        }

    return {
        "grid": f"{n}x{n}",
        "prepare_ms": round(prepare_ms, 3),
        "changes": len(repair_ms),
        "repair_ms": summary(repair_ms),
        "plan_repair_ms": summary(plan_ms),
        "repair_and_plan_ms": summary([a + b for a, b in zip(repair_ms, plan_ms, strict=True)]),
        "full_rebuild_ms": summary(full_ms),
        "replans": replans,
        "unsatisfiable": unsat,
        "fallbacks": fallbacks,
    }


def queries(scenario: Scenario, repeat: int) -> dict[str, float]:
    """Per-call cost [µs] of the execution-time queries."""
    planner = RobotPlanner.from_scenario(scenario, scenario.robots[0].id)
    b0 = planner.initial_belief()
    region = planner.plan(b0).prefix[0].region if planner.plan(b0).prefix else b0.region
    b1 = planner.advance(b0, region)
    n = 200 * repeat

    def per_call(fn: Callable[[], Any]) -> float:
        fn()
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        return round((time.perf_counter() - t0) / n * 1e6, 2)

    product = planner.product
    current = planner.ts.state(b1.region, b1.load)
    groups = liveness.region_letters(product, int(planner.ts.load_of[current]))
    sources = [product.pid(current, s) for s in sorted(b1.states)]

    def cold_traps() -> None:  # the computation behind the cache
        table = liveness.live_table(product, planner.V)
        liveness.trap_mask(product, table, groups, current, b1.states)

    def cold_plan() -> None:  # the search behind the cache
        lasso = optimal_lasso(planner.field, sources, planner.gamma)
        make_plan(product, lasso, b1.states, planner.revision, planner.blocked)

    out = {
        "advance_us": per_call(lambda: planner.advance(b0, region)),
        "is_live_us": per_call(lambda: planner.is_live(region, b0)),
        "potential_us": per_call(lambda: planner.potential(region, b1.states)),
        "trap_mask_cold_us": per_call(cold_traps),
        "trap_mask_cached_us": per_call(lambda: planner.trap_mask(b1)),
        "replan_cached_us": per_call(lambda: planner.plan(b1)),
    }
    t0 = time.perf_counter()
    for _ in range(max(3, repeat)):
        cold_plan()
    out["replan_cold_us"] = round((time.perf_counter() - t0) / max(3, repeat) * 1e6, 1)
    return out


def thesis() -> list[dict[str, Any]]:
    out = []
    for name in ("exp1_local", "exp2_local", "exp3_hil_one"):
        scenario = load_scenario(name)
        for spec in scenario.robots:
            planner, plan = RobotPlanner.from_scenario(scenario, spec.id), None
            plan = planner.plan()
            spot = translate_with_spot(planner.task)
            out.append(
                {
                    "scenario": name,
                    "robot": spec.id,
                    "spot_nba": [spot.num_states, spot.num_edges],
                    "nba": [planner.nba.num_states, planner.nba.num_edges],
                    "cost": plan.cost.total,
                }
            )
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats, skip slow naive")
    parser.add_argument("--repeat", type=int, default=0, help="timing repeats (default 5/15)")
    args = parser.parse_args()
    repeat = args.repeat or (5 if args.quick else 15)
    figures: dict[str, Any] = {"repeat": repeat, "quick": args.quick}

    print("# planning: ours end to end vs the naive P_MAS_TG planner (median ms)")
    cases = []
    for scenario, naive in (
        (surveillance(5, 6), True),
        (surveillance(50, 50), True),
        (surveillance(100, 100), not args.quick),
        (goals(10, 50, 50), True),
    ):
        case = planning_case(scenario, repeat, naive, 1 if args.quick else 3)
        cases.append(case)
        line = (
            f"{case['case']:<22} product {case['product'][0]:>6} states {case['product'][1]:>7} "
            f"edges  ours {case['ours_ms']:8.2f} ms  cost {case['ours_cost']:g}"
        )
        if "naive_ms" in case:
            line += (
                f"  | naive {case['naive_ms']:9.1f} ms ({case['naive_dijkstras']} searches) "
                f"cost {case['naive_cost']:g}  speed-up {case['speedup']}x"
            )
        print(line)
        print("    stages ms: " + ", ".join(f"{k} {v}" for k, v in case["stages_ms"].items()))
    figures["planning"] = cases

    print("# LTL -> NBA (ms, states, edges)")
    figures["translation"] = translation_times(args.quick)
    for kind, rows in figures["translation"].items():
        print(f"    {kind}: " + ", ".join(f"{k} goals {v}" for k, v in rows.items()))

    print("# incremental block/unblock at 100x100 (ms)")
    inc = incremental_case(100, 20 if args.quick else 60, seed=3)
    figures["incremental"] = inc
    print(
        f"    one-time prepare {inc['prepare_ms']} ms; {inc['changes']} changes: F*+V repair "
        f"{inc['repair_ms']}, plan repair "
        f"{inc['plan_repair_ms']} ({inc['replans']} replans), both {inc['repair_and_plan_ms']}, "
        f"full rebuild of F*+V "
        f"{inc['full_rebuild_ms']}, fallbacks {inc['fallbacks']}; all equal to a rebuild"
    )

    print("# execution-time queries (µs per call)")
    figures["queries"] = {}
    for scenario in (load_scenario("exp1_local"), surveillance(100, 100)):
        q = queries(scenario, 2 if args.quick else 5)
        figures["queries"][scenario.name] = q
        print(f"    {scenario.name}: " + ", ".join(f"{k} {v}" for k, v in q.items()))

    print("# thesis tasks: NBA (Spot) / NBA (ours) / plan cost")
    figures["thesis"] = thesis()
    for t in figures["thesis"]:
        print(
            f"    {t['scenario']:<13} {t['robot']}: Spot {t['spot_nba']}, ours {t['nba']}, "
            f"cost {t['cost']:g}"
        )
    big = next(c for c in cases if c["case"] == "surveillance-100x100")
    mid = next(c for c in cases if c["case"] == "surveillance-50x50")
    figures["targets"] = {
        "e2e_100x100_ms": big["ours_ms"],
        "e2e_100x100_under_150ms": big["ours_ms"] < 150,
        "speedup_50x50": mid.get("speedup"),
        "speedup_50x50_at_least_100x": (mid.get("speedup") or 0) >= 100,
        "repair_100x100_median_ms": inc["repair_ms"]["median"],
        "repair_100x100_max_ms": inc["repair_ms"]["max"],
        "repair_100x100_under_5ms": inc["repair_ms"]["max"] < 5,
        "translation_30_goals_ms": figures["translation"]["counter_ms"][30][0],
    }
    print(json.dumps(figures, default=lambda o: o if not isinstance(o, float) else round(o, 6)))
    return 0 if all(math.isfinite(c["ours_ms"]) for c in cases) else 1


if __name__ == "__main__":
    raise SystemExit(main())
