"""Equal-cost routes: the plan takes the one through the lowest-numbered regions, the rule
that reproduces the routes of the thesis' Tables 6.1 and 6.2 (`agents.planning.tie_break`)."""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from agents.planning.planner import RobotPlanner
from agents.planning.tie_break import lowest_walk
from protocol.scenario import load_scenario


def _grid(rows: int, cols: int) -> sp.csr_matrix:
    """4-connected grid, unit weights, state ``r * cols + c``."""
    edges = []
    for r in range(rows):
        for c in range(cols):
            u = r * cols + c
            if c + 1 < cols:
                edges += [(u, u + 1), (u + 1, u)]
            if r + 1 < rows:
                edges += [(u, u + cols), (u + cols, u)]
    src, dst = np.array(edges).T
    n = rows * cols
    return sp.csr_matrix((np.ones(len(edges)), (src, dst)), shape=(n, n))


def test_the_walk_back_takes_the_lowest_key_predecessor_at_every_tie() -> None:
    g = _grid(3, 3)
    dist, pred = dijkstra(g, directed=True, indices=0, return_predecessors=True)
    rev = g.T.tocsr()
    # six shortest routes from 0 to 8; 8's predecessors at distance 3 are 5 and 7, 5's are
    # 2 and 4, ...
    assert lowest_walk(rev, dist, pred, 8, np.arange(9)) == [0, 1, 2, 5, 8]
    # another order of the states, another route, the same length
    key = np.arange(9)[::-1].copy()
    assert lowest_walk(rev, dist, pred, 8, key) == [0, 3, 6, 7, 8]
    assert lowest_walk(rev, dist, pred, 0, key) == [0]


def test_a_cycle_back_to_the_source_leaves_it_first() -> None:
    g = _grid(2, 2)  # 0 1 / 2 3: the square 0 -> 1 -> 3 -> 2 -> 0 or back
    dist, pred = dijkstra(g, directed=True, indices=0, return_predecessors=True)
    rev = g.T.tocsr()
    # the shortest cycle through 0 has length 2 (there and back): via 1, the lower
    assert lowest_walk(rev, dist, pred, 0, np.arange(4), target_dist=2.0) == [0, 1, 0]
    # a zero-cost stay closes a cycle of length 0
    coo = g.tocoo()
    loops = np.arange(4)
    stay = sp.csr_matrix(
        (
            np.r_[coo.data, np.zeros(4)],
            (np.r_[coo.row, loops], np.r_[coo.col, loops]),
        ),
        shape=(4, 4),
    )
    assert stay.nnz == g.nnz + 4  # the stays are stored (zero-cost edges)
    dist, pred = dijkstra(stay, directed=True, indices=0, return_predecessors=True)
    assert lowest_walk(stay.T.tocsr(), dist, pred, 0, np.arange(4), target_dist=0.0) == [0, 0]


def test_experiment_1_rosie1_takes_the_thesis_route_from_r17_to_r21() -> None:
    # Table 6.1: R17 R16 R15 R21 (R17 R23 R22 R21 is as short; the thesis' is the one
    # through lower numbers). Ours joins its cycle at the start R23: no prefix.
    plan = RobotPlanner.from_scenario(load_scenario("exp1_local"), "rosie1").plan()
    assert plan.prefix_regions == ()
    assert plan.suffix_regions == ("R17", "R16", "R15", "R21", "R22", "R23")
    assert plan.cost.total == 60


def test_experiment_2_rosie2_takes_the_thesis_route_from_r11_to_r27() -> None:
    # Table 6.2's prefix: ... R11 R10 R9 R15 R21 R27: down the middle column, past the
    # robots parked in R15 and R26 (where the thesis' conflicts come from)
    plan = RobotPlanner.from_scenario(load_scenario("exp2_local"), "rosie2").plan()
    suffix = plan.suffix_regions
    i = suffix.index("R11")
    assert suffix[i : i + 6] == ("R11", "R10", "R9", "R15", "R21", "R27")
    assert plan.cost.total == 100


def test_the_rule_is_the_scenarios_choice_and_the_search_s_route_is_as_short() -> None:
    scenario = load_scenario("exp1_local")
    assert scenario.planning.ties == "lowest"
    searched = dataclasses.replace(
        scenario, planning=dataclasses.replace(scenario.planning, ties="search")
    )
    plan = RobotPlanner.from_scenario(searched, "rosie1").plan()
    assert plan.suffix_regions == ("R17", "R23", "R22", "R21", "R22", "R23")
    assert plan.cost.total == 60


def _crossing_east_at(region: str) -> tuple[RobotPlanner, object]:
    """The crossing's east robot (``[]<> R22 && []<> R28`` from R28) tracked into
    ``region``, beside its street's centre row (R22 ... R28)."""
    planner = RobotPlanner.from_scenario(load_scenario("encounters/crossing"), "east")
    return planner, planner.advance(planner.initial_belief(), region)


def _to_goal(plan, goal: str) -> tuple[str, ...]:
    regions = (*plan.prefix_regions, *plan.suffix_regions)
    return regions[: regions.index(goal) + 1]


def test_a_shunned_way_is_left_for_an_equally_short_route_to_the_next_goal() -> None:
    # From R21 (the row below the centre row's east end) to the goal R22: 7 moves by many
    # routes. The robot just passed is in the centre row: a re-plan that shuns it keeps to
    # the lower row, as short.
    planner, belief = _crossing_east_at("R21")
    plain = planner.plan(belief)
    centre = ("R23", "R24", "R25", "R26", "R27", "R28")
    # the optimal lasso enters its cycle at R28 and drives the centre row to R22
    assert plain.prefix_regions == ("R28",)
    assert _to_goal(plain, "R22") == ("R28", "R27", "R26", "R25", "R24", "R23", "R22")
    shunned = planner.plan(belief, shun=centre)
    route = _to_goal(shunned, "R22")
    assert route == ("R20", "R19", "R18", "R17", "R16", "R15", "R22")
    # the same distance to the goal and the same cycle from there on (entered at R22 now:
    # the prefix cost takes the stretch the cycle's cost counted before)
    assert shunned.prefix_regions == route
    assert shunned.cost.prefix == plain.cost.prefix + 6
    assert shunned.cost.suffix == plain.cost.suffix
    assert sorted(shunned.suffix_regions) == sorted(plain.suffix_regions)
    assert planner.plan(belief, shun=()) is plain  # no shun: the cached optimal plan


def test_a_route_that_cannot_enter_fewer_shunned_regions_is_the_search_s() -> None:
    # The goal itself is shunned (a robot stands beside it, a door every route passes):
    # no route enters fewer shunned regions, so the plan is the plain one, not another
    # equally short one picked by the tie order.
    planner, belief = _crossing_east_at("R21")
    plain = planner.plan(belief)
    assert planner.plan(belief, shun=("R22",)).prefix_regions == plain.prefix_regions


def test_a_shunned_region_no_equally_short_route_avoids_is_kept() -> None:
    # R23 is on every shortest route from R24 to R22: the plan is the plain one.
    planner, belief = _crossing_east_at("R27")
    belief = planner.advance(planner.advance(planner.advance(belief, "R26"), "R25"), "R24")
    plain = planner.plan(belief)
    shunned = planner.plan(belief, shun=("R23",))
    assert _to_goal(shunned, "R22") == _to_goal(plain, "R22") == ("R23", "R22")
    assert shunned.cost.total == plain.cost.total
