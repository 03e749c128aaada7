"""Tracking the possible Büchi states as the robot moves (execution time, thesis 5, Alg. 2).

A `Belief` is the robot's wFTS state (region, load) and the set ``B`` of Büchi states the
automaton may be in after reading the labels of the states entered so far. Entering a state
reads its label: ``B' = delta(B, L(x'))``; staying adds no letter (the belief is unchanged);
an empty belief means the task has been violated. Every function here is pure and cheap
(guards are cached per (Büchi state, letter)).

A move must be a wFTS transition. In a 4-connected wFTS, a robot that cuts a corner shows up
in the next region diagonally; it passed through one of the two regions sharing that corner,
so the belief is the union over both (free) ones. Anything else is a jump the tracker cannot
interpret (`TrackingError`).

The product models a stay as a step that reads the region's label again; for
stutter-invariant tasks (every thesis task: no ``X`` that matters) that changes nothing and
plans contain no stays but a final "stay forever". A task that is not stutter-invariant may
get plans whose stays are real steps (``PlanStep.action == "stay"``); the tracker, reading one
letter per entry, does not see them, so such a task should be re-planned from the belief
after each stay.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from agents.planning.errors import PlanningError, TrackingError
from agents.planning.product import Product

__all__ = ["Belief", "advance", "initial_belief", "post", "states_at"]


@dataclass(frozen=True)
class Belief:
    """Where the robot is and which Büchi states its run may be in."""

    region: str
    load: str | None
    states: frozenset[int]

    @property
    def violated(self) -> bool:
        """True when no Büchi state is left: the task can no longer be satisfied."""
        return not self.states


def initial_belief(product: Product) -> Belief:
    """``delta(S0, L(x0))`` at the start state."""
    x0 = product.start
    states = frozenset(int(s) for s in product.nba_state[product.initial])
    return Belief(product.ts.region(x0), product.ts.load(x0), states)


def _letter(product: Product, x: int) -> int:
    return product.letter_masks[int(product.letter_of[x])]


def advance(product: Product, belief: Belief, region: str, load: str | None = None) -> Belief:
    """The belief after the robot is observed in ``region`` (with ``load``; unchanged load
    when None). Same wFTS state: unchanged (staying adds no letter)."""
    ts = product.ts
    nba = product.nba
    new_load = belief.load if load is None else load
    try:
        x = ts.state(belief.region, belief.load)
        y = ts.state(region, new_load)
    except PlanningError as exc:
        raise TrackingError(f"cannot track the move to {region}: {exc}") from None
    if x == y:
        return belief
    if y in ts.successors(x):
        return Belief(region, new_load, nba.step(belief.states, _letter(product, y)))
    ws = ts.workspace
    if not ts.diagonal and new_load == belief.load and ws.adjacent(belief.region, region, True):
        (r1, c1), (r2, c2) = ws.cell_of(belief.region), ws.cell_of(region)
        states: set[int] = set()
        passed = False
        for via in (ws.name_at(r1, c2), ws.name_at(r2, c1)):
            if via in ws.blocked:
                continue
            passed = True
            m = ts.state(via, new_load)
            states |= nba.step(nba.step(belief.states, _letter(product, m)), _letter(product, y))
        if passed:
            return Belief(region, new_load, frozenset(states))
    what = "load change" if belief.region == region else "move"
    raise TrackingError(
        f"cannot track the {what} {ts.describe(x)} -> {ts.describe(y)}: not a transition of "
        "the workspace (regions must be adjacent; a load changes only by an action at its region)"
    )


def post(product: Product, states: Iterable[int]) -> frozenset[int]:
    """``Post(B)`` (thesis 3.2.3): Büchi states reachable from ``states`` in one step under
    some letter."""
    return product.nba.post(states)


def states_at(product: Product, x: int, states: Iterable[int]) -> frozenset[int]:
    """``beta_p(x) ∩ (B ∪ Post(B))``, thesis Algorithm 2 line 6: the Büchi states a sampled
    state ``x`` (wFTS state) may carry when reached from belief states ``B``."""
    b = frozenset(states)
    return product.beta(x) & (b | product.nba.post(b))
