"""Optimal accepting run of the product in prefix-suffix (lasso) form (thesis 4.1.2).

An accepting run ``p0 ... c (c1 ... cm)^omega`` walks a prefix from a start state to an entry
state ``c`` of a cycle ``c -> c1 -> ... -> cm = c`` that contains a state of F*. Its cost is
``prefix + gamma * suffix``: the prefix is the shortest walk onto the cycle, so the entry is the
cycle's cheapest one (a prefix that walks along the cycle to its accepting state before closing
it is the same lasso with a shorter prefix), and the suffix is the cycle length; stays cost 0.

For a closed walk through ``c`` and ``f in F*``, the cheapest cycle is ``d(c, f) + d(f, c)``
(``c = f``: the shortest non-empty cycle through ``f``), so the optimum is

    J = min_{f in F*} min_c  d(P0, c) + gamma * (d(c, f) + d(f, c)).

The search: one multi-source Dijkstra from the start states gives ``d(P0, .)``; candidates
``f`` are taken in increasing ``d(P0, f)``; for each, one forward and one backward Dijkstra
from ``f`` (bounded by ``best / gamma``, which is all any better entry could afford) give the
best entry in O(N). Since ``J_f >= min(1, gamma) * d(P0, f)``, the loop stops as soon as that
bound reaches the best cost found, typically after the first few candidates. When F* is a
single state (surveillance tasks), the backward search is the potential V itself and the
search from the start is bounded too (`_single_accepting`). ``gamma = 0``
is solved directly: the nearest state of any cycle through F*, closed by its shortest such cycle.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.sparse.csgraph import connected_components, dijkstra

from agents.planning.errors import UnsatisfiableError
from agents.planning.incremental import PotentialField
from agents.planning.potential import active_structure
from agents.planning.tie_break import lowest_walk, route_key
from protocol.scenario import TIE_RULES

__all__ = ["Lasso", "optimal_lasso"]


@dataclass(frozen=True, eq=False)
class Lasso:
    """A prefix-suffix run of the product (product state ids)."""

    prefix: tuple[int, ...]
    """from a start state to the entry state ``c`` (both included)."""
    cycle: tuple[int, ...]
    """the states after ``c`` around the cycle, ending with ``c`` (at least one)."""
    accepting: int
    """a state of F* on the cycle."""
    prefix_cost: float
    """[m] (+ action costs)."""
    cycle_cost: float
    gamma: float
    distances: np.ndarray
    """``d(P0, .)`` at planning time where known (for repair bounds); inf elsewhere."""
    distance_floor: float = np.inf
    """every state whose ``distances`` entry is inf is at least this far from P0 (the search
    radius, when the search from P0 was bounded)."""

    @property
    def cost(self) -> float:
        return self.prefix_cost + self.gamma * self.cycle_cost

    @property
    def entry(self) -> int:
        return self.prefix[-1]


def optimal_lasso(
    field: PotentialField,
    sources: Sequence[int],
    gamma: float,
    ties: str = "search",
    shun: Collection[int] = (),
) -> Lasso:
    """The optimal lasso from any of ``sources`` (product states, distance 0) in the current
    masked product of ``field``; of equally short routes, ``ties`` says which
    (`agents.planning.tie_break`), and with ``shun`` (region indices) one that keeps out of
    those regions where an equally short one can (`route_key`). Raises
    `UnsatisfiableError` when no cycle through F* is reachable."""
    if gamma < 0 or not np.isfinite(gamma):
        raise ValueError(f"gamma must be finite and >= 0, got {gamma}")
    if ties not in TIE_RULES:
        raise ValueError(f"ties must be one of {', '.join(TIE_RULES)}, got {ties!r}")
    src = np.unique(np.asarray(sources, dtype=np.int64))
    if src.size == 0:
        raise UnsatisfiableError("no start state: the task is already violated")
    fstar = field.fstar
    if not fstar.any():
        raise UnsatisfiableError(
            "the product has no accepting cycle: no run of this workspace satisfies the task"
        )
    members = np.flatnonzero(fstar)
    key = route_key(field.product) if ties == "lowest" else None
    if members.size == 1 and gamma > 0.0:
        return _out_of(field, src, _single_accepting(field, src, int(members[0]), gamma, key), shun)
    dist0, pred0, _ = dijkstra(
        field.forward, directed=True, indices=src, min_only=True, return_predecessors=True
    )
    cands = np.flatnonzero(fstar & np.isfinite(dist0))
    if cands.size == 0:
        raise UnsatisfiableError("no accepting cycle is reachable from the start")
    if gamma == 0.0:
        return _out_of(field, src, _nearest_cycle(field, src, dist0, pred0, key), shun)

    p = field.product
    rindptr, rindices = p.rindptr, p.rindices
    rw = field.reverse.data
    order = cands[np.argsort(dist0[cands], kind="stable")]
    slope = min(1.0, gamma)
    best = np.inf
    found = None
    for f in order.tolist():
        if slope * dist0[f] >= best - 1e-9 * max(1.0, best):
            break
        limit = best / gamma if np.isfinite(best) else np.inf
        df, pf = dijkstra(
            field.forward, directed=True, indices=f, limit=limit, return_predecessors=True
        )
        db, pb = dijkstra(
            field.reverse, directed=True, indices=f, limit=limit, return_predecessors=True
        )
        total = dist0 + gamma * (df + db)
        lo, hi = int(rindptr[f]), int(rindptr[f + 1])
        preds = rindices[lo:hi]
        closing = df[preds] + rw[lo:hi]  # f -> ... -> g -> f
        k = int(np.argmin(closing)) if closing.size else -1
        cyc_f = float(closing[k]) if k >= 0 else np.inf
        total[f] = dist0[f] + gamma * cyc_f
        c = int(np.argmin(total))
        value = float(total[c])
        if value < best - 1e-9 * max(1.0, value):
            best = value
            found = (f, c, pf, pb, int(preds[k]) if k >= 0 else -1, cyc_f, df[c] + db[c])
    if found is None:
        raise UnsatisfiableError("no accepting cycle is reachable from the start")
    f, c, pf, pb, g, cyc_f, round_trip = found
    prefix = _path_back(pred0, c)
    if c == f:
        cycle = [*_path_back(pf, g)[1:], f]
        cycle_cost = cyc_f
    else:
        to_f = _path_forward(pb, c)  # c ... f
        back = _path_back(pf, c)  # f ... c
        cycle = to_f[1:] + back[1:]
        cycle_cost = float(round_trip)
    if key is not None:
        prefix, cycle = _lowest_routes(field, dist0, pred0, c, f, cycle_cost, key)
    lasso = Lasso(
        prefix=tuple(prefix),
        cycle=tuple(cycle),
        accepting=f,
        prefix_cost=float(dist0[c]),
        cycle_cost=float(cycle_cost),
        gamma=gamma,
        distances=dist0,
    )
    return _out_of(field, src, lasso, shun)


def _out_of(field: PotentialField, src: np.ndarray, lasso: Lasso, shun: Collection[int]) -> Lasso:
    """``lasso`` with its walk to the next change of Büchi state (the next goal the task
    records), where it enters a ``shun`` region, replaced by the shortest one that keeps out
    of them (`agents.planning.tie_break.route_key`) when that enters fewer of them. That
    stretch may run past the prefix into the cycle (the prefix is the shortest walk onto the
    cycle, not to the goal): the entry then moves to where the stretch ends and the cycle is
    the same cycle from there, so the robot drives no farther; only the split between prefix
    and suffix cost moves."""
    if not shun:
        return lasso
    p = field.product
    walk = [*lasso.prefix, *lasso.cycle]
    q0 = int(p.nba_state[walk[0]])
    k = next((i for i in range(1, len(walk)) if int(p.nba_state[walk[i]]) != q0), None)
    if k is None:
        return lasso
    target = walk[k]
    away = np.fromiter(shun, dtype=np.int64, count=len(shun))

    def entered(stretch: Sequence[int]) -> int:
        """how many of the stretch's states (after its first) lie in a shunned region"""
        states = p.ts_state[np.asarray(stretch[1:], dtype=np.int64)]
        return int(np.isin(p.ts.region_of[states], away).sum())

    before = entered(walk[: k + 1])
    if not before:
        return lasso
    dist, pred, _ = dijkstra(
        field.forward, directed=True, indices=src, min_only=True, return_predecessors=True
    )
    if not np.isfinite(dist[target]):
        return lasso
    route = lowest_walk(field.reverse, dist, pred, target, route_key(p, shun))
    if entered(route) >= before:
        return lasso  # no way round them: the search's route (through a door, say) stays
    n = len(lasso.prefix)
    if k < n:  # within the prefix, a shortest walk: the cost stays
        return replace(lasso, prefix=(*route, *lasso.prefix[k + 1 :]))
    j = k - n  # the stretch ends on the cycle: enter it there
    cycle = (*lasso.cycle[j + 1 :], *lasso.cycle[: j + 1])
    return replace(lasso, prefix=tuple(route), cycle=cycle, prefix_cost=float(dist[target]))


def _single_accepting(
    field: PotentialField, src: np.ndarray, f: int, gamma: float, key: np.ndarray | None
) -> Lasso:
    """F* = {f}: ``d(., f)`` is V and its next states (no backward search); ``d(P0, f)`` and
    the shortest cycle through f follow from V too, which bounds both remaining searches.
    Every closed walk through f is at least ``cyc(f)`` long, so an entry c can only beat the
    entry at f if ``d(P0, c) < J - gamma * cyc(f)``: the search from P0 first runs to a small
    radius, and further only if the best entry found so far leaves a larger one."""
    p = field.product
    V = field.V  # noqa: N806 - the thesis' name
    d0f = float(V[src].min())
    if not np.isfinite(d0f):
        raise UnsatisfiableError("no accepting cycle is reachable from the start")
    lo, hi = int(p.indptr[f]), int(p.indptr[f + 1])
    succ = p.indices[lo:hi]
    around = field.forward.data[lo:hi] + V[succ]  # f -> h -> ... -> f
    cyc_f = float(around.min())
    best_ub = d0f + gamma * cyc_f
    floor_at = gamma * cyc_f
    step = float(p.ts.weights.max()) if p.ts.num_edges else 1.0
    radius = min(d0f, 8.0 * max(step, 1e-9))
    searched = -np.inf
    while True:
        # An entry c within `radius` of the start beats the entry at f only if
        # d(f, c) < best_ub / gamma - V(c) - d(P0, c) / gamma, and V(c) >= d0f - d(P0, c)
        # (triangle inequality): the search from f needs no farther than `reach`.
        reach = min(best_ub / gamma, best_ub / gamma - d0f + max(0.0, radius * (1 - 1 / gamma)))
        reach = max(0.0, reach) * (1 + 1e-9) + 1e-9
        if reach > searched:
            df, pf = dijkstra(
                field.forward, directed=True, indices=f, limit=reach, return_predecessors=True
            )
            cost_after = gamma * (V + df)  # entering at c: the cycle c -> f -> c
            cost_after[f] = floor_at
            searched = reach
        dist0, pred0, _ = dijkstra(
            field.forward,
            directed=True,
            indices=src,
            min_only=True,
            return_predecessors=True,
            limit=radius,
        )
        total = dist0 + cost_after
        c = int(np.argmin(total))
        best = float(total[c])
        needed = best - floor_at  # no entry farther than this can do better
        if needed <= radius * (1 + 1e-12) or radius >= d0f:
            break
        radius = needed
    if c == f:
        k = int(np.argmin(around))
        h = int(succ[k])
        cycle = [h, *_path_forward(field.toward_fstar(), h)[1:]] if h != f else [f]
        cycle_cost = cyc_f
    else:
        cycle = _path_forward(field.toward_fstar(), c)[1:] + _path_back(pf, c)[1:]
        cycle_cost = float(V[c] + df[c])
    prefix = _path_back(pred0, c)
    if key is not None:
        prefix, cycle = _lowest_routes(field, dist0, pred0, c, f, cycle_cost, key)
    return Lasso(
        prefix=tuple(prefix),
        cycle=tuple(cycle),
        accepting=f,
        prefix_cost=float(dist0[c]),
        cycle_cost=cycle_cost,
        gamma=gamma,
        distances=dist0,
        distance_floor=radius,
    )


def _nearest_cycle(
    field: PotentialField,
    src: np.ndarray,
    dist0: np.ndarray,
    pred0: np.ndarray,
    key: np.ndarray | None,
) -> Lasso:
    """gamma = 0: enter the nearest state that lies on some cycle through F*."""
    graph = active_structure(field.product, field.blocked)
    _, labels = connected_components(graph, directed=True, connection="strong")
    fstar = field.fstar
    on_cycle = np.isin(labels, np.unique(labels[fstar]))
    on_cycle &= ~field.blocked | fstar
    reach = np.flatnonzero(on_cycle & np.isfinite(dist0))
    c = int(reach[np.argmin(dist0[reach])])
    df, pf = dijkstra(field.forward, directed=True, indices=c, return_predecessors=True)
    db, pb = dijkstra(field.reverse, directed=True, indices=c, return_predecessors=True)
    p = field.product
    round_trip = np.where(fstar, df + db, np.inf)
    if fstar[c]:
        lo, hi = int(p.rindptr[c]), int(p.rindptr[c + 1])
        closing = df[p.rindices[lo:hi]] + field.reverse.data[lo:hi]
        round_trip[c] = closing.min() if closing.size else np.inf
    f = int(np.argmin(round_trip))
    if f == c:
        lo, hi = int(p.rindptr[c]), int(p.rindptr[c + 1])
        closing = df[p.rindices[lo:hi]] + field.reverse.data[lo:hi]
        g = int(p.rindices[lo + int(np.argmin(closing))])
        cycle = [*_path_back(pf, g)[1:], c]
    else:
        cycle = _path_back(pf, f)[1:] + _path_forward(pb, f)[1:]
    prefix = _path_back(pred0, c)
    if key is not None:
        prefix, cycle = _lowest_routes(field, dist0, pred0, c, f, float(round_trip[f]), key)
    return Lasso(
        prefix=tuple(prefix),
        cycle=tuple(cycle),
        accepting=f,
        prefix_cost=float(dist0[c]),
        cycle_cost=float(round_trip[f]),
        gamma=0.0,
        distances=dist0,
    )


def _lowest_routes(
    field: PotentialField,
    dist0: np.ndarray,
    pred0: np.ndarray,
    c: int,
    f: int,
    cycle_cost: float,
    key: np.ndarray,
) -> tuple[list[int], list[int]]:
    """The prefix (start -> c) and the cycle (the states after c, ending with c, through f)
    of the lasso entering at ``c``, each on its lowest-``key`` shortest route
    (`agents.planning.tie_break`). ``dist0``, ``pred0``: the search from the start."""
    rev = field.reverse
    prefix = lowest_walk(rev, dist0, pred0, c, key)
    limit = cycle_cost * (1 + 1e-9) + 1e-9
    df, pf = dijkstra(
        field.forward, directed=True, indices=f, limit=limit, return_predecessors=True
    )
    if c == f:
        return prefix, lowest_walk(rev, df, pf, f, key, target_dist=cycle_cost)[1:]
    dc, pc = dijkstra(
        field.forward, directed=True, indices=c, limit=limit, return_predecessors=True
    )
    return prefix, lowest_walk(rev, dc, pc, f, key)[1:] + lowest_walk(rev, df, pf, c, key)[1:]


def _path_back(pred: np.ndarray, node: int) -> list[int]:
    """Follow a predecessor array from ``node`` back to its search's source."""
    path = _follow(pred, node)
    path.reverse()
    return path


def _path_forward(nxt: np.ndarray, node: int) -> list[int]:
    """Follow a backward search's predecessor array (the next state towards its source)
    from ``node`` to the source."""
    return _follow(nxt, node)


def _follow(links: np.ndarray, node: int) -> list[int]:
    path = [node]
    item = links.item  # a path is short next to the array: no conversion of all of it
    nxt = item(node)
    while nxt >= 0:
        path.append(nxt)
        nxt = item(nxt)
    return path
