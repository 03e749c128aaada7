"""``ltl-fleet plan``: text and JSON output, and a one-line error per unplannable robot."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fleet.cli import main

UNSAT = """
name: unsat
workspace: {rows: 5, cols: 6, cell: 1.0, origin: R15, blocked: [R2, R7, R9, R14]}
robots:
  - {id: rosie0, start: R13, task: "[]<> R8 && [] !R8"}
  - {id: rosie1, start: R23, task: "[]<> R8 && []<> R20"}
  - {id: rosie2, start: R30, task: "[]<> R20 &&& R3"}
  - {id: rosie3, start: R29, task: "[]<> R22 && <> zz"}
  - {id: rosie4, start: R28, task: "[]<> R22"}
"""


def test_text_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "exp1_local"]) == 0
    out = capsys.readouterr().out
    assert "rosie0: task []<> R8 && []<> R20" in out
    assert "NBA        3 states, 8 edges" in out
    assert "prefix     [R8]" in out
    assert "suffix     [R14, R20, R14, R8]" in out
    assert "= 41" in out and "plan time" in out
    assert "rosie1: task []<> R17 && []<> R21" in out
    assert "keep_right" not in out  # no lanes, no word of them


def test_text_output_says_the_lanes_are_kept(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "encounters/crossing_lanes", "--robot", "west"]) == 0
    out = capsys.readouterr().out
    assert ", keep_right 0.5 (right-hand traffic: a move off its lane weighs 1.5 times" in out
    assert "suffix     [R15, R16, R17, R18, R19, R20, R21, R28, R35," in out


def test_json_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "exp2_local", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"regions", "robots"}
    assert len(doc["regions"]) == 30
    assert doc["regions"]["R15"] == [-0.5, -0.5, 0.5, 0.5]  # origin at R15's centre
    assert [r["id"] for r in doc["robots"]] == ["rosie0", "rosie1", "rosie2"]
    r1 = doc["robots"][1]
    assert set(r1) == {
        "id",
        "task",
        "start",
        "nba",
        "product",
        "prefix",
        "suffix",
        "cost",
        "plan_ms",
    }
    assert r1["start"] == "R13" and r1["task"] == "[]<> R26 && [] !R20"
    assert r1["nba"] == {"states": 2, "edges": 4}
    assert set(r1["product"]) == {"states", "edges"}
    assert r1["prefix"][-1] == "R26" and r1["suffix"] == ["R26"]
    assert r1["cost"] == {"prefix": 3, "suffix": 0, "total": 3}
    assert r1["plan_ms"] > 0
    assert doc["robots"][2]["cost"]["total"] == 100


def test_one_robot(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "exp3_hil_one", "--robot", "rosie2", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [r["id"] for r in doc["robots"]] == ["rosie2"]
    assert main(["plan", "exp3_hil_one", "--robot", "nobody"]) == 1
    assert "nobody" in capsys.readouterr().err


def test_unplannable_robots_exit_non_zero_one_line_each(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "unsat.yaml"
    path.write_text(UNSAT)
    assert main(["plan", str(path)]) == 1
    captured = capsys.readouterr()
    errors = captured.err.strip().splitlines()
    assert len(errors) == 4
    assert errors[0].startswith("ltl-fleet plan: error: robot rosie0: ")
    assert "unsatisfiable" in errors[0]
    assert "robot rosie1" in errors[1] and "R8 cannot be reached" in errors[1]
    assert "robot rosie2" in errors[2] and "syntax error at column 12" in errors[2]
    assert "robot rosie3" in errors[3] and "unknown proposition 'zz'" in errors[3]
    assert "rosie4: task []<> R22" in captured.out  # the others are still planned
    assert main(["plan", str(path), "--json"]) == 1
    assert capsys.readouterr().out == ""


def test_team_text_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "team_warehouse"]) == 0
    out = capsys.readouterr().out
    assert "team: task []<> R3 && []<> R16 && []<> R25 && []<> R12 && [] !R20" in out
    assert "safety     G!R20 (every robot)" in out
    assert "rosie1 -> GFR12, GFR16" in out and "rosie0 -> GFR3" in out
    assert "makespan 61, sum 68" in out
    assert "rosie1: task GFR12 & GFR16 & G!R20" in out
    assert "suffix     [R18, R17, R16, R17, R18, R12]" in out


def test_team_json_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "team_warehouse", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    team = doc["team"]
    assert team["task"] == "[]<> R3 && []<> R16 && []<> R25 && []<> R12 && [] !R20"
    assert team["allocation"] == {
        "rosie0": "GFR3 & G!R20",
        "rosie1": "GFR12 & GFR16 & G!R20",
        "rosie2": "GFR25 & G!R20",
    }
    assert team["cost"]["makespan"] == 61 and team["cost"]["sum"] == 68
    assert team["cost"]["makespan"] == max(r["cost"]["total"] for r in doc["robots"])
    assert [r["task"] for r in doc["robots"]] == list(team["allocation"].values())


def test_team_error_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "t.yaml"
    path.write_text(
        "name: t\nworkspace: {rows: 3, cols: 3, blocked: [R2, R4, R6, R8]}\n"
        "robots: [{id: a, start: R1}]\nteam: {task: '[]<> R5'}\n"
    )
    assert main(["plan", str(path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == "ltl-fleet plan: error: team task '[]<> R5': no robot of a can do GFR5"
