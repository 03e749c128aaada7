"""The maximal self-reachable accepting set F* and the potential function V (thesis
Defs. 3.2.2-3.2.4).

``F*`` is read as the accepting states that lie on a cycle of the product (an accepting run can
return to them forever). The literal Def. 3.2.2 ("every state of A reaches *some* state of A")
would also admit an accepting state that merely reaches such a cycle, and give it potential 0
although no accepting run passes through it again; that reading is the anchors' bug and is
avoided. An accepting ``f`` is on a cycle iff its strongly connected component has more than
one state or ``f`` has a self-loop; one SCC decomposition finds all of them.

``V(p) = min_{f in F*} d(p, f)`` (Eq. 3.2 distances, 0 on F*) for every product state at once:
one multi-source shortest-path search from F* over the reversed product. States that reach no
state of F* (trap states, dead ends included) get ``V = inf``.

Blocked states (regions a person stands in, `agents.planning.incremental`) lose their incoming
transitions: nothing enters them, so no cycle passes through them, while a robot already inside
one may still leave. Both functions take that mask.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra

from agents.planning.product import Product

__all__ = ["Potential", "accepting_cycles", "active_structure", "potential", "self_loops"]


def self_loops(product: Product) -> np.ndarray:
    """``(N,)`` bool: product states with a transition to themselves."""
    out = np.zeros(product.num_states, dtype=bool)
    out[product.indices[product.loops]] = True
    return out


def active_structure(product: Product, blocked: np.ndarray | None = None) -> sp.csr_matrix:
    """The product's transition structure without the transitions into ``blocked`` states
    (a CSR matrix of the weights, for reachability and SCC searches: explicit zeros are
    transitions too)."""
    n = product.num_states
    if blocked is None or not blocked.any():
        return sp.csr_matrix((product.weights, product.indices, product.indptr), shape=(n, n))
    keep = ~blocked[product.indices]
    csum = np.zeros(product.num_edges + 1, dtype=np.int64)
    np.cumsum(keep, out=csum[1:])
    indptr = csum[product.indptr].astype(np.int32)
    return sp.csr_matrix((product.weights[keep], product.indices[keep], indptr), shape=(n, n))


def accepting_cycles(
    product: Product,
    blocked: np.ndarray | None = None,
    loops: np.ndarray | None = None,
) -> np.ndarray:
    """``F*`` as an ``(N,)`` bool mask: accepting, not blocked, and on a cycle of the product
    (its SCC has more than one state, or it has a self-loop). ``loops`` is `self_loops`
    (computed when omitted)."""
    if product.num_states == 0:
        return np.zeros(0, dtype=bool)
    graph = active_structure(product, blocked)
    _, labels = connected_components(graph, directed=True, connection="strong")
    size = np.bincount(labels)
    if loops is None:
        loops = self_loops(product)
    on_cycle = (size[labels] > 1) | loops
    fstar = product.accepting & on_cycle
    if blocked is not None:
        fstar &= ~blocked
    return fstar


@dataclass(frozen=True, eq=False)
class Potential:
    """The potential of every product state and the way down it."""

    values: np.ndarray
    """``(N,)`` V [m] (Def. 3.2.4); inf on trap states."""
    toward: np.ndarray
    """``(N,)`` next state on a shortest path to F* (-9999 on F* and trap states)."""


def potential(reverse_graph: sp.csr_matrix, fstar: np.ndarray) -> Potential:
    """``V`` (Def. 3.2.4) for every product state by one multi-source Dijkstra from ``F*``
    over ``reverse_graph`` (the reversed product, weights [m], inf on transitions into
    blocked states)."""
    sources = np.flatnonzero(fstar)
    n = reverse_graph.shape[0]
    if sources.size == 0:
        return Potential(np.full(n, np.inf), np.full(n, -9999, dtype=np.int32))
    dist, nxt, _ = dijkstra(
        reverse_graph, directed=True, indices=sources, min_only=True, return_predecessors=True
    )
    return Potential(dist, nxt)
