"""Optimal prefix-suffix plans: the thesis' tables, the output notation, LTL semantics of
every plan (an evaluator independent of Spot), optimality against brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.planning.errors import UnsatisfiableError
from agents.planning.incremental import PotentialField
from agents.planning.plan import judge_lasso
from agents.planning.planner import RobotPlanner
from agents.planning.prefix_suffix import optimal_lasso
from protocol.scenario import load_scenario
from tests.planning.conftest import (
    RANDOM_TASKS,
    grid_scenario,
    holds,
    oracle_cost,
    oracle_product,
    plan_satisfies,
    random_grid,
    region_lassos,
    scenario_from_yaml,
)
from tests.planning.test_wfts_product import PICK_AND_PLACE

# thesis Tables 6.1-6.3: (scenario, robot, cost of the thesis' plan, our cost)
THESIS = [
    ("exp1_local", "rosie0", 41, 41),
    ("exp1_local", "rosie1", 61, 60),
    ("exp2_local", "rosie0", 3, 1),
    ("exp2_local", "rosie1", 3, 3),
    ("exp2_local", "rosie2", 101, 100),
    ("exp3_hil_one", "rosie0", 42, 41),
    ("exp3_hil_one", "rosie1", 20, 20),
    ("exp3_hil_one", "rosie2", 20, 20),
]


@pytest.mark.parametrize(("name", "robot", "thesis_cost", "ours"), THESIS)
def test_thesis_plans_cost_no_more_than_the_thesis(name, robot, thesis_cost, ours) -> None:
    scenario = load_scenario(name)
    planner = RobotPlanner.from_scenario(scenario, robot)
    plan = planner.plan()
    assert plan.cost.total <= thesis_cost
    assert plan.cost.total == pytest.approx(ours)
    assert plan.cost.total == pytest.approx(plan.cost.prefix + 10 * plan.cost.suffix)
    assert plan_satisfies(planner, plan)
    # notation: the suffix ends where the prefix ends, or at the start without a prefix
    end = plan.prefix_regions[-1] if plan.prefix else scenario.robot(robot).start
    assert plan.suffix_regions[-1] == end
    assert plan.start == scenario.robot(robot).start
    if "[] !R20" in planner.task.text:
        assert "R20" not in plan.regions_visited()


def test_thesis_table_6_1_rosie0_in_thesis_notation() -> None:
    plan = RobotPlanner.from_scenario(load_scenario("exp1_local"), "rosie0").plan()
    assert plan.prefix_regions == ("R8",)
    assert plan.suffix_regions == ("R14", "R20", "R14", "R8")
    assert (plan.cost.prefix, plan.cost.suffix, plan.cost.total) == (1, 4, 41)
    assert plan.next_action == "goto_R8"
    assert [s.action for s in plan.suffix] == ["goto_R14", "goto_R20", "goto_R14", "goto_R8"]


def test_stay_forever_suffix() -> None:
    plan = RobotPlanner.from_scenario(load_scenario("exp2_local"), "rosie1").plan()
    assert len(plan.prefix) == 3 and plan.prefix_regions[-1] == "R26"
    assert plan.suffix_regions == ("R26",)
    assert plan.suffix[0].action == "stay" and plan.cost.suffix == 0


def test_pick_and_place_task_of_thesis_4_1_plans() -> None:
    scenario = scenario_from_yaml(PICK_AND_PLACE)
    planner = RobotPlanner.from_scenario(scenario, "r0")
    plan = planner.plan()
    actions = [s.action for s in plan.steps]
    assert "pick" in actions and "drop" in actions
    assert plan_satisfies(planner, plan)
    assert not plan.regions_visited() & {"R4", "R6"}  # labelled r4
    cycle = [s.notation for s in plan.suffix]
    assert "pick" in cycle and "drop" in cycle  # loaded and unloaded infinitely often
    # R1 -> R2 -> R3 ... pick at R9, drop at R3; the cheapest cycle R3..R9..R3 avoiding r4
    assert plan.cost.suffix == pytest.approx(2 * 4 + 0.5 + 0.5)


def test_unsatisfiable_task_names_the_robot_and_why() -> None:
    planner = RobotPlanner.from_scenario(grid_scenario(3, 3, "[]<> R8 && [] !R8"), "r0")
    with pytest.raises(UnsatisfiableError) as info:
        planner.plan()
    assert "robot r0" in str(info.value)
    assert "unsatisfiable" in str(info.value)
    assert isinstance(info.value, RuntimeError)


def test_walled_in_goal_is_unsatisfiable() -> None:
    sc = grid_scenario(3, 3, "[]<> R9 && []<> R1", blocked=["R6", "R8"])
    with pytest.raises(UnsatisfiableError, match=r"R9 cannot be reached.*blocked: R6, R8"):
        RobotPlanner.from_scenario(sc, "r0").plan()


def test_judge_lasso_shortens_and_cuts_to_the_period() -> None:
    # prefix walks along the cycle before closing it: join earlier
    p, c = judge_lasso([7, 8, 14, 20, 14], [8, 14, 20, 14], True)
    assert (p, c) == ([7, 8], [14, 20, 14, 8])
    # a cycle that repeats itself is cut to its period
    p, c = judge_lasso([1, 2], [3, 2, 3, 2], True)
    assert (p, c) == ([1, 2], [3, 2])
    # stays vanish for stutter-invariant tasks; a pure stay stays
    p, c = judge_lasso([1, 1, 2, 2], [2, 2], True)
    assert (p, c) == ([1, 2], [2])
    p, c = judge_lasso([1, 1, 2], [2], False)
    assert (p, c) == ([1, 1, 2], [2])


@pytest.mark.parametrize("seed", range(40))
def test_optimal_against_brute_force_on_the_product(seed: int) -> None:
    """Our cost equals the minimum over every entry c and accepting f of
    d(P0, c) + gamma (d(c, f) + d(f, c)), computed by networkx all-pairs Dijkstra on an
    independently built product; and every plan satisfies its task."""
    rng = np.random.default_rng(1000 + seed)
    rows, cols = ((3, 4), (2, 5), (4, 4))[seed % 3]
    blocked, labels = random_grid(rng, rows, cols, int(rng.integers(0, 4)))
    task = RANDOM_TASKS[seed % len(RANDOM_TASKS)]
    gamma = (10.0, 1.0, 0.5, 0.0, 2.5)[seed % 5]
    sc = grid_scenario(
        rows, cols, task, labels=labels, blocked=blocked, gamma=gamma, diagonal=seed % 4 == 0
    )
    planner = RobotPlanner.from_scenario(sc, "r0")
    graph, init = oracle_product(planner.ts, planner.nba, planner.product.start)
    want = oracle_cost(graph, init, lambda n: n[1] in planner.nba.accepting, gamma)
    if math.isinf(want):
        with pytest.raises(UnsatisfiableError):
            planner.plan()
        return
    plan = planner.plan()
    assert plan.lasso.cost == pytest.approx(want)
    assert plan.cost.total <= plan.lasso.cost + 1e-9  # judging never makes it worse
    assert plan_satisfies(planner, plan)
    lasso = plan.lasso
    assert planner.fstar[lasso.accepting] and lasso.accepting in lasso.cycle
    assert lasso.cycle[-1] == lasso.prefix[-1]


def test_optimal_against_brute_force_when_the_goals_are_far() -> None:
    """Starts farther from F* than the first prefix search radius: the bound on the search
    from the accepting state (an entry near the start has V >= d(P0, f) - d(P0, c)) must
    never cut off the optimal entry."""
    far = 0
    for seed in range(30):
        rng = np.random.default_rng(5000 + seed)
        rows, cols = ((5, 14), (3, 20), (8, 9))[seed % 3]
        blocked, labels = random_grid(rng, rows, cols, int(rng.integers(0, 8)))
        gamma = (10.0, 1.0, 0.5, 2.5, 0.2, 30.0)[seed % 6]
        sc = grid_scenario(
            rows, cols, RANDOM_TASKS[seed % len(RANDOM_TASKS)], labels=labels,
            blocked=blocked, gamma=gamma, diagonal=seed % 4 == 0,
        )  # fmt: skip
        planner = RobotPlanner.from_scenario(sc, "r0")
        graph, init = oracle_product(planner.ts, planner.nba, planner.product.start)
        want = oracle_cost(graph, init, lambda n, p=planner: n[1] in p.nba.accepting, gamma)
        if math.isinf(want):
            continue
        assert planner.plan().lasso.cost == pytest.approx(want), seed
        far += planner.V[planner.product.initial].min() > 8.0
    assert far >= 3  # the case this test is about did occur


@pytest.mark.parametrize("seed", range(14))
def test_optimal_against_brute_force_over_region_lassos(seed: int) -> None:
    """On tiny grids, no lasso of regions (prefix <= 3 steps, cycle <= 5) that satisfies the
    task (by the evaluator) is cheaper than our plan, for tasks with at most two GF goals
    (with three or more, the degeneralisation order of the automaton can cost more, see the
    package docstring)."""
    rng = np.random.default_rng(2000 + seed)
    rows, cols = ((2, 2), (1, 4), (2, 3))[seed % 3]
    _, labels = random_grid(rng, rows, cols, 0)
    task = [t for t in RANDOM_TASKS if "[]<> c" not in t or "X" in t][seed % 10]
    gamma = (10.0, 1.0, 0.5, 3.0)[seed % 4]
    planner = RobotPlanner.from_scenario(
        grid_scenario(rows, cols, task, labels=labels, gamma=gamma), "r0"
    )
    try:
        ours = planner.plan().cost.total
    except UnsatisfiableError:
        ours = math.inf
    ts = planner.ts
    best = math.inf
    for prefix, cycle, pc, cc in region_lassos(ts, ts.state("R1"), 3, 5):
        cost = pc + gamma * cc
        if cost < best - 1e-12:
            word = [frozenset(ts.labels(x)) for x in [*prefix, *cycle]]
            if holds(task, word, len(prefix)):
                best = cost
    assert ours <= best + 1e-9


def test_gamma_zero_enters_the_nearest_cycle() -> None:
    sc = grid_scenario(1, 6, "[]<> R6", start="R1", gamma=0.0)
    planner = RobotPlanner.from_scenario(sc, "r0")
    plan = planner.plan()
    assert plan.cost.total == 0.0  # the start is on a closed walk through R6
    assert plan_satisfies(planner, plan)


def test_lasso_from_several_start_states() -> None:
    sc = grid_scenario(3, 3, "[]<> R9 && []<> R1")
    planner = RobotPlanner.from_scenario(sc, "r0")
    field = PotentialField(planner.product)
    states = np.flatnonzero(planner.product.ts_state == planner.ts.state("R5"))
    lasso = optimal_lasso(field, states, 10.0)
    assert lasso.prefix[0] in set(states.tolist())
    assert lasso.cost == pytest.approx(min(optimal_lasso(field, [s], 10.0).cost for s in states))
