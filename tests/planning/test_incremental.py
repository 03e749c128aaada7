"""Blocking and freeing regions (a person in a doorway): F*, V and the plan repaired in
place, checked against full rebuilds on random block/unblock sequences."""

from __future__ import annotations

import numpy as np
import pytest

from agents.planning.errors import PlanningError, UnsatisfiableError
from agents.planning.incremental import PotentialField
from agents.planning.planner import RobotPlanner
from agents.planning.prefix_suffix import optimal_lasso
from protocol.scenario import load_scenario
from tests.planning.conftest import RANDOM_TASKS, grid_scenario, plan_satisfies, random_grid


def same_potential(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(
        np.array_equal(np.isinf(a), np.isinf(b))
        and np.allclose(a[np.isfinite(a)], b[np.isfinite(b)], rtol=1e-12, atol=1e-9)
    )


def check_next_hops(field: PotentialField) -> None:
    p = field.product
    nxt = field.toward_fstar()
    for u in np.flatnonzero(np.isfinite(field.V) & ~field.fstar).tolist():
        v = int(nxt[u])
        assert v >= 0 and not field.blocked[v]
        lo, hi = p.indptr[u], p.indptr[u + 1]
        k = lo + int(np.flatnonzero(p.indices[lo:hi] == v)[0])
        assert field.V[u] == pytest.approx(p.weights[k] + field.V[v])


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("limit", [None, 5])
def test_random_block_unblock_sequences_match_a_rebuild(seed: int, limit: int | None) -> None:
    rng = np.random.default_rng(300 + seed)
    rows, cols = ((4, 5), (5, 6), (3, 7))[seed % 3]
    static, labels = random_grid(rng, rows, cols, int(rng.integers(0, 3)))
    task = RANDOM_TASKS[seed % len(RANDOM_TASKS)]
    sc = grid_scenario(rows, cols, task, labels=labels, blocked=static, gamma=(10.0, 1.0)[seed % 2])
    planner = RobotPlanner.from_scenario(sc, "r0")
    planner.field.repair_limit = limit if limit is not None else planner.field.repair_limit
    belief = planner.initial_belief()
    free = [r for r in sc.workspace.free_regions if r != "R1"]
    blocked: list[str] = []
    try:
        plan = planner.plan(belief)
    except UnsatisfiableError:
        plan = None
    for _ in range(25):
        if blocked and (len(blocked) >= 5 or rng.random() < 0.45):
            region = blocked.pop(int(rng.integers(len(blocked))))
            planner.unblock(region)
        else:
            region = free[int(rng.integers(len(free)))]
            if region in blocked:
                continue
            blocked.append(region)
            planner.block(region)
        assert planner.blocked == frozenset(blocked)
        fresh = planner.field.rebuilt()
        assert np.array_equal(fresh.fstar, planner.fstar)
        assert same_potential(planner.V, fresh.V)
        check_next_hops(planner.field)
        # the repaired plan costs what a planner built with these regions blocked finds
        rebuilt = RobotPlanner.from_scenario(sc, "r0", blocked=blocked)
        try:
            want = rebuilt.plan().lasso.cost
        except UnsatisfiableError:
            want = None
        if plan is None:
            try:
                plan = planner.plan(belief)
            except UnsatisfiableError:
                assert want is None
                continue
        else:
            try:
                plan = planner.repair(plan, belief)
            except UnsatisfiableError:
                assert want is None
                plan = None
                continue
        assert want is not None and plan.lasso.cost == pytest.approx(want)
        assert not plan.regions_visited() & set(blocked)
        assert plan_satisfies(planner, plan)


def test_block_on_the_plan_reroutes_and_unblock_restores() -> None:
    planner = RobotPlanner.from_scenario(load_scenario("exp1_local"), "rosie0")
    belief = planner.initial_belief()
    plan = planner.plan(belief)
    assert plan.cost.total == 41
    rep = planner.block("R26")  # not on the plan: the plan stays, and is still optimal
    assert rep.blocked and rep.region == "R26"
    assert planner.repair(plan, belief) is plan
    planner.block("R14")  # the corridor between R8 and R20
    new = planner.repair(plan, belief)
    assert new is not plan and "R14" not in new.regions_visited()
    assert new.cost.total > plan.cost.total
    planner.unblock("R14")
    back = planner.repair(new, belief)
    assert back.cost.total == 41
    planner.unblock("R26")
    assert planner.blocked == frozenset()
    assert same_potential(planner.V, planner.field.rebuilt().V)


def test_blocking_the_goal_in_makes_the_task_unsatisfiable_until_freed() -> None:
    planner = RobotPlanner.from_scenario(grid_scenario(3, 3, "[]<> R9 && []<> R1"), "r0")
    belief = planner.initial_belief()
    for region in ("R6", "R8"):
        planner.block(region)
    assert not planner.fstar.any() and np.isinf(planner.V).all()
    with pytest.raises(UnsatisfiableError, match="R9 cannot be reached"):
        planner.plan(belief)
    assert planner.trap_regions(belief) >= {"R2", "R3", "R4"}
    planner.unblock("R8")
    assert planner.plan(belief).cost.total == 80  # R1 -> R9 -> R1 around R6


def test_a_robot_inside_a_blocked_region_can_leave() -> None:
    planner = RobotPlanner.from_scenario(
        grid_scenario(3, 3, "[]<> R9 && []<> R7", start="R5"), "r0"
    )
    belief = planner.initial_belief()
    planner.block("R5")  # someone steps next to the robot, into its region
    plan = planner.plan(belief)
    assert plan.start == "R5" and "R5" not in plan.regions_visited()
    assert np.isfinite(planner.potential("R5", belief.states))


def test_only_dynamic_regions_can_change() -> None:
    planner = RobotPlanner.from_scenario(grid_scenario(3, 3, "[]<> R9", blocked=["R5"]), "r0")
    with pytest.raises(PlanningError, match="static obstacle"):
        planner.block("R5")
    with pytest.raises(PlanningError, match="unknown region"):
        planner.block("R42")
    assert planner.unblock("R2").changed == 0  # not blocked: nothing to do
    assert planner.block("R2").blocked and planner.block("R2").changed == 0


def test_repair_uses_the_stored_distances_bound() -> None:
    """After an unblock far from anything useful the old plan is kept without replanning."""
    sc = grid_scenario(6, 6, "[]<> R8 && []<> R9", gamma=1.0)
    planner = RobotPlanner.from_scenario(sc, "r0", blocked=["R36"])
    belief = planner.initial_belief()
    plan = planner.plan(belief)
    planner.unblock("R36")
    assert planner.repair(plan, belief) is plan
    field = planner.field
    assert optimal_lasso(field, planner.product.initial, planner.gamma).cost == plan.lasso.cost
