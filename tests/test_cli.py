"""The `ltl-fleet` CLI: every subcommand exists with --help; errors are one line."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

import fleet
from fleet.cli import COMMANDS, main
from fleet.processes import PACKAGES_ROOT
from fleet.validate_command import describe
from protocol.scenario import load_scenario, shipped_scenarios
from tests.harness import ltl_fleet_command


def run(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*ltl_fleet_command(), *args], capture_output=True, text=True, timeout=timeout
    )


def test_every_subcommand_has_help() -> None:
    names = {c.name for c in COMMANDS}
    assert names == {
        "router", "plan", "run", "agent", "sim", "record", "report", "joystick",
        "mocap-qualisys", "hebi-bridge", "ros2-bridge", "validate", "estop", "view",
    }  # fmt: skip
    for command in COMMANDS:
        with pytest.raises(SystemExit) as exit_:
            main([command.name, "--help"])
        assert exit_.value.code == 0


def test_a_started_ltl_fleet_runs_the_same_packages_as_its_starter(tmp_path) -> None:
    """`ltl_fleet_argv` (what launchers, benchmarks and tests start) runs the copy of the
    packages this process imported, from any working directory: not the console script,
    which runs whatever copy pip installed last (a stale copy under a source tree)."""
    done = subprocess.run(
        [*ltl_fleet_command(), "--version"], capture_output=True, text=True, timeout=60,
        cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith(f"(packages from {PACKAGES_ROOT})"), done.stdout
    assert Path(fleet.__file__).resolve().parent.parent == PACKAGES_ROOT


def test_pending_commands_say_which_issue_brings_them(capsys) -> None:
    for command in COMMANDS:
        if command.pending:
            assert main([command.name]) == 3
            assert command.pending in capsys.readouterr().err


def test_validate_prints_the_parsed_scenario() -> None:
    result = run("validate", "exp1_local")
    assert result.returncode == 0, result.stderr
    assert "scenario exp1-local-communication" in result.stdout
    assert "rosie0     start R7" in result.stdout
    result = run("validate", "exp2_local", "--json")
    data = json.loads(result.stdout)
    assert [r["id"] for r in data["robots"]] == ["rosie0", "rosie1", "rosie2"]
    assert data["workspace"]["origin"] == "R15"


def test_validate_error_is_one_line(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "name: x\nworkspace: {rows: 2, cols: 2}\nrobots:\n  - {id: a, start: R9, task: x}\n"
    )
    result = run("validate", str(bad))
    assert result.returncode == 1
    assert result.stderr.strip() == (
        f"ltl-fleet validate: error: {bad}: robots[0].start: "
        "unknown region 'R9' (regions are R1..R4)"
    )
    assert "Traceback" not in result.stderr


def test_debug_shows_the_traceback(tmp_path) -> None:
    result = run("--debug", "validate", str(tmp_path / "missing.yaml"))
    assert result.returncode == 1 and "Traceback" in result.stderr


def test_validate_checks_tasks_and_names_the_field(tmp_path) -> None:
    bad = tmp_path / "task.yaml"
    bad.write_text(
        "name: x\nworkspace: {rows: 5, cols: 6}\nrobots:\n"
        "  - {id: a, start: R1, task: '[]<> R8'}\n  - {id: b, start: R2, task: '[]<> R99'}\n"
    )
    result = run("validate", str(bad))
    assert result.returncode == 1
    assert result.stderr.strip() == (
        f"ltl-fleet validate: error: {bad}: robots[1].task: task '[]<> R99': "
        "unknown proposition 'R99' (known: regions R1..R30)"
    )


def test_diagonal_moves_are_planned_but_not_run(tmp_path) -> None:
    """`planning.diagonal`: `plan` plans the 8-connected route; `validate` and `run` refuse
    the scenario in one line naming the field, before any robot stands in place for it
    (the navigation MPC drives only between regions that share an edge)."""
    diag = tmp_path / "diag.yaml"
    diag.write_text(
        "name: x\nplanning: {diagonal: true}\nworkspace: {rows: 3, cols: 3}\nrobots:\n"
        "  - {id: a, start: R1, task: '[]<> R9'}\n"
    )
    plan = run("plan", str(diag))
    assert plan.returncode == 0, plan.stderr
    assert "prefix     [R5, R9]" in plan.stdout  # two diagonal steps, not four edges
    why = (
        f"{diag}: planning.diagonal: expected false to run robots: the navigation MPC drives "
        "between regions that share an edge (thesis 4.3.1), not diagonally; `ltl-fleet "
        "plan` plans 8-connected moves"
    )
    out = str(tmp_path / "run")
    for command in (["validate", str(diag)], ["run", str(diag), "--lockstep", "--out", out]):
        result = run(*command)
        assert result.returncode == 1, result.stdout
        assert result.stderr.strip() == f"ltl-fleet {command[0]}: error: {why}"


@pytest.mark.parametrize("name", [*shipped_scenarios(), *shipped_scenarios("encounters")])
def test_every_shipped_scenario_is_described(name: str) -> None:
    """`ltl-fleet validate` prints every shipped scenario (each kind of person too)."""
    text = describe(load_scenario(name))
    assert text.count("\n  human ") == len(load_scenario(name).humans)


def test_validate_warns_of_robots_people_can_walk_into() -> None:
    result = run("validate", "encounters/crowd_commfree")
    assert result.returncode == 0, result.stderr
    warnings = [line for line in result.stderr.splitlines() if line.startswith("warning: ")]
    assert len(warnings) == 8  # four robots, two people
    assert "encounters/crowd_commfree: robot r0 cannot step out of the way of p0" in warnings[0]
    quiet = run("validate", "exp1_local")  # nobody walks
    assert "warning" not in quiet.stderr
