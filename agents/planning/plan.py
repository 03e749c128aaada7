"""A plan as the robot walks it: the lasso of regions (and actions) of a product run, judged.

The product run (`agents.planning.prefix_suffix.Lasso`) is projected onto the wFTS and
written as the shortest lasso of the same walk: stays are dropped (for stutter-invariant
tasks, where they change nothing), a prefix that ends walking along the cycle is shortened
while the cycle is rotated to match (the same infinite walk, joined earlier), and a cycle that
repeats itself is cut to its period. Costs are those of this lasso: prefix = walk onto the
cycle, suffix = one period, total = prefix + gamma * suffix.

Thesis notation (Table 6.1): start R7, prefix [R8], suffix [R14, R20, R14, R8] -- the prefix
without the start region, the suffix ending where the prefix ends (or at the start when the
prefix is empty). A step is a region name for a move, the action's name for an action, and the
region name again for a stay, which only appears as a whole suffix ([R26]: stay forever).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from agents.planning.prefix_suffix import Lasso
from agents.planning.product import Product
from agents.planning.transition_system import NO_ACTION

__all__ = ["Plan", "PlanCost", "PlanStep", "judge_lasso", "make_plan"]


class PlanStep(NamedTuple):
    """One step of a plan: the command and the wFTS state it leads to (an immutable record;
    a named tuple because plans at 100 x 100 have hundreds of steps)."""

    action: str
    """``goto_<region>`` for a move, an action's name (``pick``), or ``stay``."""
    region: str
    load: str | None
    cost: float
    """[m] for a move (centre distance), the action's cost, 0 for a stay."""

    @property
    def notation(self) -> str:
        """The step in thesis notation: the region entered, or the action's name."""
        if self.action.startswith("goto_") or self.action == "stay":
            return self.region
        return self.action


@dataclass(frozen=True)
class PlanCost:
    """Prefix cost, suffix (one cycle) cost and the objective ``prefix + gamma * suffix``."""

    prefix: float
    suffix: float
    gamma: float

    @property
    def total(self) -> float:
        return self.prefix + self.gamma * self.suffix


@dataclass(frozen=True, eq=False)
class Plan:
    """An optimal accepting plan from a start (region, load, Büchi states)."""

    start: str
    start_load: str | None
    start_states: frozenset[int]
    """the Büchi states planned from (the tracked belief)."""
    prefix: tuple[PlanStep, ...]
    suffix: tuple[PlanStep, ...]
    """one period of the cycle, repeated forever; never empty."""
    cost: PlanCost
    lasso: Lasso
    """the product run behind it (product state ids, unjudged costs)."""
    accepting_region: str
    """region of the accepting product state on the cycle."""
    accepting_state: int
    """Büchi state of that accepting product state."""
    revision: int
    """the planner's block/unblock revision the plan was made at."""
    blocked: frozenset[str]
    """regions blocked when the plan was made."""

    @property
    def prefix_regions(self) -> tuple[str, ...]:
        """The prefix in thesis notation (without the start region)."""
        return tuple(s.notation for s in self.prefix)

    @property
    def suffix_regions(self) -> tuple[str, ...]:
        """The suffix in thesis notation, ending where the prefix ends."""
        return tuple(s.notation for s in self.suffix)

    @property
    def steps(self) -> tuple[PlanStep, ...]:
        """Prefix then one period of the suffix."""
        return self.prefix + self.suffix

    @property
    def next_action(self) -> str:
        """The command to execute now: the first step of the prefix, else of the suffix."""
        return (self.prefix or self.suffix)[0].action

    def regions_visited(self) -> frozenset[str]:
        """Every region the plan enters (start excluded)."""
        return frozenset(s.region for s in self.steps)


def judge_lasso(
    prefix: list[int], cycle: list[int], collapse_stays: bool
) -> tuple[list[int], list[int]]:
    """The shortest lasso of the same walk. ``prefix = [x0..xk]`` (wFTS states, start
    first), ``cycle = [c1..cm]`` with ``cm == xk``; returns them normalised (see the module
    docstring); the cycle is never empty (``[xk]`` = stay forever)."""
    p = list(prefix)
    c = list(cycle)
    if collapse_stays:
        q = [p[0]]
        for x in p[1:]:
            if x != q[-1]:
                q.append(x)
        p = q
        d = []
        prev = p[-1]
        for x in c:
            if x != prev:
                d.append(x)
                prev = x
        c = d or [p[-1]]
    while len(p) >= 2:
        before_end = c[-2] if len(c) >= 2 else c[-1]
        if p[-2] != before_end:
            break
        p.pop()
        c = [c[-1], *c[:-1]] if len(c) >= 2 else c
    m = len(c)
    for period in range(1, m):
        if m % period == 0 and c == c[:period] * (m // period):
            c = c[:period]
            break
    return p, c


def make_plan(
    product: Product,
    lasso: Lasso,
    start_states: frozenset[int],
    revision: int,
    blocked: frozenset[str],
) -> Plan:
    """Project, judge and render a product lasso."""
    ts = product.ts
    ts_prefix = product.ts_state[np.asarray(lasso.prefix, dtype=np.int64)].tolist()
    ts_cycle = product.ts_state[np.asarray(lasso.cycle, dtype=np.int64)].tolist()
    p, c = judge_lasso(ts_prefix, ts_cycle, product.nba.stutter_invariant)

    def steps(walk: list[int]) -> tuple[PlanStep, ...]:
        if len(walk) < 2:
            return ()
        xs, ys = walk[:-1], walk[1:]
        found = ts.edges(xs, ys)
        y_arr = np.asarray(ys, dtype=np.int64)
        regions = [f"R{n}" for n in (ts.region_of[y_arr] + 1).tolist()]
        loads = [ts.loads[i] for i in ts.load_of[y_arr].tolist()] if ts.loads else [None] * len(ys)
        names = ts.action_names
        actions = [
            names[a] if a != NO_ACTION else "stay" if x == y else "goto_" + r
            for x, y, a, r in zip(xs, ys, found.actions.tolist(), regions, strict=True)
        ]
        return tuple(map(PlanStep, actions, regions, loads, found.weights.tolist()))

    prefix_steps = steps(p)
    suffix_steps = steps([p[-1], *c])
    f = lasso.accepting
    return Plan(
        start=ts.region(ts_prefix[0]),
        start_load=ts.load(ts_prefix[0]),
        start_states=start_states,
        prefix=prefix_steps,
        suffix=suffix_steps,
        cost=PlanCost(
            prefix=sum((s.cost for s in prefix_steps), 0.0),
            suffix=sum((s.cost for s in suffix_steps), 0.0),
            gamma=lasso.gamma,
        ),
        lasso=lasso,
        accepting_region=ts.region(int(product.ts_state[f])),
        accepting_state=int(product.nba_state[f]),
        revision=revision,
        blocked=blocked,
    )
