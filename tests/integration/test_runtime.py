"""The distributed runtime over real processes: a router, the simulator, the recorder and two
agents, started with the very command lines of docker-compose.yml (endpoints pointed at a
loopback router instead of the compose network)."""

from __future__ import annotations

import json
import math
import re
import subprocess
from pathlib import Path

import pytest
import yaml

from fleet.cli import build_parser
from fleet.recording import read_recording
from fleet.report import summarize
from protocol.messages import Pose, Twist
from protocol.scenario import load_scenario
from tests.harness import (
    ProcessGroup,
    RegionWatch,
    free_port,
    goal_deadline,
    ltl_fleet_command,
    wait_until,
)

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
TWO_HOSTS = yaml.safe_load((ROOT / "docker-compose.two-hosts.yml").read_text())
VARIANTS = {
    "one-host": COMPOSE["services"],
    # `docker compose -f docker-compose.yml -f docker-compose.two-hosts.yml`: a service of
    # the second file adds to or overrides the first's, key by key
    "two-hosts": {
        name: {**COMPOSE["services"].get(name, {}), **TWO_HOSTS["services"].get(name, {})}
        for name in {**COMPOSE["services"], **TWO_HOSTS["services"]}
    },
}


def compose_command(
    service: str, scenario: str = "exp1_local", variant: str = "one-host"
) -> list[str]:
    """A compose service's command with the scenario variable filled in."""
    command = VARIANTS[variant][service]["command"]
    return [part.replace("${SCENARIO:-exp1_local}", scenario) for part in command]


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_compose_file_parses_and_what_it_mounts_exists(variant: str) -> None:
    services = VARIANTS[variant]
    assert {"router", "sim", "recorder", "rosie0", "rosie1"} <= set(services)
    assert (ROOT / "Dockerfile").is_file()
    for name, service in services.items():
        for volume in service.get("volumes", []):
            source, _, rest = volume.partition(":")
            if rest.endswith(":ro"):  # read-only mounts are the configs and scenarios
                assert (ROOT / source).exists(), f"{name} mounts missing {source}"
        command = compose_command(name, variant=variant)
        if "--config" in command:
            assert (ROOT / command[command.index("--config") + 1]).is_file()
        args = build_parser(only=command[0]).parse_args(command)  # every command parses
        assert args.command == command[0]
        for endpoint in getattr(args, "connect", []):  # a router of the variant
            host = endpoint.split("/")[1].split(":")[0]
            assert host in services and services[host]["command"][0] == "router", endpoint
    if variant == "two-hosts":  # a router per host, linked, and agents split between them
        assert compose_command("router-b", variant=variant)[-2:] == ["--connect", "tcp/router:7447"]
        assert "tcp/router-b:7447" in compose_command("rosie1", variant=variant)
        assert "tcp/router-b:7447" not in compose_command("rosie0", variant=variant)


def test_every_compose_command_runs_help() -> None:
    for name in VARIANTS["two-hosts"]:
        command = compose_command(name, variant="two-hosts")
        done = subprocess.run(
            [*ltl_fleet_command(), command[0], "--help"], capture_output=True, timeout=60
        )
        assert done.returncode == 0, (name, done.stderr)


@pytest.mark.process
@pytest.mark.slow
def test_exp1_distributed_with_an_agent_killed(procs: ProcessGroup, tmp_path: Path) -> None:
    """Both robots serve their goals; rosie1's agent is killed outright once it has; the
    simulator's watchdog stops rosie1 and rosie0 carries on with its task. Every wait is on
    simulated time, bounded by deadlines derived from the plans, not on the wall clock."""
    scenario = load_scenario("exp1_local")
    goals = {"rosie0": ("R8", "R20"), "rosie1": ("R17", "R21")}
    deadline = {r: goal_deadline(scenario, r) for r in goals}
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cli = ltl_fleet_command()
    to_local = ["--connect", endpoint]
    recording = tmp_path / "run.mcap"
    procs.start("router", [*cli, *compose_command("router"), "--listen", endpoint])
    assert procs.wait_for_output("router", "router listening on", 30), procs.describe()
    procs.start("recorder", [*cli, *compose_command("recorder"), "-o", str(recording), *to_local])
    assert procs.wait_for_output("recorder", "recording", 30), procs.describe()
    for robot in ("rosie0", "rosie1"):
        procs.start(robot, [*cli, *compose_command(robot), *to_local])
    limit = deadline["rosie1"] + 5.0 + 2 * deadline["rosie0"]  # the sim's upper bound
    procs.start(
        "sim", [*cli, *compose_command("sim"), *to_local, "--speed", "4", "--duration", str(limit)]
    )
    watch = RegionWatch(endpoint, scenario)
    try:
        # rosie1 serves its goals, then its agent is killed outright.
        assert wait_until(lambda: watch.visited("rosie1", goals["rosie1"]), 300), (
            watch.entries,
            procs.describe(),
        )
        assert watch.t <= deadline["rosie1"], (watch.entries, watch.t)
        procs.stop("rosie1", sig=9)
        t_kill = watch.t
        # rosie0 serves its goals again after the kill, twice over.
        for _ in range(2):
            since = watch.t
            assert wait_until(lambda s=since: watch.visited("rosie0", goals["rosie0"], s), 300)
            assert watch.t - since <= deadline["rosie0"], (watch.entries, since, watch.t)
        t_end = watch.t
        assert procs.procs["sim"].poll() is None, procs.describe()
        assert procs.stop("sim") == 0, procs.describe()
    finally:
        watch.close()
    procs.stop("rosie0")
    assert procs.stop("recorder", timeout=30) == 0, procs.describe()
    # rosie0's timing line, as `benchmarks/bench_runtime.py` reads it: its pose -> cmd_vel
    # latencies are of ticks whose pose came in time (the ticks in which the simulator was
    # gone are counted apart, not as latencies of the wait).
    timing = re.search(
        r"(\d+) ticks; .* pose->cmd_vel p50 ([\d.]+) ms p99 ([\d.]+) ms; (\d+) waited out",
        procs.output("rosie0"),
    )
    assert timing, procs.output("rosie0")[-2000:]
    ticks, p50, p99, waited = (float(v) for v in timing.groups())
    assert ticks > 100 and 0 < p50 <= p99 and waited < ticks / 10, timing.group(0)

    rec = read_recording(recording)
    # Every channel reads back: raw keys and the Foxglove views.
    for topic in (
        "fleet/clock",
        "fleet/mocap/rosie0",
        "fleet/mocap/rosie1",
        "fleet/robot/rosie0/cmd_vel",
        "fleet/robot/rosie0/state",
        "fleet/robot/rosie0/plan",
        "fleet/robot/rosie0/event",
        "fleet/robot/rosie1/cmd_vel",
        "/scene",
        "/log",
        "/plot/rosie0/cmd_vel",
        "/plot/rosie0/state",
    ):
        assert topic in rec.topics, topic
    assert rec.topics["fleet/clock"] == "msgpack" and rec.topics["/scene"] == "json"
    summary = summarize(rec)
    assert summary["collisions"] == 0
    r0, r1 = summary["robots"]["rosie0"], summary["robots"]["rosie1"]
    assert r0["visits"].get("R8", 0) >= 2 and r0["visits"].get("R20", 0) >= 2, json.dumps(summary)
    assert r1["visits"].get("R17", 0) >= 1 and r1["visits"].get("R21", 0) >= 1, json.dumps(summary)
    assert r0["violations"] == 0 and r1["violations"] == 0
    assert summary["duration"] >= t_end - 0.5

    # The simulator's watchdog stopped rosie1 within 0.5 s of its last command ...
    last_cmd = max(s.message.t for s in rec.of_kind(Twist) if s.message.robot == "rosie1")
    assert last_cmd <= t_kill + 0.5
    after = [
        s.message for s in rec.of_kind(Pose)
        if s.message.body == "rosie1" and s.message.t >= last_cmd + 0.5
    ]  # fmt: skip
    assert after, "rosie1's poses after the kill were recorded"
    assert max(math.hypot(p.x - after[0].x, p.y - after[0].y) for p in after) < 1e-9
