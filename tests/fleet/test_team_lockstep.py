"""Team tasks in the lockstep runner: the allocation at start, and a robot taken over by
a person for longer than ``team.reallocate_after`` hands its subtasks over and gets them
back when the person lets go."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from fleet.cli import main
from fleet.recording import read_recording
from protocol.messages import Event, Pose, TeamStatus
from protocol.scenario import resolve_scenario_path


def test_a_takeover_reallocates_and_the_robot_gets_its_work_back(tmp_path: Path) -> None:
    doc = yaml.safe_load(resolve_scenario_path("team_warehouse").read_text())
    doc["team"]["reallocate_after"] = 2.0
    doc["teleop"] = [{"robot": "rosie1", "script": "rosie1.txt"}]
    (tmp_path / "rosie1.txt").write_text("6 0 0 0.3\n14 release\n")  # a person spins it
    scenario = tmp_path / "team.yaml"
    scenario.write_text(yaml.safe_dump(doc))
    out = tmp_path / "run"
    argv = ["run", str(scenario), "--lockstep", "--duration", "40", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["collisions"] == 0
    assert all(r["violations"] == 0 for r in summary["robots"].values())
    assert summary["team"]["reallocations"] == 2  # out, then back

    rec = read_recording(out / "run.mcap")
    events = [(s.message.t, s.message.source, s.message.data) for s in rec.of_kind(Event)
              if s.message.kind == "team"]  # fmt: skip
    start = [e for e in events if e[0] < 1.0]
    assert {src: d["took"] for _, src, d in start} == {
        "rosie0": ("GFR3",), "rosie1": ("GFR12", "GFR16"), "rosie2": ("GFR25",)
    }  # fmt: skip
    out_events = [e for e in events if "rosie1: driven" in e[2]["out"]]
    assert out_events and all(8.0 <= t <= 9.0 for t, _, _ in out_events)  # 6 s + 2 s
    took = {src: d["took"] for _, src, d in out_events if d["took"]}
    assert set().union(*took.values()) == {"GFR12", "GFR16"} and "rosie1" not in took
    back = [e for e in events if e[0] > 14.0]
    assert {src for _, src, d in back if d["took"]} == {"rosie1"}
    assert all(d["out"] == () for _, _, d in back)
    statuses = [s.message for s in rec.of_kind(TeamStatus) if s.message.robot == "rosie1"]
    assert any(not m.available and m.reason == "driven" for m in statuses)
    ws = rec.scenario.workspace
    assert all(ws.region_at(s.message.x, s.message.y) != "R20" for s in rec.of_kind(Pose))


def team_run(tmp_path: Path, human: dict) -> tuple[dict, list]:
    """45 s of the team warehouse in lockstep with ``human`` on the floor: the summary and
    the team events after the initial allocation, as ``(t, source, data)``."""
    doc = yaml.safe_load(resolve_scenario_path("team_warehouse").read_text())
    doc["team"]["reallocate_after"] = 3.0
    doc["humans"] = [human]
    scenario = tmp_path / "team.yaml"
    scenario.write_text(yaml.safe_dump(doc))
    out = tmp_path / "run"
    argv = ["run", str(scenario), "--lockstep", "--duration", "45", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["collisions"] == 0
    rec = read_recording(out / "run.mcap")
    events = [(s.message.t, s.message.source, s.message.data) for s in rec.of_kind(Event)
              if s.message.kind == "team" and not s.message.data["initial"]]  # fmt: skip
    return summary, events


def test_a_person_standing_in_a_team_goal_is_served_around_without_leaving_the_team(
    tmp_path: Path,
) -> None:
    """A person stands in R16, one of rosie1's two goals: it holds R16 and serves R12
    meanwhile (looking again every `RECHECK`), so it is never out for being stuck."""
    person = {"id": "human0", "radius": 0.25, "path": [[1.0, 0.0, 0.0]]}  # in R16
    summary, events = team_run(tmp_path, person)
    assert not [e for e in events if "rosie1: stuck" in e[2]["out"]], events
    visits = summary["team"]["goal_visits"]
    assert visits["R16"] == 0 and visits["R12"] >= 3
    assert summary["robots"]["rosie1"]["longest_stall_s"] <= 3.0


def test_a_robot_stuck_at_a_blocked_goal_hands_over_and_the_rest_goes_on(
    tmp_path: Path,
) -> None:
    # A person paces to and fro inside R16 at 0.1 m/s: never standing, so never a held
    # region to serve around, and always in the way in.
    pacing = [[0.8 + 0.4 * (k % 2), 0.0, 4.0 * k] for k in range(13)]
    summary, events = team_run(tmp_path, {"id": "human0", "radius": 0.25, "path": pacing})
    stuck = [e for e in events if "rosie1: stuck" in e[2]["out"]]
    assert stuck, events
    first = min(t for t, _, _ in stuck)
    took = {src: set(d["took"]) for t, src, d in stuck if t < first + 1.0 and d["took"]}
    assert set().union(*took.values()) == {"GFR12", "GFR16"}
    # it tries again after another reallocate_after, and the team never empties
    assert any(t > first + 2.9 and d["out"] == () for t, _, d in events)
    assert all(len(d["available"]) >= 2 for _, _, d in events)
    visits = summary["team"]["goal_visits"]
    assert visits["R16"] == 0  # the person stands in it
    assert visits["R3"] >= 1 and visits["R25"] >= 1 and visits["R12"] >= 2
