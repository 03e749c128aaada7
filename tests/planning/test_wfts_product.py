"""The workspace transition system (thesis 3.2.1, 4.3.1, 4.1.2) and the product automaton
(3.2.4), checked against a networkx product built edge by edge."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from agents.planning.errors import PlanningError
from agents.planning.ltl import parse_task
from agents.planning.planner import RobotPlanner
from agents.planning.product import build_product
from agents.planning.transition_system import NO_ACTION, build_transition_system, off_lane
from agents.planning.translation import translate
from protocol.scenario import load_scenario
from tests.planning.conftest import grid_scenario, random_product, scenario_from_yaml

PICK_AND_PLACE = """
name: pick-and-place
workspace:
  rows: 3
  cols: 4
  cell: 1.0
  labels: {R4: [r4], R6: [r4]}
actions:
  initial: unloaded
  actions:
    - {name: pick, region: R9, from: unloaded, to: loaded, cost: 0.5}
    - {name: drop, region: R3, from: loaded, to: unloaded, cost: 0.5}
robots:
  - {id: r0, start: R1, task: "[]<> loaded && []<> unloaded && [] !r4"}
"""


def edge_set(ts) -> dict[tuple[int, int], tuple[float, int]]:
    out = {}
    for x in range(ts.num_states):
        for k in range(ts.indptr[x], ts.indptr[x + 1]):
            out[(x, int(ts.indices[k]))] = (float(ts.weights[k]), int(ts.action[k]))
    return out


def test_thesis_grid_four_connected() -> None:
    ts = build_transition_system(load_scenario("exp1_local"))
    assert ts.num_states == 30
    assert ts.num_edges == 30 + 2 * (5 * 5 + 4 * 6)  # stays + moves both ways
    edges = edge_set(ts)
    r8, r9, r14, r15 = (ts.state(r) for r in ("R8", "R9", "R14", "R15"))
    assert edges[(r8, r9)] == (1.0, NO_ACTION)
    assert edges[(r8, r14)] == (1.0, NO_ACTION)
    assert edges[(r8, r8)] == (0.0, NO_ACTION)
    assert (r8, r15) not in edges  # diagonal
    assert ts.labels(r8) == ("R8",)
    for x in range(ts.num_states):  # CSR rows sorted by target
        row = ts.indices[ts.indptr[x] : ts.indptr[x + 1]]
        assert np.all(np.diff(row) > 0)


def test_diagonal_moves_do_not_cut_blocked_corners() -> None:
    sc = grid_scenario(3, 3, "[]<> R9", diagonal=True, blocked=["R2"])
    ts = build_transition_system(sc)
    edges = edge_set(ts)
    r1, r4, r5, r6 = (ts.state(r) for r in ("R1", "R4", "R5", "R6"))
    assert edges[(r4, ts.state("R8"))][0] == pytest.approx(math.sqrt(2))
    assert (r1, r5) not in edges  # would graze the blocked R2
    assert (r4, ts.state("R2") if False else r5) in edges
    assert (r5, r6) in edges
    with pytest.raises(PlanningError, match="blocked"):
        ts.state("R2")
    full = build_transition_system(grid_scenario(5, 6, "[]<> R9", diagonal=True))
    assert full.num_edges == 30 + 2 * (5 * 5 + 4 * 6) + 2 * 2 * (4 * 5)


def test_action_dimension() -> None:
    sc = scenario_from_yaml(PICK_AND_PLACE)
    ts = build_transition_system(sc)
    assert ts.loads == ("unloaded", "loaded")
    assert ts.num_states == 12 * 2
    edges = edge_set(ts)
    for (x, y), (_w, a) in edges.items():
        same_region = ts.region_of[x] == ts.region_of[y]
        same_load = ts.load_of[x] == ts.load_of[y]
        assert same_region or same_load  # one dimension at a time
        if a != NO_ACTION:
            assert same_region and not same_load
    pick = (ts.state("R9", "unloaded"), ts.state("R9", "loaded"))
    drop = (ts.state("R3", "loaded"), ts.state("R3", "unloaded"))
    assert edges[pick] == (0.5, ts.action_names.index("pick"))
    assert edges[drop] == (0.5, ts.action_names.index("drop"))
    assert (ts.state("R3", "unloaded"), ts.state("R3", "loaded")) not in edges
    assert ts.labels(ts.state("R4", "loaded")) == ("R4", "r4", "loaded")
    assert ts.state("R1") == ts.state("R1", "unloaded")  # the initial load


def test_the_lane_is_the_right_half_of_a_street_looking_along_the_move() -> None:
    # Rows go up (+y), columns right (+x): a 3-row street running east-west.
    street = np.ones((3, 7), dtype=bool)
    east, west = off_lane(street, 0, 1), off_lane(street, 0, -1)
    assert not east[0].any() and east[1:].all()  # eastbound: the south row is the lane
    assert not west[2].any() and west[:2].all()  # westbound: the north row; centre: neither
    narrow = np.zeros((5, 5), dtype=bool)
    narrow[:, 2] = True  # a one-cell corridor has no lane to keep
    assert not off_lane(narrow, 1, 0).any() and not off_lane(narrow, -1, 0).any()
    two = np.ones((4, 2), dtype=bool)  # two columns: northbound keeps to the east one
    assert off_lane(two, 1, 0).tolist() == [[True, False]] * 4
    assert off_lane(two, -1, 0).tolist() == [[False, True]] * 4
    # Runs stop at a blocked cell or the map's edge; a side street counts as across.
    tee = np.zeros((4, 3), dtype=bool)
    tee[1:, :] = True
    tee[0, 1] = True  # a one-cell bay south of the street's middle
    assert off_lane(tee, 0, 1)[1].tolist() == [False, False, False]  # 1 on the right < 2
    assert off_lane(tee, 0, -1)[1].tolist() == [True, True, True]  # 2 on the right >= 0, 1
    assert off_lane(tee, 0, -1)[0].tolist() == [False, True, False]  # blocked: never off


def test_keep_right_weighs_moves_out_of_the_lane_and_plans_drive_in_it() -> None:
    plain = load_scenario("encounters/crossing")
    lanes = dataclasses.replace(plain, planning=dataclasses.replace(plain.planning, keep_right=0.5))
    ts0, ts = build_transition_system(plain), build_transition_system(lanes)
    assert np.array_equal(ts0.indices, ts.indices) and set(ts0.weights) == {0.0, 1.0}
    w = {(a, b): ts.edge(ts.state(a), ts.state(b)).weight for a, b in (
        ("R22", "R23"), ("R23", "R22"), ("R15", "R16"), ("R16", "R15"), ("R29", "R30"),
        ("R30", "R29"), ("R22", "R15"), ("R22", "R22"),
    )}  # fmt: skip
    assert w == {
        ("R22", "R23"): 1.5, ("R23", "R22"): 1.5,  # the centre line, either way
        ("R15", "R16"): 1.0, ("R16", "R15"): 1.5,  # the south row: eastbound's lane
        ("R29", "R30"): 1.5, ("R30", "R29"): 1.0,  # the north row: westbound's
        ("R22", "R15"): 1.0, ("R22", "R22"): 0.0,  # into the lane at the street's end
    }  # fmt: skip
    legs = {}
    for r in lanes.robots:
        plan = RobotPlanner.from_scenario(lanes, r.id).plan()
        legs[r.id] = [s.region for s in (*plan.prefix, *plan.suffix)]
        assert plan.cost.suffix == pytest.approx(16.0)  # no move out of the lane
    assert legs["west"] == [
        "R15", "R16", "R17", "R18", "R19", "R20", "R21", "R28",  # east in the south lane
        "R35", "R34", "R33", "R32", "R31", "R30", "R29", "R22",  # back in the north one
    ]  # fmt: skip
    assert legs["north"][:8] == ["R45", "R38", "R31", "R24", "R17", "R10", "R3", "R4"]


def test_edges_lookup_agrees_with_the_csr_and_names_a_missing_transition() -> None:
    for ts in (
        build_transition_system(scenario_from_yaml(PICK_AND_PLACE)),
        build_transition_system(grid_scenario(4, 5, "[]<> R9", diagonal=True, blocked=["R7"])),
    ):
        edges = edge_set(ts)
        pairs = list(edges)
        found = ts.edges([x for x, _ in pairs], [y for _, y in pairs])
        assert found.weights.tolist() == [edges[e][0] for e in pairs]
        assert found.actions.tolist() == [edges[e][1] for e in pairs]
    ts = build_transition_system(scenario_from_yaml(PICK_AND_PLACE))
    r1, r2, r6 = ts.state("R1"), ts.state("R2"), ts.state("R6")
    with pytest.raises(PlanningError, match="no transition R1/unloaded -> R6/unloaded"):
        ts.edges([r1, r1], [r2, r6])
    assert ts.edges([], []).weights.size == 0


@pytest.mark.parametrize("seed", range(6))
def test_product_matches_networkx_oracle(seed: int) -> None:
    case = random_product(seed)
    product, nba, graph, init, ours = case.product, case.nba, case.graph, case.initial, case.pid
    assert set(ours) == set(graph.nodes)  # exactly the forward-reachable pairs
    got = {}
    for p in range(product.num_states):
        for k in range(product.indptr[p], product.indptr[p + 1]):
            q = int(product.indices[k])
            key = (
                (int(product.ts_state[p]), int(product.nba_state[p])),
                (int(product.ts_state[q]), int(product.nba_state[q])),
            )
            got[key] = float(product.weights[k])
    want = {(u, v): d["weight"] for u, v, d in graph.edges(data=True)}
    assert got == want
    assert sorted(product.initial.tolist()) == sorted(ours[n] for n in init)
    for (x, s), p in ours.items():
        assert product.pid(x, s) == p
        assert product.accepting[p] == (s in nba.accepting)
        assert s in product.beta(x)
    # reverse adjacency: predecessor lists with forward edge ids
    for v in range(product.num_states):
        for k in range(product.rindptr[v], product.rindptr[v + 1]):
            e = int(product.redge[k])
            assert int(product.indices[e]) == v
            u = int(product.rindices[k])
            assert product.indptr[u] <= e < product.indptr[u + 1]


def test_forward_reachable_only() -> None:
    sc = grid_scenario(3, 3, "[]<> a && [] !c", labels={"R9": ["a"], "R5": ["c"]})
    ts = build_transition_system(sc)
    nba = translate(parse_task("[]<> a && [] !c", sc.propositions))
    product = build_product(ts, nba, ts.state("R1"))
    r5 = ts.state("R5")
    assert not (product.ts_state == r5).any()  # [] !c: nothing enters R5
    assert product.beta(r5) == frozenset()


def test_start_that_violates_the_task_gives_an_empty_product() -> None:
    sc = grid_scenario(2, 2, "[] !R1 && []<> R4")
    ts = build_transition_system(sc)
    nba = translate(parse_task("[] !R1 && []<> R4", sc.propositions))
    product = build_product(ts, nba, ts.state("R1"))
    assert product.num_states == 0 and product.initial.size == 0
