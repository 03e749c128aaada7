"""A run split across a mesh of three routers on loopback (issue 16), started with the
commands of the two-host docker-compose variant: router A with the simulator and the
recorder, rosie0 behind router B, rosie1 behind router C, the routers in a triangle.

Both robots serve their goals; router C is killed: rosie1's commands go stale at the
simulator, whose watchdog stops it (a ``cmd_vel_stale`` fault), rosie0 keeps going and marks
rosie1 as gone (an uncooperative obstacle, seen through mocap only); router C comes back:
every process reconnects by itself and rosie1 resumes; both serve their goals again. No
message crosses the mesh twice. Every wait is on simulated time (the simulator at x1, so a
wall-clock delay of the transport shows in full), bounded by deadlines derived from the
plans."""

from __future__ import annotations

import itertools
import json
import math
import time
from collections import Counter
from pathlib import Path

import pytest
import yaml

from agents.node import LINK_POLL
from fleet.processes import cpu_seconds
from fleet.recording import read_recording
from fleet.report import summarize
from protocol import keys
from protocol.messages import Event, Pose, RobotState, Twist
from protocol.scenario import load_scenario, resolve_scenario_path
from tests.harness import (
    ProcessGroup,
    RegionWatch,
    free_port,
    goal_deadline,
    ltl_fleet_command,
    moving_after,
    stopped_after,
    wait_until,
)
from tests.integration.test_runtime import compose_command

pytestmark = [pytest.mark.process, pytest.mark.slow]

GOALS = {"rosie0": ("R8", "R14"), "rosie1": ("R22", "R15")}
RESUME_WITHIN = 3.0  # [s] a cut-off robot moves again within this of its router's return
OUTAGE = 2.0  # [s of sim time] router C stays down


def _scenario(tmp: Path) -> Path:
    """exp1's workspace and robots, goals a cell or two apart so a run is short, and
    rosie1's R15 next to rosie0's R14 (they meet)."""
    doc = yaml.safe_load(resolve_scenario_path("exp1_local").read_text())
    doc["robots"] = [
        {"id": "rosie0", "start": "R7", "task": "[]<> R8 && []<> R14", "priority": 0},
        {"id": "rosie1", "start": "R23", "task": "[]<> R22 && []<> R15", "priority": 1},
    ]
    path = tmp / "mesh.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _two_host_command(service: str, scenario: str, endpoints: dict[str, str]) -> list[str]:
    """A service's command in the two-host compose variant, its compose endpoints (the
    routers ``router`` and ``router-b`` on the compose network) pointed at loopback."""
    command = compose_command(service, scenario, variant="two-hosts")
    return [endpoints.get(part, part) for part in command]


def test_run_across_a_router_mesh_survives_a_router_outage(
    procs: ProcessGroup, tmp_path: Path
) -> None:
    path = _scenario(tmp_path)
    s = str(path)
    scenario = load_scenario(path)
    deadline = {r: goal_deadline(scenario, r) for r in GOALS}
    cli = ltl_fleet_command()
    port = {name: free_port() for name in "abc"}
    ep = {name: f"tcp/127.0.0.1:{p}" for name, p in port.items()}
    compose_ep = {"tcp/router:7447": ep["a"], "tcp/router-b:7447": ep["b"]}

    def router(name: str, connect: list[str]) -> list[str]:
        # router A is compose's `router`; B and C are `router-b` (one per further host)
        if name == "a":
            return [*cli, *compose_command("router"), "--listen", ep["a"], "--connect", ep["c"]]
        argv = [*cli, *_two_host_command("router-b", s, compose_ep), "--listen", ep[name]]
        for peer in connect[1:]:
            argv += ["--connect", ep[peer]]
        return argv

    routers = {"a": router("a", []), "b": router("b", ["a"]), "c": router("c", ["a", "b"])}
    for name in ("c", "b", "a"):  # each --connect names a router not up yet
        procs.start(f"router-{name}", routers[name])
    for name in "abc":
        assert procs.wait_for_output(f"router-{name}", "router listening", 30), procs.describe()
    on = {name: ["--connect", e] for name, e in ep.items()}
    recording = tmp_path / "run.mcap"
    recorder = _two_host_command("recorder", s, compose_ep)
    procs.start("recorder", [*cli, *recorder, "-o", str(recording), *on["a"]])
    assert procs.wait_for_output("recorder", "recording", 30), procs.describe()
    procs.start("rosie0", [*cli, *_two_host_command("rosie0", s, compose_ep), *on["b"]])
    # rosie1 is on compose's second host; here behind the third router
    behind_c = {"tcp/router-b:7447": ep["c"]}
    procs.start("rosie1", [*cli, *_two_host_command("rosie1", s, behind_c)])
    limit = 3 * sum(deadline.values()) + OUTAGE + RESUME_WITHIN
    sim = [*_two_host_command("sim", s, compose_ep), "--speed", "1", "--duration", str(limit)]
    procs.start("sim", [*cli, *sim, *on["a"]])
    watch = RegionWatch(ep["a"], scenario)
    marks: dict[str, float] = {}

    def serve(since: float, what: str) -> None:
        for r, goals in GOALS.items():
            assert wait_until(lambda r=r, g=goals: watch.visited(r, g, since), 300), (
                what,
                watch.entries,
                procs.describe(),
            )
            assert watch.t - since <= deadline[r] + OUTAGE + RESUME_WITHIN, (what, r, watch.t)

    try:
        serve(0.0, "before the outage")
        marks["kill"] = watch.t
        procs.stop("router-c", sig=9)
        cut_off = procs.procs["rosie1"].pid
        cpu0, wall0 = cpu_seconds(cut_off), time.monotonic()
        watch.until(marks["kill"] + OUTAGE)
        # The cut-off agent waited for its router (retrying) without spinning.
        spent = (cpu_seconds(cut_off) - cpu0) / (time.monotonic() - wall0)
        assert spent < 0.5, f"rosie1's agent used {spent:.0%} of a core without a router"
        marks["restart"] = watch.t
        procs.start("router-c-back", routers["c"])
        assert procs.wait_for_output("router-c-back", "router listening", 30), procs.describe()
        marks["back"] = watch.t  # (on a busy machine the agent may be back before this)
        serve(marks["back"], "after the outage")
        assert procs.procs["sim"].poll() is None, procs.describe()
        assert procs.stop("sim") == 0, procs.describe()
    finally:
        watch.close()
    for r in GOALS:
        assert procs.procs[r].poll() is None, f"{r} died\n{procs.describe()}"
        assert procs.stop(r) == 0, procs.describe()
    assert procs.stop("recorder", timeout=30) == 0, procs.describe()

    rec = read_recording(recording)
    poses = {r: [m.message for m in rec.of_kind(Pose) if m.message.body == r] for r in GOALS}
    cmds = {r: [m.message for m in rec.of_kind(Twist) if m.message.robot == r] for r in GOALS}
    events = {
        r: [m.message for m in rec.of_kind(Event) if m.key == keys.event("fleet", r)] for r in GOALS
    }
    figures: dict[str, float | None] = {}
    # The cut-off robot: its commands stop reaching the simulator, whose watchdog stops it
    # (judged by the simulator's own account: a busy recorder may miss the last commands).
    watchdog = scenario.sim.watchdog
    stops = [
        e
        for e in events["rosie1"]
        if e.kind == "fault" and e.data.get("what") == "cmd_vel_stale" and e.t >= marks["kill"]
    ]
    assert stops, events["rosie1"][-5:]
    stop = stops[0]
    assert stop.t - stop.data["last_command"] <= watchdog + 1.0 / scenario.sim.rate + 1e-6
    last = max(c.t for c in cmds["rosie1"] if c.t < marks["restart"])
    assert last <= stop.t, (last, stop)  # no command the simulator took after it stopped
    stopped = stopped_after(poses["rosie1"], stop.data["last_command"])
    assert stopped is not None and stopped <= stop.t + 1e-6, (stop, stopped)
    figures["cut_off_stopped_s"] = round(stop.t - stop.data["last_command"], 3)
    # It resumes by itself once its router is back, and says how long it was cut off.
    resumed = moving_after(poses["rosie1"], marks["back"])
    assert resumed is not None and resumed - marks["back"] <= RESUME_WITHIN, (marks, resumed)
    figures["resumed_s"] = round(resumed - marks["back"], 3)
    # The report is sent once the router is back, stamped with the agent's sim clock, which
    # stood still while it was cut off (no clock messages): so it is judged by the length
    # it reports, at least the outage's (sim x1; the link is polled every LINK_POLL).
    outage = [e for e in events["rosie1"] if e.data.get("what") == "router lost"]
    assert outage and outage[0].t >= marks["kill"], (marks, events["rosie1"][-5:])
    cut = marks["restart"] - marks["kill"] - 2 * LINK_POLL
    assert outage[0].data["seconds"] >= cut, (marks, outage)
    assert "no router for" in procs.output("rosie1"), procs.output("rosie1")[-2000:]
    # The other robot keeps going meanwhile, commanding without a gap, and moves.
    during = [c for c in cmds["rosie0"] if last <= c.t <= marks["back"]]
    gaps = [b.t - a.t for a, b in itertools.pairwise(during)]
    assert during and max(gaps) < 0.3, gaps
    moved = [p for p in poses["rosie0"] if last <= p.t <= marks["back"] and p.tracked]
    assert math.hypot(moved[-1].x - moved[0].x, moved[-1].y - moved[0].y) > 0.05
    # ... and takes the cut-off robot for an uncooperative obstacle until it is back.
    lost = [e for e in events["rosie0"] if e.data.get("what") == "neighbour lost"]
    back = [e for e in events["rosie0"] if e.data.get("what") == "neighbour back"]
    assert lost and lost[0].data["robot"] == "rosie1" and marks["kill"] <= lost[0].t, lost
    assert back and back[0].t >= lost[0].t, back
    figures["lost_noticed_s"] = round(lost[0].t - marks["kill"], 3)
    # No message crossed the mesh twice: each (robot, seq) of commands and states once.
    for cls in (Twist, RobotState):
        seen = Counter((m.message.robot, m.message.seq) for m in rec.of_kind(cls))
        twice = [k for k, n in seen.items() if n > 1]
        assert not twice, (cls.__name__, twice[:5])
    summary = summarize(rec)
    assert summary["collisions"] == 0, json.dumps(summary)
    assert all(r["violations"] == 0 for r in summary["robots"].values())
    print("\nmesh figures (sim seconds):", json.dumps(figures))
