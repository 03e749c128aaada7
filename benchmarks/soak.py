"""Soak and load runs (issue 9), by hand:

    python benchmarks/soak.py lockstep [--minutes 30]          # exp2_commfree + walkers
    python benchmarks/soak.py distributed [--minutes 5] [--robots 10]

``lockstep``: thesis experiment 2.2 with two people walking at random, for ``--minutes`` of
simulated time in one process (cores + world + metrics, no recording), sampling the
process's resident memory every simulated minute. ``distributed``: ``--robots`` agent
processes on a 10 x 10 grid (as `benchmarks/bench_runtime.py`), the simulator at real time
and the router, sampling every process's resident memory every 10 s.

Both report collisions, violations, restarts (a process that died), and memory growth after
warm-up (the first fifth of the run): ``(max RSS after warm-up - RSS at warm-up) / RSS at
warm-up``; pass means no collision, no violation, no restart, growth under 10 %. Last line:
one JSON object.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.bench_runtime import fleet_scenario  # noqa: E402
from fleet.lockstep import LockstepRun  # noqa: E402
from fleet.metrics import RunMetrics  # noqa: E402
from fleet.processes import ChildProcesses, free_port, ltl_fleet_argv  # noqa: E402
from fleet.report import task_monitor_factory  # noqa: E402
from protocol.scenario import parse_scenario, resolve_scenario_path  # noqa: E402


def rss_mb(pid: int | str = "self") -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def growth(samples: list[float]) -> float:
    """Relative growth after warm-up (the first fifth of the samples)."""
    if len(samples) < 5:
        return 0.0
    base = samples[len(samples) // 5]
    return (max(samples[len(samples) // 5 :]) - base) / base


def lockstep(minutes: float) -> dict:
    doc = yaml.safe_load(resolve_scenario_path("exp2_commfree").read_text())
    doc["name"] = "exp2-commfree-walkers"
    doc["humans"] = [
        {"id": "walker0", "radius": 0.25, "random_walk": {"speed": 0.5, "seed": 11}},
        {"id": "walker1", "radius": 0.25, "random_walk": {"speed": 0.6, "seed": 12}},
    ]
    scenario = parse_scenario(doc, "exp2_commfree+walkers")
    run = LockstepRun(scenario)
    metrics = RunMetrics(scenario, task_monitor_factory())
    memory: list[float] = []
    duration = minutes * 60.0
    t0 = time.perf_counter()
    next_sample = 0.0
    while run.world.t < duration:
        run.step(metrics.feed)
        if run.world.t >= next_sample:
            next_sample += 60.0
            gc.collect()
            memory.append(rss_mb() or 0.0)
    wall = time.perf_counter() - t0
    summary = metrics.summary()
    return {
        "sim_minutes": minutes,
        "wall_s": round(wall, 1),
        "collisions": summary["collisions"],
        "violations": sum(r["violations"] for r in summary["robots"].values()),
        "conflicts": sum(r["conflicts"] for r in summary["robots"].values()),
        "deadlocks": sum(r["deadlocks"] for r in summary["robots"].values()),
        "visits": {rid: r["visits"] for rid, r in summary["robots"].items()},
        "rss_mb_first_last": [round(memory[0], 1), round(memory[-1], 1)],
        "memory_growth": round(growth(memory), 4),
    }


def distributed(minutes: float, robots: int) -> dict:
    seconds = minutes * 60.0
    with tempfile.TemporaryDirectory(prefix="ltl-soak-") as tmp:
        path = Path(tmp) / "fleet.yaml"
        path.write_text(yaml.safe_dump(fleet_scenario(robots, seconds)))
        children = ChildProcesses(Path(tmp))
        cli = ltl_fleet_argv()
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        bus = ["--connect", endpoint]
        s = str(path)
        names = [f"r{i}" for i in range(robots)]
        memory: dict[str, list[float]] = {n: [] for n in [*names, "sim", "router"]}
        recording = Path(tmp) / "soak.mcap"
        try:
            children.start("router", [*cli, "router", "--listen", endpoint])
            children.wait_ready("router", "router listening on", 30)
            children.start(
                "recorder", [*cli, "record", "--scenario", s, "-o", str(recording), *bus]
            )
            children.wait_ready("recorder", "recording", 30)
            for n in names:
                children.start(n, [*cli, "agent", "--scenario", s, "--robot", n, *bus])
            children.start("sim", [*cli, "sim", "--scenario", s, "--duration", str(seconds), *bus])
            sim = children.children["sim"]
            restarts = 0
            while sim.alive():
                for n in memory:
                    v = rss_mb(children.children[n].proc.pid)
                    if v is not None:
                        memory[n].append(v)
                restarts = sum(1 for c in children.dead() if c.name not in ("sim",))
                time.sleep(10.0)
        finally:
            for n in names:
                children.stop(n)
            children.stop("recorder", timeout=60)
            children.stop_all()
        from fleet.recording import read_recording
        from fleet.report import summarize

        summary = summarize(read_recording(recording))
    worst = max(memory, key=lambda n: growth(memory[n]))
    return {
        "robots": robots,
        "minutes": minutes,
        "collisions": summary["collisions"],
        "violations": sum(r["violations"] for r in summary["robots"].values()),
        "conflicts": sum(r["conflicts"] for r in summary["robots"].values()),
        "deadlocks": sum(r["deadlocks"] for r in summary["robots"].values()),
        "restarts": restarts,
        "agent_rss_mb_max": round(max(max(memory[n]) for n in names if memory[n]), 1),
        "memory_growth_max": round(growth(memory[worst]), 4),
        "memory_growth_worst_process": worst,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("mode", choices=("lockstep", "distributed"))
    parser.add_argument("--minutes", type=float, default=None)
    parser.add_argument("--robots", type=int, default=10)
    args = parser.parse_args()
    if args.mode == "lockstep":
        result = lockstep(args.minutes or 30.0)
    else:
        result = distributed(args.minutes or 5.0, args.robots)
    result["machine"] = f"{os.cpu_count()} cores"
    result["pass"] = (
        result["collisions"] == 0
        and result["violations"] == 0
        and result.get("restarts", 0) == 0
        and result.get("memory_growth", result.get("memory_growth_max", 0.0)) < 0.10
    )
    print(json.dumps(result))
    return 0 if result["pass"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
