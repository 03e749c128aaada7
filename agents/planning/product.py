"""Product Büchi automaton P = T x B of the robot's wFTS and its task's NBA (thesis 3.2.4,
4.1.2), forward-reachable part only.

States are pairs ``(x, s)`` numbered ``0..N-1``; ``(x, s) -> (x', s')`` is a transition when
``x -> x'`` is one in the wFTS and ``s' in delta(s, L(x'))`` (the letter is the label of the
state entered), with the wFTS weight (Eq. 3.2 measures runs by it). The initial states are
``(x0, s)`` for ``s in delta(s0, L(x0))``; ``(x, s)`` is accepting when ``s`` is.

Construction is bulk integer work: labels are projected onto the formula's propositions, so
the wFTS has only a few distinct *letters*; guards are evaluated once per (Büchi state,
letter) (`Buchi.successors`) into a padded successor table; the candidate transitions of all
pairs are generated at once from the wFTS's padded adjacency, and only the part reachable from
the initial states (one breadth-first search) is numbered and kept, in order of
``s * num_ts_states + x``. Forward and reverse CSR
adjacencies are stored (the reverse one with the forward edge id of each entry, for masking).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order

from agents.planning.buchi import Buchi
from agents.planning.transition_system import TransitionSystem

__all__ = ["Letters", "Product", "build_product", "letters_of"]


@dataclass(frozen=True, eq=False)
class Product:
    """The forward-reachable product automaton over int states; see the module docstring."""

    ts: TransitionSystem
    nba: Buchi
    start: int
    """wFTS state the robot starts in."""
    ts_state: np.ndarray
    """``(N,)`` wFTS state of each product state (``pj_X``)."""
    nba_state: np.ndarray
    """``(N,)`` Büchi state of each product state."""
    index: np.ndarray
    """``(num_nba_states * num_ts_states,)`` product state of ``(x, s)`` at
    ``s * num_ts_states + x``, -1 when the pair is not (reachable) in the product."""
    indptr: np.ndarray
    indices: np.ndarray
    weights: np.ndarray
    rindptr: np.ndarray
    """reverse adjacency: ``rindices[rindptr[v]:rindptr[v+1]]`` are the predecessors of v."""
    rindices: np.ndarray
    redge: np.ndarray
    """forward edge id of each reverse entry (its weight is ``weights[redge[k]]``)."""
    initial: np.ndarray
    """product states the robot may start in."""
    accepting: np.ndarray
    """``(N,)`` bool, ``F_p = (X x F) ∩ S_p``."""
    loops: np.ndarray
    """``(E,)`` bool: the transition is a self-loop (``p -> p``)."""
    letter_of: np.ndarray
    """``(num_ts_states,)`` letter id of each wFTS state's label."""
    letter_masks: tuple[int, ...]
    """bitmask (over ``nba.aps``) of each letter id."""
    region_ptr: np.ndarray
    region_states: np.ndarray
    """product states of workspace region ``r`` (any load):
    ``region_states[region_ptr[r] : region_ptr[r + 1]]``."""

    @property
    def num_states(self) -> int:
        return int(self.ts_state.shape[0])

    @property
    def num_edges(self) -> int:
        """Transitions, stays (self-loops of the wFTS) included."""
        return int(self.indices.shape[0])

    def pid(self, x: int, s: int) -> int:
        """Product state of ``(x, s)``, -1 when not in the product."""
        return int(self.index[s * self.ts.num_states + x])

    def beta(self, x: int) -> frozenset[int]:
        """``beta_p(x)`` (Eq. 3.1): Büchi states paired with wFTS state ``x`` in the product."""
        column = self.index[x :: self.ts.num_states]
        return frozenset(int(s) for s in np.flatnonzero(column >= 0))

    def states_of_region(self, region_index: int) -> np.ndarray:
        """Product states whose wFTS state is in the workspace region (any load)."""
        return self.region_states[self.region_ptr[region_index] : self.region_ptr[region_index + 1]]

    def describe(self, p: int) -> str:
        """``(R7, 1)`` or ``(R7/loaded, 1)``."""
        return f"({self.ts.describe(int(self.ts_state[p]))}, {int(self.nba_state[p])})"


class Letters(NamedTuple):
    """The letter id of every wFTS state and the bitmask (over ``nba.aps``) of each id."""

    of_state: np.ndarray
    masks: tuple[int, ...]


def letters_of(ts: TransitionSystem, nba: Buchi) -> Letters:
    """Letter id of every wFTS state and the bitmask of each letter: ``L(x)`` projected onto
    the automaton's propositions."""
    n = ts.num_states
    if not nba.aps:
        return Letters(np.zeros(n, dtype=np.int32), (0,))
    if len(nba.aps) > 62:
        table = np.column_stack([ts.proposition_mask(ap) for ap in nba.aps])
        packed = np.packbits(table, axis=1)
        uniq, letter_of = np.unique(packed, axis=0, return_inverse=True)
        bits = np.unpackbits(uniq, axis=1)[:, : len(nba.aps)]
        masks = tuple(sum(1 << i for i in np.flatnonzero(row)) for row in bits)
        return Letters(letter_of.reshape(-1).astype(np.int32), masks)
    codes = np.zeros(n, dtype=np.int64)
    for i, ap in enumerate(nba.aps):
        codes[ts.proposition_states(ap)] |= np.int64(1) << i
    marked = np.flatnonzero(codes)
    uniq = np.unique(codes[marked])
    letter_of = np.zeros(n, dtype=np.int32)
    if marked.size == n:
        letter_of[:] = np.searchsorted(uniq, codes)
        return Letters(letter_of, tuple(int(c) for c in uniq))
    letter_of[marked] = np.searchsorted(uniq, codes[marked]) + 1
    return Letters(letter_of, (0, *(int(c) for c in uniq)))


def build_product(ts: TransitionSystem, nba: Buchi, start: int) -> Product:
    """The product of ``ts`` and ``nba`` reachable from wFTS state ``start``."""
    n_x, n_s = ts.num_states, nba.num_states
    letter_of, masks = letters_of(ts, nba)

    # Guards, once per (Büchi state, letter): padded successor table (n_s, n_letters, K).
    succ = [[nba.successors(s, m) for m in masks] for s in range(n_s)]
    k_max = max(1, max((len(t) for row in succ for t in row), default=1))
    succ_pad = np.full((n_s, len(masks), k_max), -1, dtype=np.int32)
    for s, row in enumerate(succ):
        for lam, targets in enumerate(row):
            succ_pad[s, lam, : len(targets)] = targets

    # Candidate transitions of every pair (x, s), numbered s * n_x + x and laid out
    # (s, wFTS edge, k): already grouped by source, so counting per source gives the CSR.
    if n_x * n_s >= 2**31:
        raise ValueError(f"product of {n_x} x {n_s} states is too large")
    ts_dst = ts.indices.astype(np.int32)
    dst_s = np.take(succ_pad, letter_of[ts_dst], axis=1)  # (n_s, edges, K)
    valid = dst_s >= 0
    counts = np.add.reduceat(
        valid.reshape(n_s, -1), ts.indptr[:-1] * k_max, axis=1, dtype=np.int32
    ).ravel()
    dst_c = (dst_s * np.int32(n_x) + ts_dst[None, :, None])[valid]
    w_c = np.ascontiguousarray(np.broadcast_to(ts.weights[None, :, None], dst_s.shape)[valid])

    # Forward reachability from the initial pairs.
    n_c = n_x * n_s
    s0 = nba.successors(nba.initial, masks[int(letter_of[start])])
    init_c = [s * n_x + start for s in s0]
    reach = np.zeros(n_c, dtype=bool)
    if init_c:
        indptr_c = np.zeros(n_c + 1, dtype=np.int32)
        np.cumsum(counts, out=indptr_c[1:])
        cand = sp.csr_matrix(
            (w_c, dst_c, indptr_c),  # float data: no conversion in the BFS
            shape=(n_c, n_c),
        )
        for i in init_c:
            if not reach[i]:
                reach[breadth_first_order(cand, i, directed=True, return_predecessors=False)] = True
    ids = np.flatnonzero(reach)
    index = np.full(n_c, -1, dtype=np.int32)
    index[ids] = np.arange(ids.size, dtype=np.int32)
    keep = np.repeat(reach, counts)
    indices = index[dst_c[keep]]
    weights = w_c[keep]
    n = ids.size
    row_counts = counts[ids]
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(row_counts, out=indptr[1:])
    loops = indices == np.repeat(np.arange(n, dtype=np.int32), row_counts)

    edge_ids = np.arange(indices.size, dtype=np.int64)
    rev = sp.csr_matrix((edge_ids, indices, indptr), shape=(n, n)).tocsc()

    ts_state = ids % n_x
    nba_state = ids // n_x
    accepting = np.zeros(n_s, dtype=bool)
    accepting[list(nba.accepting)] = True

    n_regions = ts.workspace.rows * ts.workspace.cols
    region_of_p = ts.region_of[ts_state]
    region_states = np.argsort(region_of_p, kind="stable").astype(np.int64)
    region_ptr = np.zeros(n_regions + 1, dtype=np.int64)
    np.cumsum(np.bincount(region_of_p, minlength=n_regions), out=region_ptr[1:])

    return Product(
        ts=ts,
        nba=nba,
        start=start,
        ts_state=ts_state,
        nba_state=nba_state,
        index=index,
        indptr=indptr,
        indices=indices,
        weights=weights,
        rindptr=rev.indptr.astype(np.int32, copy=False),
        rindices=rev.indices.astype(np.int32, copy=False),
        redge=rev.data.astype(np.int64, copy=False),
        initial=index[np.array(init_c, dtype=np.int64)] if init_c else np.zeros(0, np.int64),
        accepting=accepting[nba_state],
        loops=loops,
        letter_of=letter_of,
        letter_masks=masks,
        region_ptr=region_ptr,
        region_states=region_states,
    )
