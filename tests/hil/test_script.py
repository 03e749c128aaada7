"""Teleop scripts (hil/script.py): grammar, timeline, errors naming file:line and the token,
and the scripted operators shipped with the experiment-3 scenarios."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import pytest

from hil.errors import ScriptError
from hil.mixing import MixedInitiative
from hil.script import load_script, parse_script
from hil.teleop import RELEASED, InputSample
from protocol.scenario import load_scenario, shipped_scenarios
from tests.harness import ltl_fleet_command

GOOD = """\
# a comment line
1.0   0.4  0.0  0.0    # forward
2.5   0.0  0.2 -0.3
3.0   release
4.0   0.0  0.0  0.8
5.0   end
"""


def test_timeline() -> None:
    script = parse_script(GOOD, "demo.txt")
    assert script.sample(0.0) == RELEASED  # before the first entry
    assert script.sample(0.999) == RELEASED
    assert script.sample(1.0) == InputSample(0.4, 0.0, 0.0, True)
    assert script.sample(2.4) == InputSample(0.4, 0.0, 0.0, True)
    assert script.sample(2.5) == InputSample(0.0, 0.2, -0.3, True)
    assert script.sample(3.0) == RELEASED
    assert script.sample(4.5) == InputSample(0.0, 0.0, 0.8, True)
    assert script.sample(5.0) == RELEASED
    assert not script.finished(4.99) and script.finished(5.0)
    assert script.end_time == 5.0
    assert script.active_intervals() == [
        (1.0, 2.5, (0.4, 0.0, 0.0)),
        (2.5, 3.0, (0.0, 0.2, -0.3)),
        (4.0, 5.0, (0.0, 0.0, 0.8)),
    ]


def test_release_may_end_a_script_and_keywords_ignore_case() -> None:
    script = parse_script("0 0.1 0 0\n1 RELEASE\n", "x.txt")
    assert script.finished(1.0) and script.sample(0.5).deadman


@pytest.mark.parametrize(
    ("text", "line", "token"),
    [
        ("1.0 0.4 0.0\n2 end\n", 1, "3 tokens"),
        ("1.0 0.4 0.0 0.0 7\n2 end\n", 1, "'7'"),
        ("1.0 fast 0.0 0.0\n2 end\n", 1, "vx 'fast' is not a number"),
        ("1.0 0.1 0.0 0.0\n2.0 0.1 nan 0.0\n3 end\n", 2, "vy 'nan'"),
        ("x 0.1 0.0 0.0\n2 end\n", 1, "time 'x'"),
        ("-1 0.1 0.0 0.0\n2 end\n", 1, "time '-1' is negative"),
        ("1 0.1 0 0\n# c\n1 0.2 0 0\n3 end\n", 3, "time '1' is not after"),
        ("1 0.6 0 0\n2 end\n", 1, "vx '0.6' exceeds the human limit 0.5 m/s"),
        ("1 0 0 -0.9\n2 end\n", 1, "w '-0.9' exceeds the human limit 0.8 rad/s"),
        ("1 stop\n", 1, "'stop' is not 'release' or 'end'"),
        ("1 0.1 0 0\n2 end\n3 0.1 0 0\n", 3, "after 'end' (line 2)"),
        ("1 0.1 0 0\n\n2 0.2 0 0  # no release\n", 3, "last entry must be"),
    ],
)
def test_errors_name_file_line_and_token(text: str, line: int, token: str) -> None:
    with pytest.raises(ScriptError) as info:
        parse_script(text, "ops/bad.txt")
    message = str(info.value)
    assert message.startswith(f"ops/bad.txt:{line}: "), message
    assert token in message


def test_an_empty_script_is_an_error() -> None:
    with pytest.raises(ScriptError, match=r"empty.txt: no entries"):
        parse_script("# nothing\n\n", "empty.txt")


def test_load_script_names_a_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ScriptError, match="cannot read"):
        load_script(tmp_path / "missing.txt")


def _scenarios_with_teleop() -> list[str]:
    return [n for n in shipped_scenarios() if load_scenario(n).teleop]


def test_the_experiment_3_scenarios_have_scripted_operators() -> None:
    names = set(_scenarios_with_teleop())
    assert {"exp3_hil_one", "exp3_hil_two", "exp3_hil_one_trap"} <= names
    assert [t.robot for t in load_scenario("exp3_hil_one").teleop] == ["rosie1"]
    assert [t.robot for t in load_scenario("exp3_hil_two").teleop] == ["rosie0", "rosie1"]


@pytest.mark.parametrize("name", ["exp3_hil_one", "exp3_hil_two", "exp3_hil_one_trap"])
def test_shipped_scripts_parse_within_the_limits_and_the_run(name: str) -> None:
    sc = load_scenario(name)
    for spec in sc.teleop:
        script = load_script(spec.script, sc.hil.v_max, sc.hil.w_max)
        assert script.end_time <= sc.duration
        assert script.active_intervals(), spec.script


def _spins(name: str, robot: str) -> list[float]:
    """Net yaw [rad] of each pure-rotation interval, at the robot's 0.35 rad/s limit (the
    mixed command saturates there whatever the MPC adds, as long as it adds < 0.45)."""
    sc = load_scenario(name)
    spec = next(t for t in sc.teleop if t.robot == robot)
    w_max = sc.robot(robot).params.w_max
    out = []
    for a, b, (vx, vy, w) in load_script(spec.script).active_intervals():
        if vx == vy == 0.0 and w != 0.0:
            out.append(math.copysign(w_max, w) * (b - a))
    return out


def test_exp3_one_spins_rosie1_180_degrees_at_60_s() -> None:
    sc = load_scenario("exp3_hil_one")
    script = load_script(sc.teleop[0].script)
    assert not any(script.sample(t / 10).deadman for t in range(600))  # nothing before 60 s
    spins = _spins("exp3_hil_one", "rosie1")
    assert spins and abs(abs(spins[0]) - math.pi) < 0.05 and abs(spins[0]) < math.pi
    # human inputs through [100 s, 145 s] (thesis)
    assert all(script.sample(t).deadman for t in range(100, 145))


def test_exp3_two_drives_both_robots_from_about_30_s() -> None:
    sc = load_scenario("exp3_hil_two")
    for spec in sc.teleop:
        script = load_script(spec.script)
        first = script.active_intervals()[0][0]
        assert 28.0 <= first <= 35.0
        assert any(abs(abs(s) - math.pi) < 0.05 for s in _spins("exp3_hil_two", spec.robot))


def test_the_trap_variant_forbids_a_region_its_operator_drives_into() -> None:
    sc = load_scenario("exp3_hil_one_trap")
    rosie1 = sc.robot("rosie1")
    assert "[] !R24" in rosie1.task
    law = MixedInitiative.from_scenario(sc, "rosie1")
    # The robot's own regions keep full authority; the exploring drive toward R24 does not.
    for region in ("R22", "R28"):
        assert (
            law.step(0.0, (*sc.workspace.center(region), 0.0), (0, 0, 0), traps=["R24"]).kappa_t
            == 1
        )
    assert law.step(0.0, (2.0, 1.0, 0.0), (0, 0, 0), traps=["R24"]).kappa_t == 0.0
    script = load_script(sc.teleop[0].script)
    assert script.sample(105.0) == InputSample(0.5, 0.0, 0.0, True)  # driving +x, toward R24


@pytest.mark.parametrize("name", ["exp3_hil_one", "exp3_hil_two", "exp3_hil_one_trap"])
def test_scenarios_validate(name: str) -> None:
    out = subprocess.run(
        [*ltl_fleet_command(), "validate", name], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert "teleop" in out.stdout
