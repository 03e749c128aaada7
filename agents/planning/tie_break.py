"""Which of several equally short routes a plan takes: the one through the lowest-numbered
regions.

On a grid most pairs of regions are joined by many shortest routes, and the planner's
searches (scipy's Dijkstra) return whichever their heap happens to settle first. The plans of
the thesis (Tables 6.1 and 6.2) follow one rule instead, the one a Dijkstra that settles ties
by region number gives: walking back from the end of a route, the predecessor of each region
is the lowest-numbered region that is one step shorter from the start (R17 -> R21 is
R17 R16 R15 R21, not R17 R23 R22 R21). A scenario chooses it with ``planning.ties: lowest``
(the thesis experiments do); it makes every plan a function of the workspace and the task
alone, and reproduces the thesis' routes wherever they are optimal. It is not the default
(``search``): it sends every robot along the lowest-numbered lanes, and on
``team_warehouse`` it put two robots on one corridor that the search's routes keep apart.
It decides the optimal plan's routes (`agents.planning.prefix_suffix`); a detour around
regions a standing body holds (`RobotPlanner.plan_around`) keeps the search's: on
``exp2_commfree`` the lowest detour led rosie2 back beside the parked rosie0 again and again
(47 yields to it in 185 s against none).

The walk back reads only a search's distances and the reverse adjacency: a state ``u`` is a
predecessor of ``v`` on a shortest route when ``d(u) + w(u, v) = d(v)``; among those it takes
the least `route_key` (region number, then product state id). Zero-cost transitions (stays,
load changes in place) are followed only where no costed one is tight, through the search's
own predecessor array, so the walk always ends.

The same walk keeps a re-plan out of the way of the bodies a robot has just given way to or
gone around (`RobotPlanner.plan`'s ``shun``): their regions come last in the key and the
regions farther from them first, so of the equally short routes to the next goal one that
keeps out of them is taken, at no cost; where none enters fewer of them (a door every route
passes), the search's route stays. In the four-way crossing a robot that had sidestepped
into the next lane was sent back by the search's route into the lane of the robot it had
just passed, and pushed back along it.
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np
import scipy.sparse as sp

from agents.planning.product import Product

__all__ = ["lowest_walk", "route_key"]


def route_key(product: Product, shun: Collection[int] = ()) -> np.ndarray:
    """``(N,)`` int64 order of the product's states for ties: region number, then the state
    id (Büchi state, load). With ``shun`` (region indices): the states of those regions
    last, and before that the farther a state's region is from them (centre to centre, cm)
    the earlier, so a route that cannot keep out of them keeps its distance from them where
    it can."""
    n = product.num_states
    region = product.ts.region_of[product.ts_state].astype(np.int64)
    key = region * n + np.arange(n, dtype=np.int64)
    if not shun:
        return key
    centres = product.ts.workspace.centers()
    away = np.fromiter(shun, dtype=np.int64, count=len(shun))
    gap = np.linalg.norm(centres[:, None, :] - centres[None, away, :], axis=2).min(axis=1)
    near = np.rint(100.0 * (gap.max() - gap)).astype(np.int64)  # 0 for the farthest
    near[away] = int(near.max()) + 1
    return near[region] * (int(region.max()) + 1) * n + key


def lowest_walk(
    reverse: sp.csr_matrix,
    dist: np.ndarray,
    pred: np.ndarray,
    target: int,
    key: np.ndarray,
    target_dist: float | None = None,
) -> list[int]:
    """The shortest route from the search's source(s) to ``target``, source first, taking
    the lowest-``key`` predecessor at every tie (module docstring).

    ``reverse``: the searched graph's reverse adjacency (row v: predecessors u, weight
    w(u, v)); ``dist``, ``pred``: that search's distances and predecessor array (-9999 at a
    source). ``target_dist`` is the cost to reach ``target`` when it is more than
    ``dist[target]``: a cycle back to the search's source (the source's distance is 0, the
    cycle's its length); the first step back then leaves the source."""
    indptr, indices, data = reverse.indptr, reverse.indices, reverse.data
    walk = [target]
    v = target
    dv = float(dist[target]) if target_dist is None else float(target_dist)
    first = target_dist is not None
    while first or pred[v] >= 0:
        lo, hi = int(indptr[v]), int(indptr[v + 1])
        us = indices[lo:hi]
        w = data[lo:hi]
        tol = 1e-9 * max(1.0, dv)
        close = np.abs(dist[us] + w - dv) <= tol
        tight = close & (w > tol)
        if not tight.any() and first:
            tight = close & (us != v)  # a cycle closed by a zero-cost transition
        if tight.any():
            cand = us[tight]
            u = int(cand[np.argmin(key[cand])])
            dv = float(dist[u])
        elif first:
            u = v  # the cycle is the source's own zero-cost stay
            dv = 0.0
        else:
            u = int(pred[v])
            dv = float(dist[u])
        first = False
        walk.append(u)
        v = u
        if dv <= 0.0 and pred[v] < 0:
            break
    walk.reverse()
    return walk
