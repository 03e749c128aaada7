"""Scenario files: the shipped ones validate; broken ones say file, field and expectation."""

from __future__ import annotations

import copy
import textwrap
from pathlib import Path

import pytest
import yaml

from protocol.scenario import (
    ScenarioError,
    load_scenario,
    parse_scenario,
    shipped_scenarios,
)

THESIS_SCENARIOS = {
    "exp1_local",
    "exp1_commfree_human",
    "exp2_local",
    "exp2_commfree",
    "exp3_hil_one",
    "exp3_hil_two",
}


def test_the_six_thesis_scenarios_are_shipped() -> None:
    assert set(shipped_scenarios()) >= THESIS_SCENARIOS


@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_shipped_scenario_validates(name: str) -> None:
    scenario = load_scenario(name)
    assert scenario.robots
    ws = scenario.workspace
    for robot in scenario.robots:
        assert robot.start in ws and robot.start not in ws.blocked
        assert robot.params.safe_distance >= 2 * robot.params.radius


def test_thesis_defaults_and_table_6_1() -> None:
    s = load_scenario("exp1_local")
    assert (s.duration, s.coordination, s.namespace) == (140.0, "priority", "fleet")
    r0, r1 = s.robots
    assert (r0.id, r0.start, r0.priority) == ("rosie0", "R7", 0)
    assert (r1.id, r1.start, r1.priority) == ("rosie1", "R23", 1)
    p = r0.params
    assert (p.v_max, p.w_max, p.sensing_radius, p.safe_distance) == (0.35, 0.35, 0.8, 0.6)
    assert (p.radius, p.footprint) == (0.275, 0.64)
    assert s.planning.gamma == 10.0
    # Workspace of thesis 6.2: 5 x 6 one-metre regions, origin at the centre of R15.
    ws = s.workspace
    assert len(ws.regions) == 30
    assert ws.center("R15") == (0.0, 0.0)
    assert ws.bounds == (-2.5, -2.5, 3.5, 2.5)


def test_region_geometry() -> None:
    ws = load_scenario("exp1_local").workspace
    assert ws.center("R1") == (-2.0, -2.0)  # bottom-left
    assert ws.center("R6") == (3.0, -2.0)  # along +x
    assert ws.center("R7") == (-2.0, -1.0)  # one row up (+y)
    assert ws.box("R8") == (-1.5, -1.5, -0.5, -0.5)
    assert ws.region_at(0.0, 0.0) == "R15"
    assert ws.region_at(-0.5, -0.5) == "R15"  # lower edges belong to the region
    assert ws.region_at(3.5, 2.5) == "R30"  # the outer upper corner is inside
    assert ws.region_at(3.6, 0.0) is None
    assert ws.region_at(float("nan"), 0.0) is None
    assert ws.neighbours("R15") == ("R9", "R14", "R16", "R21")
    assert ws.neighbours("R1") == ("R2", "R7")
    assert set(ws.neighbours("R1", diagonal=True)) == {"R2", "R7", "R8"}
    assert ws.adjacent("R14", "R20") and not ws.adjacent("R14", "R21")
    assert ws.adjacent("R14", "R21", diagonal=True)
    assert ws.union_box("R14", "R20") == (-1.5, -0.5, -0.5, 1.5)


BASE = yaml.safe_load(
    textwrap.dedent(
        """
        name: test
        workspace: {rows: 5, cols: 6, cell: 1.0, origin: R15, blocked: [R20], labels: {R3: [base]}}
        robots:
          - {id: rosie0, start: R7, task: "[]<> R8", priority: 0}
          - {id: rosie1, start: R23, task: "[]<> R17", priority: 1}
        humans:
          - {id: human0, radius: 0.25, path: [[-2.0, 1.5, 0.0], [2.0, 1.5, 20.0]]}
        """
    )
)


def _broken(edit) -> dict:
    doc = copy.deepcopy(BASE)
    edit(doc)
    return doc


BROKEN = [
    (
        "unknown start region",
        lambda d: d["robots"][1].update(start="R31"),
        "robots[1].start",
        "unknown region 'R31'",
    ),
    (
        "duplicate id",
        lambda d: d["robots"][1].update(id="rosie0"),
        "robots[1].id",
        "duplicate robot id 'rosie0'",
    ),
    (
        "negative radius",
        lambda d: d["robots"][0].update(radius=-0.1),
        "robots[0].radius",
        "greater than 0",
    ),
    (
        "start blocked",
        lambda d: d["robots"][0].update(start="R20"),
        "robots[0].start",
        "R20 is blocked",
    ),
    (
        "missing task",
        lambda d: d["robots"][0].pop("task"),
        "robots[0].task",
        "required field is missing",
    ),
    (
        "task not a string",
        lambda d: d["robots"][0].update(task=3),
        "robots[0].task",
        "expected a non-empty string, got 3",
    ),
    (
        "typo field",
        lambda d: d["robots"][0].update(sensing_raduis=1.0),
        "robots[0].sensing_raduis",
        "unknown field",
    ),
    (
        "bad coordination",
        lambda d: d.update(coordination="chaos"),
        "coordination",
        "expected one of priority, comm_free",
    ),
    (
        "bad tie rule",
        lambda d: d.update(planning={"ties": "random"}),
        "planning.ties",
        "expected one of search, lowest, got 'random'",
    ),
    (
        "negative lane bias",
        lambda d: d.update(planning={"keep_right": -0.5}),
        "planning.keep_right",
        "expected a number in [0, inf], got -0.5",
    ),
    (
        "same start",
        lambda d: d["robots"][1].update(start="R7"),
        "robots[1].start",
        "already the start of rosie0",
    ),
    (
        "same priority",
        lambda d: d["robots"][1].update(priority=0),
        "robots[1].priority",
        "must be unique",
    ),
    (
        "safe distance below two radii",
        lambda d: d.update(defaults={"safe_distance": 0.5}),
        "defaults",
        "smaller than two body radii",
    ),
    (
        "unknown blocked region",
        lambda d: d["workspace"].update(blocked=["X1"]),
        "workspace.blocked[0]",
        "expected a region name R1..R30",
    ),
    (
        "human path outside",
        lambda d: d["humans"][0].update(path=[[9.0, 0.0, 0.0]]),
        "humans[0].path[0]",
        "outside the workspace",
    ),
    (
        "human path time backwards",
        lambda d: d["humans"][0].update(path=[[0, 0, 5.0], [1, 0, 2.0]]),
        "humans[0].path[1]",
        "strictly increase",
    ),
    (
        "human both path and walk",
        lambda d: d["humans"][0].update(random_walk={"speed": 1.0}),
        "humans[0]",
        "exactly one of",
    ),
    (
        "human id clashes robot",
        lambda d: d["humans"][0].update(id="rosie1"),
        "humans[0].id",
        "duplicate body id",
    ),
    (
        "bad id characters",
        lambda d: d["robots"][0].update(id="rosie/0"),
        "robots[0].id",
        "contains '/'",
    ),
    (
        "bad label",
        lambda d: d["workspace"].update(labels={"R3": ["Base Station"]}),
        "workspace.labels.R3[0]",
        "not a valid proposition",
    ),
    (
        "rows not an integer",
        lambda d: d["workspace"].update(rows=5.5),
        "workspace.rows",
        "expected an integer",
    ),
    ("no robots", lambda d: d.update(robots=[]), "robots", "at least one robot"),
    (
        "clock too slow for a reader of the clock alone",
        lambda d: d.update(sim={"clock_rate": 10}),
        "sim.clock_rate",
        "expected a number in [20, 10000], got 10",
    ),
    (
        "clock faster than the steps",
        lambda d: d.update(sim={"rate": 50, "clock_rate": 100}),
        "sim.clock_rate",
        "faster than the simulator's steps (sim.rate 50 Hz): expected at most 50",
    ),
    (
        "wheels slipping more than half the command",
        lambda d: d.update(sim={"slip": 0.8}),
        "sim.slip",
        "expected a number in [0, 0.5], got 0.8",
    ),
    (
        "slip without a correlation time",
        lambda d: d.update(sim={"slip": 0.05, "slip_time": 0}),
        "sim.slip_time",
        "expected a number greater than 0, got 0",
    ),
    (
        "a right of way that is not a yes or no",
        lambda d: d.update(replan={"right_of_way": "first"}),
        "replan.right_of_way",
        "expected true or false, got 'first'",
    ),
    (
        "footprint too big",
        lambda d: d.update(defaults={"footprint": 1.2}),
        "defaults",
        "does not fit",
    ),
]


@pytest.mark.parametrize(("case", "edit", "path", "message"), BROKEN, ids=[b[0] for b in BROKEN])
def test_broken_scenarios_name_file_field_and_expectation(
    case, edit, path: str, message: str
) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_scenario(_broken(edit), "broken.yaml")
    assert err.value.source == "broken.yaml"
    assert err.value.path == path, str(err.value)
    assert message in str(err.value)
    assert str(err.value).startswith(f"broken.yaml: {path}: ")


def test_base_document_is_valid() -> None:
    s = parse_scenario(copy.deepcopy(BASE), "ok.yaml")
    assert s.workspace.region_labels("R3") == ("R3", "base")
    assert "base" in s.propositions


def test_yaml_syntax_error_names_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("name: x\nrobots: [\n  {id: a\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    text = str(err.value)
    assert text.startswith(f"{path}: line ") and "YAML syntax error" in text


def test_duplicate_yaml_key_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "dup.yaml"
    path.write_text("name: x\nname: y\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert "duplicate key 'name'" in str(err.value)


def test_missing_file_lists_shipped_scenarios() -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario("no_such_scenario")
    assert "no such scenario file" in str(err.value) and "exp1_local" in str(err.value)
    assert "suites: encounters/<name> (" in str(err.value)


def test_missing_suite_scenario_lists_that_suite() -> None:
    """A wrong name in a suite lists the suite's scenarios, by the names that load."""
    with pytest.raises(ScenarioError) as err:
        load_scenario("encounters/walker")
    text = str(err.value)
    assert text.startswith("encounters/walker: ") and "shipped in encounters/: " in text
    listed = text.split("shipped in encounters/: ")[1].rstrip(")").split(", ")
    assert listed == list(shipped_scenarios("encounters")) and len(listed) >= 10
    assert "encounters/walker_at_robot" in listed and "exp1_local" not in text


def test_shipped_scenario_resolves_from_any_directory(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert load_scenario("exp2_local").name == "exp2-local-communication"
    assert load_scenario("scenarios/exp2_local.yaml").name == "exp2-local-communication"


def test_robot_lookup_lists_known_ids() -> None:
    s = load_scenario("exp1_local")
    with pytest.raises(ScenarioError) as err:
        s.robot("rosie9")
    assert "rosie0, rosie1" in str(err.value)


def test_robot_override_of_defaults() -> None:
    doc = copy.deepcopy(BASE)
    doc["defaults"] = {"v_max": 0.3}
    doc["robots"][1]["v_max"] = 0.2
    s = parse_scenario(doc, "x.yaml")
    assert s.robots[0].params.v_max == 0.3 and s.robots[1].params.v_max == 0.2
    assert s.robots[1].params.w_max == 0.35
