"""The reference planner of P_MAS_TG / ltl_automaton_core, for comparison only.

It is what the thesis' planner does (thesis 4.1.2, [25]), written the way those packages do
it: the task's automaton from the translator (Spot here, LTL2BA there) with its guards as
formulas (Spot BDDs); ``ProdAut.build_full`` makes a networkx graph over *all* pairs
``((region, load), buchi_state)``, evaluating the guard of every Büchi edge against the label
of the *source* wFTS state for every wFTS transition (no cache); every pair with an accepting
Büchi state is in ``accept``. Then ``dijkstra_plan_networkX``: one Dijkstra from the initial
state for the prefixes and one Dijkstra from *each* reachable accepting state for its
shortest cycle; the plan minimises ``d(p0, f) + gamma * cycle(f)``, the cycle entered at
``f``. The run is the same automaton run on the same word as in `agents.planning.product`
(which reads the label of the state entered), shifted by one step; its cost is never below
that of `agents.planning.prefix_suffix.optimal_lasso`, which also joins the cycle at its
cheapest entry. Deliberately naive: for benchmarks and as a sanity bound in tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import buddy
import networkx as nx
import spot

from agents.planning.errors import UnsatisfiableError
from agents.planning.ltl import Task
from agents.planning.transition_system import TransitionSystem

__all__ = ["NaivePlan", "NaiveProduct", "naive_plan", "naive_product"]

Node = tuple[tuple[str, str | None], int]


@dataclass(frozen=True)
class NaivePlan:
    """The P_MAS_TG plan: product nodes of prefix and cycle, costs."""

    prefix: tuple[Node, ...]
    cycle: tuple[Node, ...]
    prefix_cost: float
    cycle_cost: float
    gamma: float
    product_states: int
    product_edges: int
    dijkstras: int
    """searches run: one for the prefixes and one per reachable accepting state."""

    @property
    def cost(self) -> float:
        return self.prefix_cost + self.gamma * self.cycle_cost


class NaiveProduct(NamedTuple):
    """The networkx product, its initial nodes, and the automaton's size."""

    graph: nx.DiGraph
    initial: list[Node]
    nba_states: int
    nba_edges: int


def naive_product(ts: TransitionSystem, task: Task, start: int) -> NaiveProduct:
    """Spot's automaton and ``build_full``: the product over all pairs as a networkx graph of
    tuples."""
    aut = spot.translate(task.formula, "BA", "state-based", "small", "high")
    bdict = aut.get_dict()
    variables = {str(ap): bdict.varnum(ap) for ap in aut.ap()}
    accepting = {s for s in range(aut.num_states()) if aut.state_is_accepting(s)}
    edges = {s: [(int(e.dst), e.cond) for e in aut.out(s)] for s in range(aut.num_states())}
    names = [(ts.region(x), ts.load(x)) for x in range(ts.num_states)]
    graph = nx.DiGraph()
    for x in range(ts.num_states):
        for s in range(aut.num_states()):
            graph.add_node((names[x], s), accepting=s in accepting)
    for x in range(ts.num_states):
        label = set(ts.labels(x))
        letter = buddy.bddtrue  # the source state's label as a full assignment
        for ap, var in variables.items():
            letter &= buddy.bdd_ithvar(var) if ap in label else buddy.bdd_nithvar(var)
        for s in range(aut.num_states()):
            for k in range(int(ts.indptr[x]), int(ts.indptr[x + 1])):
                y = int(ts.indices[k])
                for dst, cond in edges[s]:
                    if (cond & letter) != buddy.bddfalse:
                        graph.add_edge((names[x], s), (names[y], dst), weight=float(ts.weights[k]))
    initial = [(names[start], aut.get_init_state_number())]
    return NaiveProduct(graph, initial, aut.num_states(), aut.num_edges())


def naive_plan(ts: TransitionSystem, task: Task, start: int, gamma: float) -> NaivePlan:
    """Translate with Spot, build the full networkx product and run
    ``dijkstra_plan_networkX``."""
    product = naive_product(ts, task, start)
    graph, initial = product.graph, product.initial
    accept = [n for n, acc in graph.nodes(data="accepting") if acc]
    best: tuple[float, NaivePlan] | None = None
    searches = 0
    for init in initial:
        dist, paths = nx.single_source_dijkstra(graph, init)
        searches += 1
        for f in accept:
            if f not in dist:
                continue
            searches += 1
            pre, loop = nx.dijkstra_predecessor_and_distance(graph, f)
            closing = {
                g: loop[g] + graph.edges[g, f]["weight"] for g in graph.predecessors(f) if g in loop
            }
            if not closing:
                continue
            g = min(closing, key=closing.__getitem__)
            cycle = [g]
            while cycle[-1] != f:
                cycle.append(pre[cycle[-1]][0])
            cycle.reverse()
            plan = NaivePlan(
                prefix=tuple(paths[f]),
                cycle=(*cycle[1:], f),
                prefix_cost=dist[f],
                cycle_cost=closing[g],
                gamma=gamma,
                product_states=graph.number_of_nodes(),
                product_edges=graph.number_of_edges(),
                dijkstras=0,
            )
            if best is None or plan.cost < best[0]:
                best = (plan.cost, plan)
    if best is None or not math.isfinite(best[0]):
        raise UnsatisfiableError("no accepting cycle is reachable (naive planner)")
    return replace(best[1], dijkstras=searches)
