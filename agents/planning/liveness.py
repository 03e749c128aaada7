"""Liveness queries on the potential: V of a region given Büchi states (Def. 3.2.5), whether
entering a region keeps the task satisfiable, and all trap regions of a belief at once.

A product state is *live* when ``V < inf`` (an accepting cycle is still reachable) and a
*trap* otherwise (thesis 5.2). For a belief ``(x, B)`` a region ``r`` is a trap region when
entering it next, reading ``L(r)``, leaves no live product state:
``V_Tc(r, delta(B, L(r))) = inf``. The local MPC puts its trap terms (Eq. 5.1) on them and the
mixed-initiative controller measures ``d_t`` to them.

`trap_mask` is vectorised over regions: regions are grouped once by letter (`RegionLetters`),
so one belief costs one ``delta(B, letter)`` per distinct letter (a handful) and one
``any`` over a ``(|B'|, regions)`` slice of the live table.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from agents.planning.product import Product

__all__ = ["RegionLetters", "live_table", "potential_of", "region_letters", "trap_mask"]


def potential_of(product: Product, V: np.ndarray, x: int, states: Iterable[int]) -> float:  # noqa: N803
    """``V_Tc(x, M) = min_{s in M} V((x, s))`` (Def. 3.2.5) [m]; pairs not in the product
    count as inf, so an empty ``M`` gives inf."""
    n_x = product.ts.num_states
    index = product.index
    best = math.inf
    for s in states:
        p = int(index[s * n_x + x])
        if p >= 0:
            v = float(V[p])
            if v < best:
                best = v
    return best


def live_table(product: Product, V: np.ndarray) -> np.ndarray:  # noqa: N803
    """``(num_nba_states, num_ts_states)`` bool: whether ``(x, s)`` is in the product with
    ``V < inf``."""
    table = np.zeros((product.nba.num_states, product.ts.num_states), dtype=bool)
    table[product.nba_state, product.ts_state] = np.isfinite(V)
    return table


@dataclass(frozen=True)
class RegionLetters:
    """For one load state: the free regions grouped by the letter read on entering them."""

    load: int
    masks: tuple[int, ...]
    """letter bitmask of each group."""
    regions: tuple[np.ndarray, ...]
    """workspace region indices of each group."""
    states: tuple[np.ndarray, ...]
    """their wFTS states (same order)."""


def region_letters(product: Product, load: int) -> RegionLetters:
    """Group the free regions by letter, for the wFTS states with load ``load``."""
    ts = product.ts
    n_regions = len(ts.workspace.regions)
    xs = ts.state_of[np.arange(n_regions) * ts.n_loads + load]
    free = np.flatnonzero(xs >= 0)
    lam = product.letter_of[xs[free]]
    masks, regions, states = [], [], []
    for letter in np.unique(lam).tolist():
        sel = free[lam == letter]
        masks.append(product.letter_masks[letter])
        regions.append(sel)
        states.append(xs[sel])
    return RegionLetters(load, tuple(masks), tuple(regions), tuple(states))


def trap_mask(
    product: Product,
    table: np.ndarray,
    groups: RegionLetters,
    current: int,
    states: frozenset[int],
) -> np.ndarray:
    """``(num_regions,)`` bool over the workspace regions (row-major): True where entering the
    region from belief ``states`` at wFTS state ``current`` leaves no live product state. The
    current region itself is a trap when staying is not live; statically blocked regions are
    obstacles, not traps (False). ``table`` is `live_table`."""
    nba = product.nba
    n_regions = len(product.ts.workspace.regions)
    live = np.ones(n_regions, dtype=bool)
    for mask, regions, xs in zip(groups.masks, groups.regions, groups.states, strict=True):
        nxt = sorted(nba.step(states, mask))
        live[regions] = table[nxt][:, xs].any(axis=0) if nxt else False
    here = int(product.ts.region_of[current])
    live[here] = bool(table[sorted(states), current].any()) if states else False
    return ~live
