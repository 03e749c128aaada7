"""localTrajectory (thesis Algorithm 2) benchmark: latency and success with 1, 3 and 6 obstacles
in the sensing ball.

    python benchmarks/bench_replan.py [--quick] [--trials N] [--seed S]

Prints readable lines, then one JSON line with every figure.

Each trial takes a robot of a thesis scenario (exp1_local: ``[]<> R8 && []<> R20`` and
``[]<> R17 && []<> R21``; exp2_local: the three tasks with ``[] !R20``), a random live
belief (a random walk of region entries from its start that keeps ``V < inf``), a random
pose in that belief's region, and ``k`` obstacles placed uniformly in the annulus between
``safe_distance`` and ``R`` around the robot (inside the sensing ball, not already too close):
a mix of standing bodies, bodies predicted at constant velocity (robots up to 0.35 m/s,
people up to 1 m/s, `predicted_disc`), bodies with unknown future (`worst_case_disc`) and
higher-priority neighbours' timed trajectories (a straight 3 s motion at up to 0.35 m/s,
points every 0.1 s). The goal is the next region of the robot's plan. Timing is
``time.perf_counter`` around `LocalTrajectory.solve` only (the planner's tables are built
before); "success" is `ReplanStatus.FOUND`; "toward goal" is how much closer to the goal
region's centre the path's end is than its start [m]. Every trial is solved twice with the
same inputs and seed: with the scenario's ``goal_bias`` (0.1) and with 0 (the thesis'
uniform sampling), both with the shortcut on. ``1obs_success_by_model`` splits the
one-obstacle trials by obstacle model.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.planning.planner import RobotPlanner
from agents.replan.local_trajectory import LocalTrajectory, ReplanStatus
from agents.replan.obstacles import (
    MovingDisc,
    Obstacle,
    TimedTrajectory,
    predicted_disc,
    worst_case_disc,
)
from protocol.scenario import Scenario, load_scenario

SCENARIOS = ("exp1_local", "exp2_local")
OBSTACLE_COUNTS = (1, 3, 6)


def random_obstacles(
    rng: np.random.Generator, x: float, y: float, k: int, scenario: Scenario, t: float
) -> list[Obstacle]:
    """``k`` obstacles in the annulus ``[safe_distance, R]`` around ``(x, y)`` (module doc)."""
    robot = scenario.robots[0].params
    rp = scenario.replan
    lo, hi = robot.safe_distance, robot.sensing_radius
    out: list[Obstacle] = []
    for j in range(k):
        r = math.sqrt(rng.uniform(lo * lo, hi * hi))
        a = rng.uniform(0.0, 2.0 * math.pi)
        ox, oy = x + r * math.cos(a), y + r * math.sin(a)
        kind = int(rng.integers(4))
        human = bool(rng.integers(2))
        vmax = 1.0 if human else 0.35
        sp = rng.uniform(0.0, vmax)
        va = rng.uniform(0.0, 2.0 * math.pi)
        vx, vy = sp * math.cos(va), sp * math.sin(va)
        clearance = robot.safe_distance
        if kind == 0:
            out.append(MovingDisc(ox, oy, clearance, id=f"o{j}"))
        elif kind == 1:
            out.append(
                predicted_disc(
                    ox, oy, vx, vy, clearance, rp.prediction_horizon, rp.prediction_growth, f"o{j}"
                )
            )
        elif kind == 2:
            speed = scenario.safety.human_speed if human else scenario.safety.other_speed
            out.append(worst_case_disc(ox, oy, speed, clearance, rp.prediction_horizon, f"o{j}"))
        else:
            tvx, tvy = min(sp, 0.35) * math.cos(va), min(sp, 0.35) * math.sin(va)
            pts = tuple((t + 0.1 * i, ox + tvx * 0.1 * i, oy + tvy * 0.1 * i) for i in range(31))
            out.append(TimedTrajectory(pts, clearance, id=f"o{j}"))
    return out


def _kind(ob: Obstacle) -> str:
    if isinstance(ob, TimedTrajectory):
        return "trajectory"
    if ob.growth == 0.0:
        return "standing"
    return "predicted" if ob.vx or ob.vy else "worst_case"


def _summary(times: list[float], found: list[bool], samples: list[int], progress: list[float]):
    ms = np.asarray(times) * 1e3
    return {
        "trials": len(times),
        "p50_ms": round(float(np.percentile(ms, 50)), 3),
        "p99_ms": round(float(np.percentile(ms, 99)), 3),
        "max_ms": round(float(ms.max()), 3),
        "success": round(sum(found) / len(found), 4),
        "samples_median": int(statistics.median(samples)),
        "goal_progress_median_m": round(statistics.median(progress), 3) if progress else None,
    }


def run(trials: int, seed: int) -> dict[str, Any]:
    """Every trial's inputs are drawn once and solved with both sampling modes (paired)."""
    rng = np.random.default_rng(seed)
    cases = []
    for name in SCENARIOS:
        sc = load_scenario(name)
        for spec in sc.robots:
            planner = RobotPlanner.from_scenario(sc, spec.id)
            solvers = {
                mode: LocalTrajectory(
                    planner,
                    spec.params,
                    replace(sc.replan, goal_bias=bias),
                    theta_ref=sc.control.theta_goal,
                )
                for mode, bias in (("biased", sc.replan.goal_bias), ("uniform", 0.0))
            }
            cases.append((sc, planner, solvers))
    figures: dict[str, Any] = {}
    by_model: dict[str, list[bool]] = {}
    for k in OBSTACLE_COUNTS:
        rec = {m: ([], [], [], []) for m in ("biased", "uniform")}
        for trial in range(trials):
            sc, planner, solvers = cases[trial % len(cases)]
            belief = planner.random_live_walk(rng, int(rng.integers(0, 12)))
            bx0, by0, bx1, by1 = sc.workspace.box(belief.region)
            x = rng.uniform(bx0 + 0.05, bx1 - 0.05)
            y = rng.uniform(by0 + 0.05, by1 - 0.05)
            th = rng.uniform(-math.pi, math.pi)
            t = float(rng.uniform(0.0, 100.0))
            obstacles = random_obstacles(rng, x, y, k, sc, t)
            plan = planner.plan(belief)
            nxt = plan.prefix[0].region if plan.prefix else plan.suffix[0].region
            gx, gy = sc.workspace.center(nxt)
            seed_k = int(rng.integers(2**31))
            for mode, local in solvers.items():
                sub = np.random.default_rng(seed_k)
                t0 = time.perf_counter()
                res = local.solve((x, y, th), belief, obstacles, rng=sub, t=t, goal=(gx, gy))
                elapsed = time.perf_counter() - t0
                times, found, samples, progress = rec[mode]
                times.append(elapsed)
                ok = res.status is ReplanStatus.FOUND
                found.append(ok)
                samples.append(res.samples)
                if ok:
                    ex, ey, _ = res.path.end_pose
                    progress.append(math.hypot(gx - x, gy - y) - math.hypot(gx - ex, gy - ey))
                if k == 1 and mode == "biased":
                    by_model.setdefault(_kind(obstacles[0]), []).append(ok)
        for mode, (times, found, samples, progress) in rec.items():
            figures[f"{k}obs_{mode}"] = _summary(times, found, samples, progress)
    figures["1obs_success_by_model"] = {
        m: round(sum(v) / len(v), 4) for m, v in sorted(by_model.items())
    }
    return figures


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer trials (about 30 s)")
    ap.add_argument("--trials", type=int, default=None, help="trials per configuration")
    ap.add_argument("--seed", type=int, default=6)
    args = ap.parse_args()
    trials = args.trials or (240 if args.quick else 2000)
    t0 = time.perf_counter()
    figures = run(trials, args.seed)
    for key, f in figures.items():
        if "p50_ms" not in f:
            print(f"{key}: {f}")
            continue
        print(
            f"{key:>12}: p50 {f['p50_ms']:7.3f} ms  p99 {f['p99_ms']:7.3f} ms  "
            f"max {f['max_ms']:7.3f} ms  success {100 * f['success']:5.1f} %  "
            f"samples {f['samples_median']:4d}  toward goal {f['goal_progress_median_m']} m"
        )
    out = {
        "bench": "replan",
        "trials_per_config": trials,
        "cpus": os.cpu_count(),
        "wall_s": round(time.perf_counter() - t0, 2),
        "figures": figures,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
