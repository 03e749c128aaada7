"""Team tasks in a real distributed run: router, simulator, recorder and three agents; one
agent is killed mid-run and the other two take over its subtasks."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import yaml

from agents.planning.team.team_planner import TeamPlanner
from fleet.recording import read_recording
from fleet.report import summarize
from protocol import keys
from protocol.bus import subscribe
from protocol.messages import Event, Pose
from protocol.scenario import load_scenario, resolve_scenario_path
from tests.harness import ProcessGroup, RegionWatch, free_port, ltl_fleet_command, wait_until

GOALS = ("R3", "R16", "R25", "R12")
REALLOCATE_AFTER = 3.0
"""[s] the scenario's ``team.reallocate_after``, shortened for the test"""
LEASE = 3.0
"""[s] the token lease a re-allocation may wait for on top of it"""


class Watch(RegionWatch):
    """The simulated clock (`RegionWatch`) and the regions one robot's poses are in."""

    def __init__(self, endpoint: str, scenario, robot: str) -> None:
        super().__init__(endpoint, scenario)
        self.ws = scenario.workspace
        self.region: str | None = None
        self.off_centre = float("inf")
        """[m] distance of the last pose from its region's centre."""
        self.seen: set[str] = set()
        self._subs.append(subscribe(self.session, keys.mocap("fleet", robot), self._pose, Pose))

    def _pose(self, key: str, msg: Pose) -> None:
        region = self.ws.region_at(msg.x, msg.y)
        with self._lock:
            self.region = region
            if region is not None:
                self.seen.add(region)
                cx, cy = self.ws.center(region)
                self.off_centre = math.hypot(msg.x - cx, msg.y - cy)


@pytest.mark.process
@pytest.mark.slow
def test_a_killed_robot_s_subtasks_are_taken_over(procs: ProcessGroup, tmp_path: Path) -> None:
    source = resolve_scenario_path("team_warehouse")
    document = yaml.safe_load(source.read_text())
    document["team"]["reallocate_after"] = REALLOCATE_AFTER
    scenario_path = tmp_path / "team.yaml"
    scenario_path.write_text(yaml.safe_dump(document))
    scenario = load_scenario(scenario_path)
    team = TeamPlanner(scenario)
    # The victim: the robot with the most subtasks (it walks between its goals).
    victim = max(team.robots, key=lambda r: (len(team.baseline.assignment[r]), r))
    victim_goals = {team.team.subtasks[i].goal for i in team.baseline.assignment[victim]}
    assert len(victim_goals) >= 2
    survivors = [r for r in team.robots if r != victim]

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cli = ltl_fleet_command()
    local = ["--connect", endpoint]
    recording = tmp_path / "run.mcap"
    procs.start("router", [*cli, "router", "--listen", endpoint])
    assert procs.wait_for_output("router", "router listening on", 30), procs.describe()
    procs.start(
        "recorder", [*cli, "record", "--scenario", str(scenario_path), "-o", str(recording), *local]
    )
    assert procs.wait_for_output("recorder", "recording", 30), procs.describe()
    for robot in team.robots:
        procs.start(
            robot, [*cli, "agent", "--scenario", str(scenario_path), "--robot", robot, *local]
        )
    duration = 80.0
    procs.start(
        "sim",
        [*cli, "sim", "--scenario", str(scenario_path), *local, "--speed", "2",
         "--duration", str(duration)],
    )  # fmt: skip
    watch = Watch(endpoint, scenario, victim)
    try:
        # Kill the victim once it has served its goals and passes the centre of a region
        # between them: a robot killed in or at the edge of a goal region would keep the
        # goal physically out of reach for good (nobody could get within the goal
        # tolerance of its centre and keep the safe distance).
        def between_goals() -> bool:
            return (
                victim_goals <= watch.seen
                and watch.region not in (*GOALS, None)
                and watch.off_centre < 0.1
            )

        assert wait_until(lambda: between_goals() or watch.t > 40.0, 120), procs.describe()
        assert between_goals(), f"{victim} saw {sorted(watch.seen)} by t={watch.t:.1f}"
        procs.stop(victim, sig=9)
        t_kill = watch.t

        # The run may end once the survivors have been in every goal after the latest the
        # re-allocation may come (asserted below): the rest of it would show nothing new.
        def covered() -> bool:
            return set(GOALS) <= watch.regions_since(survivors, t_kill + REALLOCATE_AFTER + LEASE)

        sim = procs.procs["sim"]
        assert wait_until(lambda: sim.poll() is not None or covered(), 120), procs.describe()
        assert procs.stop("sim", timeout=30) == 0, procs.describe()
    finally:
        watch.close()
    for robot in survivors:
        procs.stop(robot)
    assert procs.stop("recorder", timeout=30) == 0, procs.describe()

    rec = read_recording(recording)
    ws = rec.scenario.workspace
    # An event says who took what: a survivor took every subtask of the victim.
    events = [
        s.message for s in rec.of_kind(Event)
        if s.message.kind == "team" and s.message.t > t_kill
    ]  # fmt: skip
    assert events, "no team event after the kill"
    taken = {s for e in events for s in e.data["took"]}
    assert {f"GF{g}" for g in victim_goals} <= taken, [e.data for e in events]
    assert all(victim not in e.data["available"] for e in events)
    assert any(f"{victim}: lost" in e.data["out"] for e in events)
    t_realloc = min(e.t for e in events)
    assert t_realloc <= t_kill + REALLOCATE_AFTER + LEASE

    # After the re-allocation the survivors keep every goal of the team task served.
    regions_after = {
        ws.region_at(s.message.x, s.message.y)
        for s in rec.of_kind(Pose)
        if s.message.body in survivors and s.message.t > t_realloc
    }
    trace = []
    for sample in rec.of_kind(Pose):
        p = sample.message
        if p.body in survivors and p.t > t_realloc:
            step = (p.body, ws.region_at(p.x, p.y))
            if step not in trace[-3:]:
                trace.append(step)
    stopped = [s.message for s in rec.of_kind(Pose) if s.message.body == victim][-1]
    stopped_in = ws.region_at(stopped.x, stopped.y)
    # The survivors plan around the lost robot: its region is blocked in their planners.
    assert any(stopped_in in e.data["blocked"] for e in events), [e.data for e in events]
    assert set(GOALS) <= regions_after, (
        f"kill {t_kill:.1f} s, re-allocated {t_realloc:.1f} s, {victim} stopped in "
        f"{stopped_in}; survivors: {trace}; {[e.data for e in events]}"
    )
    # Safety throughout: nobody ever in R20, no collision, no violation.
    everywhere = {
        (s.message.body, ws.region_at(s.message.x, s.message.y)) for s in rec.of_kind(Pose)
    }
    assert not [b for b, r in everywhere if r == "R20"]
    summary = summarize(rec)
    assert summary["collisions"] == 0, json.dumps(summary)
    assert all(r["violations"] == 0 for r in summary["robots"].values()), json.dumps(summary)
    assert summary["team"]["reallocations"] >= 1
    assert summary["duration"] <= duration + 1.0
