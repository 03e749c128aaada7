"""The lockstep runner: deterministic, and writing the same files as a distributed run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fleet.cli import main
from fleet.lockstep import COMMAND_DELAY, START_SPREAD, Jitter, LockstepRun, run_lockstep
from fleet.recording import read_recording
from fleet.report import summarize
from protocol.messages import Twist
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


def test_a_jittered_run_is_reproducible_and_not_the_plain_one(tmp_path: Path) -> None:
    """``--jitter SEED`` gives the run the distributed timing, and the same SEED the same
    run: the recording names its jitter."""
    a = run(tmp_path, "ja", "--jitter", "3")
    b = run(tmp_path, "jb", "--jitter", "3")
    assert a == b
    ra = read_recording(tmp_path / "ja" / "run.mcap")
    rb = read_recording(tmp_path / "jb" / "run.mcap")
    poses = lambda r: [s.payload for s in r.samples if s.key.startswith("fleet/mocap/")]  # noqa: E731
    assert poses(ra) == poses(rb)
    assert ra.info["jitter"] == "3, 0.02 s"
    run(tmp_path, "plain")
    plain = read_recording(tmp_path / "plain" / "run.mcap")
    assert "jitter" not in plain.info
    assert poses(plain) != poses(ra)


def test_a_jittered_agent_ticks_at_its_phase_and_is_obeyed_after_the_delay() -> None:
    """Each agent ticks every control period at its own phase (whole world steps), from its
    own start (whole control periods, at most `START_SPREAD` late), and the world takes its
    command `COMMAND_DELAY` after the tick, not at once."""
    scenario = load_scenario("exp1_commfree_human")
    run_ = LockstepRun(scenario, jitter=Jitter(5))
    assert len(set(run_.phase.values())) > 1  # not one instant for all
    assert all(0 <= p < run_.ticks_per_control for p in run_.phase.values())
    assert run_.delay_steps == round(COMMAND_DELAY * scenario.sim.rate) == 2
    period = run_.ticks_per_control
    spread = round(START_SPREAD * scenario.sim.rate)
    assert all(
        (s - run_.phase[r]) % period == 0 and 0 <= s - run_.phase[r] <= spread
        for r, s in run_.start.items()
    )
    assert any(s > run_.phase[r] for r, s in run_.start.items())  # not all at once
    ticks: dict[str, list[int]] = {}
    commands: dict[str, list[tuple[int, float]]] = {}

    def sink(key: str, message) -> None:
        if isinstance(message, Twist):
            ticks.setdefault(message.robot, []).append(run_._step)
            commands.setdefault(message.robot, []).append((run_._step, message.vx))

    index = {rid: i for i, rid in enumerate(run_.world.robot_ids)}
    applied: dict[str, list[float]] = {rid: [] for rid in run_.cores}
    for _ in range(6 * period):
        run_.step(sink)
        for rid, i in index.items():
            applied[rid].append(float(run_.world.commands[i, 0]))
    changed = 0
    assert ticks.keys() == run_.cores.keys()
    for rid, steps in ticks.items():
        assert steps == list(range(run_.start[rid], 6 * period, period))
        before = 0.0  # the world's command before the robot's first
        for step, vx in commands[rid]:
            due = step + run_.delay_steps
            if due < len(applied[rid]):
                assert applied[rid][due - 1] == pytest.approx(before)  # not yet
                assert applied[rid][due] == pytest.approx(vx)  # from the due step on
            changed += vx != pytest.approx(before)
            before = vx
    assert changed  # some command changed what the world did: the checks above bite


def test_jitter_is_for_the_lockstep_run(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "exp1_commfree_human", "--jitter", "1"]) != 0
    assert "--jitter is a timing of the lockstep run: give --lockstep with it" in (
        capsys.readouterr().err
    )
