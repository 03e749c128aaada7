"""Runtime benchmark: control-tick latency, robots in real time, memory per agent process.

    python benchmarks/bench_runtime.py [--quick] [--robots 5,10,20] [--seconds 30]
        [--lockstep-robots 50]

For each fleet size it generates a scenario on a 10 x 10 grid (each robot surveys two
regions of its own; robots start spread out), then

* **lockstep**: runs it in one process (`fleet.lockstep`) and reports the real-time factor
  (sim seconds per wall second; >= 1 means the fleet runs in real time in one process);
* **distributed**: starts a router, the simulator at speed 1 and one agent process per robot
  (no recorder, which is measured separately by the runtime tests), lets it run, then reads
  every agent's own timing line (ticks, core step and mocap-pose -> cmd_vel latency p50/p99
  over the ticks whose pose came in time, and how many ticks waited out their pose: two
  mocap periods without one, e.g. a late frame or the simulator's end) and its peak
  resident memory (``VmHWM``), the CPU share of every process while the fleet
  ran (``/proc/<pid>/stat``, % of one core), and the simulator's achieved rate. "Real time"
  means: the simulator kept its clock (no lag warning, achieved factor >= 0.97), every agent
  ticked at >= 97 % of 10 Hz, and its pose -> cmd_vel p99 stayed under 100 ms.

Prints one line per configuration and, last, one JSON object with every figure. Targets
(issue 5, 2 cores): tick p99 under 15 ms; 10 distributed robots in real time; under 200 MB
per agent process. Issue 16: 20 distributed robots in real time with pose -> cmd_vel p99
under 15 ms; 50 robots in lockstep at least real time; under 150 MB per agent.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fleet.processes import ChildProcesses, cpu_seconds, free_port, ltl_fleet_argv  # noqa: E402


def fleet_scenario(n: int, seconds: float) -> dict:
    """n robots on a 10 x 10 grid (larger beyond 20 robots: a lattice of starts 3 columns
    and 2 rows apart), each surveying two regions of its own next to its start."""
    rows = cols = 10
    if n <= 20:
        cells = [((i * 3 // cols) * 2 % rows, (i * 3) % cols) for i in range(n)]
    else:
        while len(range(0, rows, 2)) * len(range(0, cols, 3)) < n:
            rows = cols = rows + 1
        cells = [(r, c) for r in range(0, rows, 2) for c in range(0, cols, 3)][:n]
    robots = []
    for i, (row, col) in enumerate(cells):
        start = row * cols + col + 1
        goal_a = start
        goal_b = min(start + 2 * cols, rows * cols) if row + 2 < rows else start - 2 * cols
        a, b = (goal_a + 1 if col + 1 < cols else goal_a - 1), goal_b
        robots.append(
            {"id": f"r{i}", "start": f"R{start}", "task": f"[]<> R{a} && []<> R{b}", "priority": i}
        )
    return {
        "name": f"bench-{n}",
        "duration": seconds,
        "coordination": "comm_free",
        "workspace": {"rows": rows, "cols": cols, "cell": 1.0, "origin": "R45"},
        "robots": robots,
    }


def lockstep(scenario_path: Path, seconds: float, out: Path) -> dict:
    from fleet.lockstep import run_lockstep
    from protocol.scenario import load_scenario

    scenario = load_scenario(scenario_path)
    t0 = time.perf_counter()
    run_lockstep(scenario, scenario_path, out, seconds, quiet=True)
    wall = time.perf_counter() - t0
    return {"wall_s": round(wall, 2), "realtime_factor": round(seconds / wall, 2)}


_TIMING = re.compile(
    r"(\d+) ticks; step p50 ([\d.]+) ms p99 ([\d.]+) ms; "
    r"pose->cmd_vel p50 ([\d.na]+) ms p99 ([\d.na]+) ms; (\d+) waited out the pose"
)


def _vm_hwm_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def distributed(scenario_path: Path, n: int, seconds: float, logs: Path) -> dict:
    children = ChildProcesses(logs)
    cli = ltl_fleet_argv()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    bus = ["--connect", endpoint]
    s = str(scenario_path)
    try:
        children.start("router", [*cli, "router", "--listen", endpoint])
        children.wait_ready("router", "router listening on", 30)
        for i in range(n):
            children.start(f"r{i}", [*cli, "agent", "--scenario", s, "--robot", f"r{i}", *bus])
        children.start("sim", [*cli, "sim", "--scenario", s, "--duration", str(seconds), *bus])
        sim = children.children["sim"]
        t_start = None
        deadline = time.monotonic() + seconds * 3 + 120
        pids = {name: c.proc.pid for name, c in children.children.items()}
        cpu0: dict[str, float | None] = {}
        last: dict[str, tuple[float, float]] = {}  # process -> (wall clock, CPU s) last read
        while sim.alive() and time.monotonic() < deadline:
            if t_start is None and "simulating" in sim.output(50):
                t_start = time.monotonic()
                cpu0 = {name: cpu_seconds(pid) for name, pid in pids.items()}
            elif t_start is not None:
                for name, pid in pids.items():
                    if (used := cpu_seconds(pid)) is not None:
                        last[name] = (time.monotonic(), used)
            time.sleep(0.5)
        # CPU share [% of one core] of each process while the fleet ran (startup excluded;
        # read every 0.5 s, so the simulator's last reading is from just before it exits)
        cpu = {}
        for name, (t_read, used) in last.items():
            then = cpu0.get(name)
            if then is not None and t_read > t_start:
                cpu[name] = 100.0 * (used - then) / (t_read - t_start)
        memory = {f"r{i}": _vm_hwm_mb(children.children[f"r{i}"].proc.pid) for i in range(n)}
        sim_log = sim.output(200)
    finally:
        for i in range(n):
            children.stop(f"r{i}")
        children.stop_all()
    ticks, step99, lat50, lat99, waited = [], [], [], [], []
    for i in range(n):
        m = _TIMING.search(children.children[f"r{i}"].output(400))
        if m:
            ticks.append(int(m.group(1)))
            step99.append(float(m.group(3)))
            lat50.append(float(m.group(4)) if m.group(4) != "nan" else float("nan"))
            lat99.append(float(m.group(5)) if m.group(5) != "nan" else float("nan"))
            waited.append(int(m.group(6)))
    lagged = "cannot keep up" in sim_log
    expected_ticks = seconds * 10
    mem = [v for v in memory.values() if v is not None]
    ok = (
        not lagged
        and len(ticks) == n
        and min(ticks) >= 0.97 * expected_ticks
        and max(lat99) < 100.0
    )
    return {
        "realtime": bool(ok),
        "sim_lagged": lagged,
        "ticks_min": min(ticks) if ticks else None,
        "ticks_expected": int(expected_ticks),
        "step_p99_ms_max": max(step99) if step99 else None,
        "latency_p50_ms_median": sorted(lat50)[len(lat50) // 2] if lat50 else None,
        "latency_p99_ms_max": max(lat99) if lat99 else None,
        "waited_out_max": max(waited) if waited else None,
        "peak_rss_mb_max": round(max(mem), 1) if mem else None,
        "peak_rss_mb_mean": round(sum(mem) / len(mem), 1) if mem else None,
        "cpu_pct_per_agent_mean": _mean([v for k, v in cpu.items() if k.startswith("r")]),
        "cpu_pct_sim": round(cpu["sim"], 1) if "sim" in cpu else None,
        "cpu_pct_router": round(cpu["router"], 1) if "router" in cpu else None,
    }


def _mean(values: list[float]) -> float | None:
    return round(sum(values) / len(values), 1) if values else None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="5 and 10 robots, 15 s each")
    parser.add_argument(
        "--robots", default=None, help="comma-separated fleet sizes (default 5,10,20)"
    )
    parser.add_argument(
        "--seconds", type=float, default=None, help="sim seconds per run (default 30)"
    )
    parser.add_argument(
        "--lockstep-robots",
        default="",
        help="comma-separated fleet sizes run in lockstep only (e.g. 50)",
    )
    args = parser.parse_args()
    sizes = [int(x) for x in (args.robots or ("5,10" if args.quick else "5,10,20")).split(",")]
    seconds = args.seconds or (15.0 if args.quick else 30.0)
    results: dict = {"machine": f"{os.cpu_count()} cores", "seconds": seconds, "sizes": {}}
    with tempfile.TemporaryDirectory(prefix="ltl-bench-") as tmp:
        for n in sizes:
            path = Path(tmp) / f"fleet{n}.yaml"
            path.write_text(yaml.safe_dump(fleet_scenario(n, seconds)))
            out = Path(tmp) / f"ls{n}"
            out.mkdir()
            ls = lockstep(path, seconds, out)
            logs = Path(tmp) / f"d{n}"
            logs.mkdir()
            dist = distributed(path, n, seconds, logs)
            results["sizes"][n] = {"lockstep": ls, "distributed": dist}
            verdict = "REAL TIME" if dist["realtime"] else "not real time"
            print(
                f"{n:3d} robots: lockstep x{ls['realtime_factor']} real time; distributed "
                f"{verdict} (ticks min {dist['ticks_min']}/{dist['ticks_expected']}, "
                f"pose->cmd_vel p50 {dist['latency_p50_ms_median']} ms "
                f"p99 max {dist['latency_p99_ms_max']} ms, ticks that waited out the pose max "
                f"{dist['waited_out_max']}, step p99 max {dist['step_p99_ms_max']} "
                f"ms, peak RSS max {dist['peak_rss_mb_max']} MB, CPU per agent "
                f"{dist['cpu_pct_per_agent_mean']} %, sim {dist['cpu_pct_sim']} %)",
                flush=True,
            )
        for n in [int(x) for x in args.lockstep_robots.split(",") if x]:
            path = Path(tmp) / f"fleet{n}.yaml"
            path.write_text(yaml.safe_dump(fleet_scenario(n, seconds)))
            out = Path(tmp) / f"ls{n}"
            out.mkdir()
            ls = lockstep(path, seconds, out)
            results.setdefault("lockstep_only", {})[n] = ls
            print(f"{n:3d} robots: lockstep x{ls['realtime_factor']} real time", flush=True)
    realtime = [n for n, r in results["sizes"].items() if r["distributed"]["realtime"]]
    results["distributed_realtime_max"] = max(realtime) if realtime else 0
    lat = [r["distributed"]["latency_p99_ms_max"] for r in results["sizes"].values()]
    twenty = results["sizes"].get(20, {}).get("distributed", {})
    big = [r["realtime_factor"] for n, r in results.get("lockstep_only", {}).items() if n >= 50]
    results["targets_issue16"] = {
        "twenty_distributed_realtime_p99_under_15ms": bool(
            twenty.get("realtime") and (twenty.get("latency_p99_ms_max") or 1e9) < 15.0
        ),
        "fifty_lockstep_realtime": bool(big) and min(big) >= 1.0,
        "agent_under_150mb": all(
            (r["distributed"]["peak_rss_mb_max"] or 0) < 150 for r in results["sizes"].values()
        ),
    }
    results["targets"] = {
        "tick_p99_under_15ms": all(x is not None and x < 15.0 for x in lat[:2]),
        "ten_distributed_realtime": 10 in realtime,
        "agent_under_200mb": all(
            (r["distributed"]["peak_rss_mb_max"] or 0) < 200 for r in results["sizes"].values()
        ),
    }
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.default_int_handler)
    raise SystemExit(main())
