"""The lockstep runner: deterministic, and writing the same files as a distributed run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fleet.cli import main
from fleet.lockstep import run_lockstep
from fleet.recording import read_recording
from fleet.report import summarize
from protocol.scenario import load_scenario, resolve_scenario_path


def run(tmp: Path, name: str, *extra: str) -> dict:
    out = tmp / name
    assert (
        main(
            [
                "run",
                "exp1_commfree_human",
                "--lockstep",
                "--duration",
                "20",
                "--out",
                str(out),
                "--quiet",
                *extra,
            ]
        )
        == 0
    )
    return json.loads((out / "summary.json").read_text())


def test_same_seed_same_summary_and_recording(tmp_path: Path) -> None:
    a = run(tmp_path, "a")
    b = run(tmp_path, "b")
    assert a == b  # re-planning latencies are not measured in lockstep: null
    assert all(r["replan_ms"]["p50"] is None for r in a["robots"].values())
    ra, rb = (
        read_recording(tmp_path / "a" / "run.mcap"),
        read_recording(tmp_path / "b" / "run.mcap"),
    )
    poses = lambda r: [s.payload for s in r.samples if s.key.startswith("fleet/mocap/")]  # noqa: E731
    assert poses(ra) == poses(rb)
    c = run(tmp_path, "c", "--seed", "99")  # another seed walks the person elsewhere
    assert poses(read_recording(tmp_path / "c" / "run.mcap")) != poses(ra)
    assert c["scenario"] == a["scenario"]


def test_lockstep_recording_has_the_distributed_channels(tmp_path: Path) -> None:
    run(tmp_path, "d")
    rec = read_recording(tmp_path / "d" / "run.mcap")
    assert rec.info["runner"] == "lockstep"
    for topic in (
        "fleet/clock",
        "fleet/mocap/human0",
        "fleet/robot/rosie0/cmd_vel",
        "fleet/robot/rosie1/state",
        "/scene",
        "/plot/rosie1/cmd_vel",
    ):
        assert topic in rec.topics
    out = tmp_path / "report"
    assert main(["report", str(tmp_path / "d" / "run.mcap"), "--out", str(out)]) == 0
    for name in (
        "trajectories.png",
        "position_time.png",
        "velocities.png",
        "distances.png",
        "summary.json",
    ):
        assert (out / name).stat().st_size > 1000 or name == "summary.json"
    assert json.loads((out / "summary.json").read_text()) == json.loads(
        (tmp_path / "d" / "summary.json").read_text()
    )


@pytest.mark.parametrize(
    ("name", "seconds"),
    [("exp1_commfree_human", 30.0), ("exp3_hil_one", 40.0), ("team_warehouse", 30.0)],
)
def test_the_summary_is_the_one_the_recording_gives(
    tmp_path: Path, name: str, seconds: float
) -> None:
    """The lockstep runner computes its summary while it runs; `ltl-fleet report` computes
    it from the recording alone. Both must agree to the last figure: a person, conflicts and
    re-plans (1.2), an operator's teleop and a forbidden region (3.1), a team allocation."""
    scenario = load_scenario(name)
    path = resolve_scenario_path(name)
    live = run_lockstep(scenario, path, tmp_path, seconds, seed=5, quiet=True)
    assert live == summarize(read_recording(tmp_path / "run.mcap"))
    robots = live["robots"].values()  # the run did what is compared
    assert all(sum(r["visits"].values()) > 0 and r["least_distance"] for r in robots)
    assert live.get("team", {"allocation": True})["allocation"]
