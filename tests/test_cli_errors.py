"""Bad input at the edges (issue 9): one readable line each, exact messages, no traceback."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from tests.harness import ltl_fleet_command


def one_line(*args: str, cwd: Path | None = None) -> tuple[int, str]:
    done = subprocess.run(
        [*ltl_fleet_command(), *args], capture_output=True, text=True, timeout=60, cwd=cwd
    )
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    return done.returncode, lines[0]


@pytest.fixture
def unsat(tmp_path: Path) -> Path:
    path = tmp_path / "unsat.yaml"
    path.write_text(
        "name: unsat\nworkspace: {rows: 5, cols: 6}\n"
        'robots:\n  - {id: r0, start: R1, task: "[]<> R8 && [] !R8"}\n'
    )
    return path


def test_unsatisfiable_task(unsat: Path) -> None:
    why = "robot r0: task '[]<> R8 && [] !R8' is unsatisfiable: no infinite word satisfies it"
    assert one_line("agent", "--scenario", str(unsat), "--robot", "r0") == (
        1,
        f"ltl-fleet agent: error: {why}",
    )
    assert one_line("run", str(unsat), "--lockstep") == (1, f"ltl-fleet run: error: {why}")


def test_walled_in_goal(tmp_path: Path) -> None:
    path = tmp_path / "walled.yaml"
    path.write_text(
        "name: walled\nworkspace: {rows: 3, cols: 3, blocked: [R2, R4, R6, R8]}\n"
        "robots:\n  - {id: r0, start: R1, task: '[]<> R5'}\n"
    )
    code, line = one_line("agent", "--scenario", str(path), "--robot", "r0")
    assert code == 1
    assert line == (
        "ltl-fleet agent: error: robot r0: task '[]<> R5' cannot be satisfied from R1: "
        "the product has no accepting cycle: no run of this workspace satisfies the task "
        "(R5 cannot be reached; blocked: R2, R4, R6, R8)"
    )


def test_unknown_robot_id() -> None:
    assert one_line("agent", "--scenario", "exp1_local", "--robot", "rosie9") == (
        1,
        "ltl-fleet agent: error: exp1_local: robots: no robot 'rosie9' (robots: rosie0, rosie1)",
    )


def test_missing_config_file() -> None:
    assert one_line("sim", "--scenario", "exp1_local", "--config", "nope.json5") == (
        1,
        "ltl-fleet sim: error: nope.json5: no such Zenoh config file",
    )


def test_missing_scenario_file() -> None:
    code, line = one_line("run", "nothere.yaml", "--lockstep")
    assert code == 1
    assert line.startswith(
        "ltl-fleet run: error: nothere.yaml: no such scenario file (shipped scenarios: "
    )
