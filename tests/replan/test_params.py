"""The scenario's ``replan`` section: Algorithm 2's parameters with documented defaults."""

from __future__ import annotations

import pytest

from protocol.scenario import ReplanParams, ScenarioError, load_scenario, parse_scenario


def _doc(replan: dict) -> dict:
    return {
        "name": "t",
        "workspace": {"rows": 2, "cols": 2},
        "robots": [{"id": "r0", "start": "R1", "task": "[]<> R4"}],
        "replan": replan,
    }


def test_defaults_are_the_thesis_values_and_ours() -> None:
    p = load_scenario("exp2_local").replan
    assert p == ReplanParams()
    assert (p.eta, p.n_max, p.tau_s) == (0.3, 400, 0.5)
    assert (p.goal_bias, p.trap_margin, p.conflict_hysteresis) == (0.1, 0.1, 0.05)
    assert p.shortcut is True


def test_fields_are_read_and_checked() -> None:
    sc = parse_scenario(_doc({"goal_bias": 0.0, "trap_margin": 0.0, "shortcut": False}), "t")
    assert sc.replan.goal_bias == 0.0 and sc.replan.shortcut is False
    for bad in (
        {"goal_bias": 1.5},
        {"trap_margin": -0.1},
        {"progress_distance": 0},
        {"shortcut": 1},
        {"prediction_horizon": -1},
    ):
        with pytest.raises(ScenarioError, match="replan"):
            parse_scenario(_doc(bad), "t")
