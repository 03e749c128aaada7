"""F* and the potential V under regions that become blocked and free again, repaired in place.

A person standing in a doorway blocks a region: no transition may enter its product states
(a robot already inside may leave). Blocking only removes transitions, so F* can only shrink
and V only grow; freeing the region again adds them back, so F* can only grow and V only fall.
`PotentialField` keeps F*, V and the masked forward/reverse graphs of one product, and repairs
them per change instead of recomputing:

* Masks: a blocked state's incoming transitions get weight ``inf`` in both CSR graphs (the
  reverse adjacency knows each entry's forward edge id), O(degree) per state.
* F* on block: each accepting state of F* keeps a *witness* cycle (its self-loop, or a cycle
  found by a breadth-first search the first time it is needed). Only states whose witness
  passes through the newly blocked states are re-checked (one search each, which also finds a
  new witness); when many are hit, one SCC decomposition replaces the checks. On unblock F*
  is recomputed only if some accepting state is not in F* (else nothing can join).
* V on block (decremental): the states whose V may rise are found by support counting in
  increasing order of their old V, a state keeping its V while one of its *tight* transitions
  (``w + V(succ) == V``) leads to an unaffected state. Zero-weight transitions (stays, free
  actions) only join states of the same region, so ties are settled per region with a small
  fixpoint. The affected states then get their new V from one Dijkstra seeded at their
  unaffected successors.
* V on unblock (incremental): a Dijkstra from the freed states (and new F* states, V = 0)
  that relaxes only improving predecessors.

When a repair would touch many states (beyond ``repair_limit``), one full recomputation
(`agents.planning.potential`, two C-level searches) is cheaper and is done instead. Tests
compare every repair with a full rebuild.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order

from agents.planning.potential import accepting_cycles, active_structure, potential, self_loops
from agents.planning.product import Product

__all__ = ["PotentialField", "Repair"]

_INF = math.inf
_MAX_WITNESS_CHECKS = 6


def _tol(x: float) -> float:
    return 1e-9 * max(1.0, abs(x))


@dataclass(frozen=True)
class Repair:
    """What one block or unblock changed."""

    region: str
    blocked: bool
    """True for a block, False for an unblock."""
    changed: int
    """product states whose V changed."""
    fstar_removed: int
    fstar_added: int
    full: bool
    """True when the repair fell back to a full recomputation of V (and F*)."""


class PotentialField:
    """F*, V and the masked graphs of ``product`` under a set of blocked workspace regions
    (row-major indices). Mutable: `block` and `unblock` repair it; ``revision`` counts them.
    ``fstar``, ``V``, ``blocked``, ``forward`` and ``reverse`` must be treated as read-only."""

    def __init__(
        self,
        product: Product,
        blocked_regions: Iterable[int] = (),
        repair_limit: int | None = None,
    ) -> None:
        self.product = product
        n = product.num_states
        self.repair_limit = max(100, n // 200) if repair_limit is None else repair_limit
        self.revision = 0
        self._blocked_regions: set[int] = set()
        self._lists: tuple[list, ...] | None = None
        self._blocked_l: list[bool] = []
        self.blocked = np.zeros(n, dtype=bool)
        self._fw = product.weights.copy()
        self._rw0 = product.weights[product.redge]
        self._rw = self._rw0.copy()
        for r in blocked_regions:
            self._mask(int(r), True)
        self.forward = sp.csr_matrix((self._fw, product.indices, product.indptr), shape=(n, n))
        self.reverse = sp.csr_matrix((self._rw, product.rindices, product.rindptr), shape=(n, n))
        shared = np.shares_memory(self.forward.data, self._fw) and np.shares_memory(
            self.reverse.data, self._rw
        )
        if n and product.num_edges and not shared:
            raise RuntimeError("scipy copied the weight arrays; masks would not reach it")
        self._loops = self_loops(product)
        self._witness: dict[int, frozenset[int]] = {}
        self._recompute()

    # -- read-only views -------------------------------------------------------------------

    @property
    def blocked_regions(self) -> frozenset[int]:
        """Row-major indices of the currently blocked workspace regions."""
        return frozenset(self._blocked_regions)

    @property
    def fstar(self) -> np.ndarray:
        """``(N,)`` bool mask of F*."""
        return self._fstar

    @property
    def V(self) -> np.ndarray:  # noqa: N802 - the thesis' name
        """``(N,)`` potential [m] (Def. 3.2.4), inf on trap states."""
        return self._V

    def rebuilt(self) -> PotentialField:
        """A fresh field with the same blocked regions, computed from scratch (for checks)."""
        return PotentialField(self.product, self._blocked_regions, self.repair_limit)

    # -- changes ---------------------------------------------------------------------------

    def block(self, region_index: int) -> Repair:
        """Block a workspace region and repair F* and V."""
        name = f"R{region_index + 1}"
        if region_index in self._blocked_regions:
            return Repair(name, True, 0, 0, 0, False)
        states = self.product.states_of_region(region_index)
        self._mask(region_index, True)
        self.revision += 1
        if states.size == 0:
            return Repair(name, True, 0, 0, 0, False)
        old_fstar = self._fstar
        members = np.flatnonzero(old_fstar)
        # A single F* state f (no self-loop) stays on a cycle iff a successor still reaches
        # it, i.e. has a finite repaired V: checked after the repair, no search needed.
        single = members.size == 1 and not self.blocked[members[0]] and not self._loops[members[0]]
        new_fstar = old_fstar if single else self._shrunk_fstar(states)
        removed = np.flatnonzero(old_fstar & ~new_fstar)
        if removed.size and not new_fstar.any():
            return self._no_fstar(name, old_fstar, new_fstar)
        self._fstar = new_fstar
        lists = self._python_lists()
        for f in removed.tolist():
            self._fstar_l[f] = False
        rindptr, rindices = lists[3], lists[4]
        seeds: set[int] = set(removed.tolist())
        for v in states.tolist():
            seeds.add(v)
            seeds.update(rindices[rindptr[v] : rindptr[v + 1]])
        changed = self._raise(seeds)
        full = changed is None
        if full:
            before = self._V.copy()
            self._full_potential()
            changed = int(np.count_nonzero(~_same(before, self._V)))
        if single:
            f = int(members[0])
            p = self.product
            succ = p.indices[p.indptr[f] : p.indptr[f + 1]]
            succ = succ[~self.blocked[succ]]
            if not np.isfinite(self._V[succ]).any():  # f lost its last cycle
                gone = np.zeros_like(old_fstar)
                return self._no_fstar(name, old_fstar, gone)
        return Repair(name, True, changed, removed.size, 0, full)

    def _no_fstar(self, name: str, old_fstar: np.ndarray, new_fstar: np.ndarray) -> Repair:
        """F* became empty: every state is a trap."""
        self._fstar = new_fstar
        before = self._V.copy()
        self._full_potential()
        changed = int(np.count_nonzero(~_same(before, self._V)))
        removed = int(np.count_nonzero(old_fstar & ~new_fstar))
        return Repair(name, True, changed, removed, 0, True)

    def prepare(self) -> None:
        """Convert the product to the Python lists the repairs use (done on the first repair
        otherwise; about 1 ms per 2,000 product states)."""
        self._python_lists()

    def unblock(self, region_index: int) -> Repair:
        """Free a blocked workspace region and repair F* and V."""
        name = f"R{region_index + 1}"
        if region_index not in self._blocked_regions:
            return Repair(name, False, 0, 0, 0, False)
        states = self.product.states_of_region(region_index)
        self._mask(region_index, False)
        self.revision += 1
        if states.size == 0:
            return Repair(name, False, 0, 0, 0, False)
        added = np.zeros(0, dtype=np.int64)
        candidates = self.product.accepting & ~self.blocked & ~self._fstar
        if candidates.any():
            new_fstar = accepting_cycles(self.product, self.blocked, self._loops)
            added = np.flatnonzero(new_fstar & ~self._fstar)
            self._fstar = new_fstar
        self._python_lists()
        pot = self._Vl
        seeds: list[tuple[float, int]] = []
        for f in added.tolist():
            self._fstar_l[f] = True
            if pot[f] != 0.0:
                pot[f] = 0.0
                self._V[f] = 0.0
            self._next[f] = -9999
            seeds.append((0.0, f))
        for v in states.tolist():
            if pot[v] < _INF:
                seeds.append((pot[v], v))
        changed = self._lower(seeds)
        if changed is None:
            before = self._V.copy()
            self._full_potential()
            n_changed = int(np.count_nonzero(~_same(before, self._V)))
            return Repair(name, False, n_changed, 0, added.size, True)
        return Repair(name, False, changed + added.size, 0, added.size, False)

    # -- internals -------------------------------------------------------------------------

    def _mask(self, region_index: int, block: bool) -> None:
        p = self.product
        states = p.states_of_region(region_index)
        if block:
            self._blocked_regions.add(region_index)
        else:
            self._blocked_regions.discard(region_index)
        self.blocked[states] = block
        if self._lists is not None:
            for v in states.tolist():
                self._blocked_l[v] = block
        for v in states.tolist():
            lo, hi = int(p.rindptr[v]), int(p.rindptr[v + 1])
            edges = p.redge[lo:hi]
            if block:
                self._rw[lo:hi] = _INF
                self._fw[edges] = _INF
            else:
                self._rw[lo:hi] = self._rw0[lo:hi]
                self._fw[edges] = p.weights[edges]

    def _recompute(self) -> None:
        self._fstar = accepting_cycles(self.product, self.blocked, self._loops)
        self._witness = {}
        self._full_potential()

    def _full_potential(self) -> None:
        result = potential(self.reverse, self._fstar)
        self._V, self._next = result.values, result.toward
        self._Vl_cache: list[float] | None = None
        self._fstar_cache: list[bool] | None = None

    @property
    def _Vl(self) -> list[float]:  # noqa: N802
        if self._Vl_cache is None:
            self._Vl_cache = self._V.tolist()
        return self._Vl_cache

    @property
    def _fstar_l(self) -> list[bool]:
        if self._fstar_cache is None:
            self._fstar_cache = self._fstar.tolist()
        return self._fstar_cache

    def toward_fstar(self) -> np.ndarray:
        """``(N,)`` each state's next state on a shortest path to F* (-9999 on F* and trap
        states), kept up to date by the repairs; read-only."""
        return self._next

    def _python_lists(self) -> tuple[list, ...]:
        """The product's arrays as Python lists (fast element access in the repair loops)."""
        if self._lists is None:
            p = self.product
            self._lists = (
                p.indptr.tolist(),
                p.indices.tolist(),
                p.weights.tolist(),
                p.rindptr.tolist(),
                p.rindices.tolist(),
                self._rw0.tolist(),
                p.region_ptr.tolist(),
                p.region_states.tolist(),
                p.ts.region_of[p.ts_state].tolist(),
            )
            self._blocked_l = self.blocked.tolist()
        return self._lists

    def _shrunk_fstar(self, newly_blocked: np.ndarray) -> np.ndarray:
        """F* after blocking ``newly_blocked`` (the masks already applied)."""
        fstar = self._fstar.copy()
        fstar[newly_blocked] = False
        hit_set = set(newly_blocked.tolist())
        members = np.flatnonzero(fstar & ~self._loops)
        to_check = []
        for f in members.tolist():
            w = self._witness.get(f)
            if w is None or not w.isdisjoint(hit_set):
                to_check.append(f)
        if not to_check:
            return fstar
        if len(to_check) > _MAX_WITNESS_CHECKS:
            fstar = accepting_cycles(self.product, self.blocked, self._loops)
            for f in to_check:
                self._witness.pop(f, None)
            return fstar
        graph = active_structure(self.product, self.blocked)
        for f in to_check:
            cycle = _cycle_through(self.product, graph, f)
            if cycle is None:
                fstar[f] = False
                self._witness.pop(f, None)
            else:
                self._witness[f] = cycle
        return fstar

    def _raise(self, seeds: set[int]) -> int | None:
        """Decremental repair of V after transitions were removed; returns the number of
        states whose V changed, or None when more than ``repair_limit`` were affected."""
        indptr, indices, weights, rindptr, rindices, rweights, rptr, rstates, region = (
            self._python_lists()
        )
        blocked = self._blocked_l
        fstar = self._fstar_l
        pot = self._Vl
        heap = [(pot[u], u) for u in seeds if pot[u] < _INF and not fstar[u]]
        heapq.heapify(heap)
        via: dict[int, int] = {}  # new next state towards F* of every re-checked state
        done: set[int] = set()
        affected: set[int] = set()
        limit = self.repair_limit
        while heap:
            level, u = heapq.heappop(heap)
            if u in done:
                continue
            tol = _tol(level)
            r = region[u]
            group = [
                q
                for q in rstates[rptr[r] : rptr[r + 1]]
                if q not in done and not fstar[q] and abs(pot[q] - level) <= tol
            ]
            done.update(group)
            members = set(group)
            supported: set[int] = set()
            pending = []
            for q in group:
                for k in range(indptr[q], indptr[q + 1]):
                    v = indices[k]
                    if blocked[v] or v in affected or v in members:
                        continue
                    if abs(pot[v] + weights[k] - pot[q]) <= tol:
                        supported.add(q)
                        via[q] = v
                        break
                else:
                    pending.append(q)
            grew = True
            while grew and pending:  # zero-weight support inside the region's tie group
                grew = False
                still = []
                for q in pending:
                    for k in range(indptr[q], indptr[q + 1]):
                        v = indices[k]
                        if v in supported and not blocked[v] and weights[k] <= tol:
                            supported.add(q)
                            via[q] = v
                            grew = True
                            break
                    else:
                        still.append(q)
                pending = still
            for q in pending:
                affected.add(q)
                if len(affected) > limit:
                    return None
                if blocked[q]:
                    continue  # nothing enters q any more; its predecessors are seeds
                vq = pot[q]
                for k in range(rindptr[q], rindptr[q + 1]):
                    p = rindices[k]
                    if p in done or fstar[p]:
                        continue
                    vp = pot[p]
                    if vp < _INF and abs(vq + rweights[k] - vp) <= _tol(vp):
                        heapq.heappush(heap, (vp, p))
        nxt = self._next
        for q, v in via.items():
            nxt[q] = v
        if not affected:
            return 0
        # New V of the affected states: Dijkstra seeded from their unaffected successors.
        dist: dict[int, float] = {}
        heap = []
        for u in affected:
            best = _INF
            arg = -9999
            for k in range(indptr[u], indptr[u + 1]):
                v = indices[k]
                if blocked[v] or v in affected:
                    continue
                d = weights[k] + pot[v]
                if d < best:
                    best = d
                    arg = v
            nxt[u] = arg
            if best < _INF:
                dist[u] = best
                heap.append((best, u))
        heapq.heapify(heap)
        while heap:
            d, u = heapq.heappop(heap)
            if d > dist[u]:
                continue
            if blocked[u]:
                continue
            for k in range(rindptr[u], rindptr[u + 1]):
                p = rindices[k]
                if p not in affected:
                    continue
                nd = d + rweights[k]
                if nd < dist.get(p, _INF):
                    dist[p] = nd
                    nxt[p] = u
                    heapq.heappush(heap, (nd, p))
        changed = 0
        pot_np = self._V
        for u in affected:
            new = dist.get(u, _INF)
            if new != pot[u]:
                changed += 1
            pot[u] = new
            pot_np[u] = new
        return changed

    def _lower(self, seeds: list[tuple[float, int]]) -> int | None:
        """Incremental repair of V after transitions were added, from ``seeds`` (value,
        state); returns the number of states whose V fell, or None beyond ``repair_limit``."""
        _, _, _, rindptr, rindices, rweights, _, _, _ = self._python_lists()
        blocked = self._blocked_l
        pot = self._Vl
        pot_np = self._V
        nxt = self._next
        heapq.heapify(seeds)
        heap = seeds
        changed: set[int] = set()
        limit = self.repair_limit
        while heap:
            d, u = heapq.heappop(heap)
            if d > pot[u] + _tol(d) or blocked[u]:
                continue
            for k in range(rindptr[u], rindptr[u + 1]):
                p = rindices[k]
                nd = d + rweights[k]
                if nd < pot[p] - _tol(nd):
                    pot[p] = nd
                    pot_np[p] = nd
                    nxt[p] = u
                    changed.add(p)
                    if len(changed) > limit:
                        return None
                    heapq.heappush(heap, (nd, p))
        return len(changed)


def _same(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Elementwise equality of potentials up to rounding (inf equals inf)."""
    with np.errstate(invalid="ignore"):
        return (a == b) | (np.abs(a - b) <= 1e-9 * np.maximum(1.0, np.abs(a)))


def _cycle_through(product: Product, graph: sp.csr_matrix, f: int) -> frozenset[int] | None:
    """States of one cycle through ``f`` in ``graph`` (active structure), None if f is on no
    cycle."""
    _, preds = breadth_first_order(graph, f, directed=True, return_predecessors=True)
    lo, hi = int(product.rindptr[f]), int(product.rindptr[f + 1])
    for g in product.rindices[lo:hi].tolist():
        if g != f and preds[g] < 0:
            continue  # g not reached from f (or an inactive edge: f is not blocked here)
        cycle = {f}
        node = g
        while node != f:
            cycle.add(node)
            node = int(preds[node])
        return frozenset(cycle)
    return None
