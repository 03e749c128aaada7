"""`RobotPlanner`: one robot's task, automaton, wFTS, product, F* and V, and every query its
agent makes at run time (belief tracking, liveness, trap regions, replanning, blocking).

Built once per robot (`RobotPlanner.from_scenario`); the queries are pure functions of the
planner's current blocked set and cheap enough for a 10 Hz control tick (microseconds for
tracking and liveness, cached trap maps and plans, milliseconds for a replan on the thesis'
grid). `block`/`unblock` are the only mutations; ``revision`` counts them.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Collection, Iterable, Iterator, Mapping

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, dijkstra

from agents.planning import liveness, tracking
from agents.planning.buchi import Buchi
from agents.planning.counter_automaton import surveillance_pattern
from agents.planning.errors import PlanningError, TaskError, UnsatisfiableError
from agents.planning.incremental import PotentialField, Repair
from agents.planning.ltl import Task, parse_task
from agents.planning.plan import Plan, make_plan
from agents.planning.prefix_suffix import Lasso, optimal_lasso
from agents.planning.product import Product, build_product
from agents.planning.tracking import Belief
from agents.planning.transition_system import TransitionSystem, build_transition_system
from agents.planning.translation import translate
from protocol.scenario import Scenario

__all__ = ["RobotPlanner", "task_propositions"]

_CACHE = 32


class _Propositions:
    """`Scenario.propositions` (regions, labels, load states, in that order) as a collection
    whose membership test does not list the regions (cheap on large grids)."""

    def __init__(self, scenario: Scenario) -> None:
        self._workspace = scenario.workspace
        extra = dict.fromkeys(p for labels in scenario.workspace.labels.values() for p in labels)
        if scenario.actions is not None:
            extra.update(dict.fromkeys(scenario.actions.states))
        self._extra = tuple(extra)
        self._extra_set = frozenset(extra)

    def __contains__(self, name: object) -> bool:
        return name in self._extra_set or name in self._workspace

    def __iter__(self) -> Iterator[str]:
        yield from self._workspace.regions
        yield from self._extra

    def __len__(self) -> int:
        return self._workspace.rows * self._workspace.cols + len(self._extra)


def task_propositions(scenario: Scenario) -> Collection[str]:
    """The propositions a task may use (`Scenario.propositions`: regions, labels, load
    states), as a collection whose membership test is O(1) on any grid."""
    return _Propositions(scenario)


class RobotPlanner:
    """The planning core of one robot (see the package docstring for the API tour)."""

    def __init__(
        self,
        task: Task,
        nba: Buchi,
        ts: TransitionSystem,
        product: Product,
        gamma: float,
        robot_id: str = "",
        blocked: Iterable[str] = (),
        ties: str = "search",
    ) -> None:
        self.robot_id = robot_id
        self.ties = ties
        """which of equally short routes a plan takes (scenario ``planning.ties``)"""
        self.task = task
        self.nba = nba
        self.ts = ts
        self.product = product
        self.gamma = float(gamma)
        ws = ts.workspace
        self.field = PotentialField(product, [ws.index(self._dynamic(r)) for r in blocked])
        self._plans: OrderedDict[tuple, Plan] = OrderedDict()
        self._traps: OrderedDict[tuple, np.ndarray] = OrderedDict()
        self._live: tuple[int, np.ndarray] | None = None
        self._letters: dict[int, liveness.RegionLetters] = {}
        self._goals: tuple[str, ...] | None = None
        self._steps: np.ndarray | None = None

    @classmethod
    def from_scenario(
        cls,
        scenario: Scenario,
        robot_id: str,
        *,
        method: str = "auto",
        blocked: Iterable[str] = (),
    ) -> RobotPlanner:
        """Parse the robot's task, translate it (``method``: see
        `agents.planning.translation.translate`), build the wFTS from the scenario, the
        product from the robot's start, F* and V. ``blocked``: regions blocked from the start
        (dynamic obstacles, removable with `unblock`). Raises `TaskError` for a bad task."""
        spec = scenario.robot(robot_id)
        try:
            task = parse_task(spec.task, task_propositions(scenario))
        except TaskError as exc:
            raise TaskError(f"robot {robot_id}: {exc}") from None
        nba = translate(task, method)
        ts = build_transition_system(scenario)
        start = ts.state(spec.start)
        product = build_product(ts, nba, start)
        planning = scenario.planning
        return cls(task, nba, ts, product, planning.gamma, robot_id, blocked, planning.ties)

    # -- state -------------------------------------------------------------------------------

    @property
    def revision(self) -> int:
        """Number of block/unblock changes so far."""
        return self.field.revision

    @property
    def blocked(self) -> frozenset[str]:
        """Regions currently blocked by `block` (static obstacles are not in the wFTS)."""
        return frozenset(f"R{r + 1}" for r in self.field.blocked_regions)

    @property
    def V(self) -> np.ndarray:  # noqa: N802 - the thesis' name
        """Potential of every product state [m] (Def. 3.2.4); read-only."""
        return self.field.V

    @property
    def fstar(self) -> np.ndarray:
        """F* as a bool mask over product states; read-only."""
        return self.field.fstar

    # -- tracking ----------------------------------------------------------------------------

    def initial_belief(self) -> Belief:
        """The belief at the start: ``delta(S0, L(x0))``."""
        return tracking.initial_belief(self.product)

    def advance(self, belief: Belief, region: str, load: str | None = None) -> Belief:
        """The belief after the robot is observed in ``region`` (see `tracking.advance`)."""
        return tracking.advance(self.product, belief, region, load)

    def post(self, states: Iterable[int]) -> frozenset[int]:
        """Büchi ``Post(B)``."""
        return tracking.post(self.product, states)

    def beta(self, region: str, load: str | None = None) -> frozenset[int]:
        """``beta_p(x)`` (Eq. 3.1) of a region's wFTS state."""
        return self.product.beta(self.ts.state(region, load))

    def states_at(
        self, region: str, states: Iterable[int], load: str | None = None
    ) -> frozenset[int]:
        """``beta_p(x) ∩ (B ∪ Post(B))`` (Algorithm 2 line 6)."""
        return tracking.states_at(self.product, self.ts.state(region, load), states)

    # -- liveness ----------------------------------------------------------------------------

    def potential(self, region: str, states: Iterable[int], load: str | None = None) -> float:
        """``V_Tc(x, M)`` (Def. 3.2.5) [m] of a region (wFTS state) and Büchi states."""
        return liveness.potential_of(self.product, self.V, self.ts.state(region, load), states)

    def is_live(self, region: str, belief: Belief, load: str | None = None) -> bool:
        """Whether the task stays satisfiable when the robot, now at ``belief``, is next
        observed in ``region`` (and ``load``): ``V`` of the entered state is finite. For the
        current region (and load) this asks whether staying is live."""
        new_load = belief.load if load is None else load
        x = self.ts.state(region, new_load)
        if region == belief.region and new_load == belief.load:
            states = belief.states
        else:
            letter = self.product.letter_masks[int(self.product.letter_of[x])]
            states = self.nba.step(belief.states, letter)
        return liveness.potential_of(self.product, self.V, x, states) < math.inf

    def random_live_walk(self, rng: np.random.Generator, steps: int) -> Belief:
        """The belief after up to ``steps`` random entries into neighbouring regions from the
        start, each keeping ``V < inf`` (a reachable task state, for tests and benchmarks)."""
        ws = self.ts.workspace
        belief = self.initial_belief()
        for _ in range(steps):
            options = []
            for region in ws.neighbours(belief.region):
                nxt = self.advance(belief, region)
                if nxt.states and self.potential(region, nxt.states) < math.inf:
                    options.append(nxt)
            if not options:
                break
            belief = options[int(rng.integers(len(options)))]
        return belief

    def trap_mask(self, belief: Belief) -> np.ndarray:
        """``(num_regions,)`` bool over the workspace regions (row-major): regions whose
        entry from ``belief`` would leave no live product state (see `liveness.trap_mask`).
        Cached per (belief, revision); do not modify the returned array."""
        key = (belief, self.revision)
        hit = self._traps.get(key)
        if hit is not None:
            self._traps.move_to_end(key)
            return hit
        current = self.ts.state(belief.region, belief.load)
        load = int(self.ts.load_of[current])
        groups = self._letters.get(load)
        if groups is None:
            groups = liveness.region_letters(self.product, load)
            self._letters[load] = groups
        mask = liveness.trap_mask(self.product, self._live_table(), groups, current, belief.states)
        mask.setflags(write=False)
        self._traps[key] = mask
        if len(self._traps) > _CACHE:
            self._traps.popitem(last=False)
        return mask

    def trap_regions(self, belief: Belief) -> frozenset[str]:
        """Names of the trap regions of `trap_mask`."""
        return frozenset(f"R{i + 1}" for i in np.flatnonzero(self.trap_mask(belief)).tolist())

    def _live_table(self) -> np.ndarray:
        if self._live is None or self._live[0] != self.revision:
            self._live = (self.revision, liveness.live_table(self.product, self.V))
        return self._live[1]

    # -- planning ----------------------------------------------------------------------------

    def plan(self, belief: Belief | None = None, shun: Collection[str] = ()) -> Plan:
        """The optimal plan from ``belief`` (the tracked current state; the initial belief
        when None), never from the automaton's initial state unless that is the belief.
        ``shun``: regions that of equally short routes the plan keeps out of where it can
        (the way of bodies nearby; `agents.planning.tie_break`), at no cost. Cached per
        (belief, revision, shun). Raises `UnsatisfiableError` naming the robot and why."""
        if belief is None:
            belief = self.initial_belief()
        late = self._shunned(shun)
        key = (belief, self.revision, late)
        hit = self._plans.get(key)
        if hit is not None:
            self._plans.move_to_end(key)
            return hit
        x = self.ts.state(belief.region, belief.load)
        sources = [p for s in sorted(belief.states) if (p := self.product.pid(x, s)) >= 0]
        try:
            lasso = optimal_lasso(self.field, sources, self.gamma, self.ties, late)
        except UnsatisfiableError as exc:
            raise UnsatisfiableError(self._why(belief, x, exc.reason), self.robot_id) from None
        plan = make_plan(self.product, lasso, belief.states, self.revision, self.blocked)
        self._plans[key] = plan
        if len(self._plans) > _CACHE:
            self._plans.popitem(last=False)
        return plan

    def _shunned(self, shun: Collection[str]) -> frozenset[int]:
        ws = self.ts.workspace
        return frozenset(ws.index(r) for r in shun if r in ws)

    def plan_around(
        self,
        belief: Belief,
        avoid: Collection[str],
        recency: Mapping[str, int] | None = None,
        shun: Collection[str] = (),
    ) -> Plan:
        """A plan that does for the task what it can without entering ``avoid`` (regions
        a standing body holds for now), then goes on optimally: its prefix walks, around
        them, to the product state of most progress toward acceptance it can reach (fewest
        Büchi steps left, then least potential V, Def. 3.2.5, then the nearest), and the
        optimal lasso from there completes it; where the automaton can make no progress
        without the held regions, a surveillance task
        (``[]<> a && []<> b``, whose goals' order is free) goes to its nearest other goal.
        ``recency`` (region -> when it was last entered, any increasing count) makes that
        the goal served longest ago (then the nearest). So a robot serves its other goals
        first and comes back for the held one, and a route with a way around takes it. The
        plan itself when ``avoid`` is empty. ``shun`` as in `plan` (for the optimal lasso).
        Raises `UnsatisfiableError` as `plan` does."""
        avoid = [r for r in avoid if r in self.ts.workspace and r != belief.region]
        if not avoid:
            return self.plan(belief, shun)
        p, field = self.product, self.field
        x = self.ts.state(belief.region, belief.load)
        sources = [q for s in sorted(belief.states) if (q := p.pid(x, s)) >= 0]
        if not sources:
            return self.plan(belief)  # raises: the task is violated
        weights = field.forward.data.copy()
        ws = self.ts.workspace
        for region in avoid:
            for v in p.states_of_region(ws.index(region)).tolist():
                lo, hi = int(p.rindptr[v]), int(p.rindptr[v + 1])
                weights[p.redge[lo:hi]] = math.inf
        graph = sp.csr_matrix((weights, p.indices, p.indptr), shape=field.forward.shape)
        dist, pred, _ = dijkstra(
            graph, directed=True, indices=sources, min_only=True, return_predecessors=True
        )
        reach = np.isfinite(dist) & np.isfinite(field.V)
        if not reach.any():
            return self.plan(belief)
        # Progress is the automaton's: fewer Büchi steps to acceptance; among the states
        # of most progress the one of least potential V, then the nearest.
        steps = self._buchi_steps()[p.nba_state]
        now = int(steps[sources].min())
        key = np.where(reach, steps * 1e6 + field.V, np.inf)
        best = float(key.min())
        near = np.flatnonzero(key <= best + 1e-9)
        target = int(near[np.argmin(dist[near])])
        if int(steps[target]) >= now:
            # No progress the automaton can record without the held regions. A surveillance
            # task's counter waits for its goals in formula order, but the task leaves the
            # order free: serve the nearest other goal meanwhile (visited again later, when
            # the counter reaches it), rather than wait.
            goals = [
                q
                for r in self._goal_regions()
                if r != belief.region and r not in avoid
                for q in p.states_of_region(ws.index(r)).tolist()
                if math.isfinite(dist[q])
            ]
            if goals:
                last = recency or {}
                target = min(
                    goals,
                    key=lambda q: (
                        last.get(f"R{int(self.ts.region_of[p.ts_state[q]]) + 1}", -1),
                        float(dist[q]),
                        q,
                    ),
                )
        walk = [target]
        while walk[-1] not in sources:
            walk.append(int(pred[walk[-1]]))
        walk.reverse()
        rest = optimal_lasso(field, [target], self.gamma, self.ties, self._shunned(shun))
        lasso = Lasso(
            prefix=(*walk, *rest.prefix[1:]),
            cycle=rest.cycle,
            accepting=rest.accepting,
            prefix_cost=float(dist[target]) + rest.prefix_cost,
            cycle_cost=rest.cycle_cost,
            gamma=rest.gamma,
            distances=np.where(np.isfinite(dist), dist, np.inf),
        )
        return make_plan(p, lasso, belief.states, self.revision, self.blocked)

    def _buchi_steps(self) -> np.ndarray:
        """``(num_nba_states,)`` the fewest automaton edges from each Büchi state to an
        accepting one (a large number where none is reachable)."""
        if self._steps is None:
            n = self.nba.num_states
            steps = np.full(n, 10**6, dtype=np.int64)
            frontier = sorted(self.nba.accepting)
            steps[frontier] = 0
            into: dict[int, list[int]] = {}
            for e in self.nba.edges:
                into.setdefault(e.dst, []).append(e.src)
            while frontier:
                nxt = []
                for q in frontier:
                    for r in into.get(q, ()):
                        if steps[r] > steps[q] + 1:
                            steps[r] = steps[q] + 1
                            nxt.append(r)
                frontier = nxt
            self._steps = steps
        return self._steps

    def _goal_regions(self) -> tuple[str, ...]:
        """The regions of a surveillance task's goals (``[]<> p``: the regions labelled
        ``p``), in region order; empty for any other task."""
        if self._goals is None:
            pattern = surveillance_pattern(self.task.formula)
            regions: set[int] = set()
            if pattern is not None:
                ts = self.ts
                for ap in pattern.goals:
                    states = np.flatnonzero(ts.proposition_mask(ap))
                    regions.update(ts.region_of[states].tolist())
            self._goals = tuple(f"R{r + 1}" for r in sorted(regions))
        return self._goals

    def next_action(self, belief: Belief) -> str:
        """The first command of the optimal plan from ``belief``."""
        return self.plan(belief).next_action

    def _why(self, belief: Belief, x: int, reason: str) -> str:
        where = self.ts.describe(x)
        if self.nba.is_empty():
            return f"task {self.task.text!r} is unsatisfiable: no infinite word satisfies it"
        if belief.violated:
            return f"task {self.task.text!r} is already violated at {where}"
        hint = self._unreachable_hint(x)
        return f"task {self.task.text!r} cannot be satisfied from {where}: {reason}{hint}"

    def _unreachable_hint(self, x: int) -> str:
        """Propositions of the task that hold in no wFTS state reachable from ``x``."""
        ts = self.ts
        free = np.ones(ts.num_states, dtype=bool)
        for r in self.field.blocked_regions:
            free &= ts.region_of != r
        keep = free[ts.indices]
        csum = np.zeros(ts.num_edges + 1, dtype=np.int64)
        np.cumsum(keep, out=csum[1:])
        graph = sp.csr_matrix(
            (np.ones(int(keep.sum())), ts.indices[keep], csum[ts.indptr]),
            shape=(ts.num_states, ts.num_states),
        )
        reach = np.zeros(ts.num_states, dtype=bool)
        reach[breadth_first_order(graph, x, directed=True, return_predecessors=False)] = True
        missing = [ap for ap in self.nba.aps if not (ts.proposition_mask(ap) & reach).any()]
        if not missing:
            return ""
        blocked = sorted(self.blocked | set(ts.workspace.blocked), key=lambda r: int(r[1:]))
        extra = f"; blocked: {', '.join(blocked)}" if blocked else ""
        return f" ({', '.join(missing)} cannot be reached{extra})"

    # -- dynamic obstacles -------------------------------------------------------------------

    def _dynamic(self, region: str) -> str:
        ws = self.ts.workspace
        if region not in ws:
            raise PlanningError(f"unknown region {region!r} (regions are R1..R{len(ws.regions)})")
        if region in ws.blocked:
            raise PlanningError(f"region {region} is a static obstacle; it cannot change")
        return region

    def block(self, region: str) -> Repair:
        """Block a region (nothing may enter it; a robot inside may leave) and repair F*
        and V incrementally."""
        return self.field.block(self.ts.workspace.index(self._dynamic(region)))

    def unblock(self, region: str) -> Repair:
        """Free a region blocked by `block` and repair F* and V incrementally."""
        return self.field.unblock(self.ts.workspace.index(self._dynamic(region)))

    def repair(self, plan: Plan, belief: Belief) -> Plan:
        """``plan`` itself while it stays optimal after the blocks/unblocks since it was made
        (it enters no blocked region, and no freed region could make a cheaper plan from its
        start: a bound from its stored distances and V); otherwise a new plan from
        ``belief``. Blocks alone never make a feasible plan worse than the others."""
        if plan.revision == self.revision:
            return plan
        blocked = self.blocked
        if plan.regions_visited() & blocked:
            return self.plan(belief)
        freed = plan.blocked - blocked
        if freed:
            p = self.product
            d = plan.lasso.distances
            if d.shape[0] != p.num_states:
                raise PlanningError("the plan was made by another planner")
            d = np.where(np.isfinite(d), d, plan.lasso.distance_floor)
            # A lasso through a freed state u walks to u (>= the plan's old distance to a
            # predecessor, plus the step) and from u on to F* (>= V(u)), each step weighted
            # 1 or gamma: it costs at least min(1, gamma) * (d(P0, u) + V(u)).
            bound = math.inf
            ws = self.ts.workspace
            pot = self.V
            for r in freed:
                for v in p.states_of_region(ws.index(r)).tolist():
                    lo, hi = int(p.rindptr[v]), int(p.rindptr[v + 1])
                    if hi > lo:
                        preds = p.rindices[lo:hi]
                        w = p.weights[p.redge[lo:hi]]
                        bound = min(bound, float((d[preds] + w).min()) + float(pot[v]))
            if min(1.0, self.gamma) * bound < plan.lasso.cost - 1e-9 * max(1.0, plan.lasso.cost):
                return self.plan(belief)
        return plan
