"""F* (accepting states on a cycle, via SCCs) and the potential V (Def. 3.2.4) by one reverse
multi-source search, with the three ways the anchors get them wrong pinned."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from agents.planning import potential as potential_module
from agents.planning.buchi import Buchi, BuchiEdge
from agents.planning.errors import UnsatisfiableError
from agents.planning.incremental import PotentialField
from agents.planning.ltl import parse_task
from agents.planning.prefix_suffix import optimal_lasso
from agents.planning.product import build_product
from agents.planning.transition_system import build_transition_system, transition_system
from agents.planning.translation import translate
from protocol.workspace import Workspace
from tests.planning.conftest import grid_scenario, random_product

TRUE = ((0, 0),)


def line_product(edges: list[tuple[int, int, tuple]], accepting: set[int], aps=("a", "b")):
    """A 1 x 3 corridor R1 R2 R3 (R3 labelled a, R2 labelled b) times a hand-made automaton."""
    ws = Workspace(1, 3, labels={"R3": ("a",), "R2": ("b",)})
    ts = transition_system(ws)
    n = 1 + max(max(s, d) for s, d, _ in edges)
    nba = Buchi(
        formula="hand-made",
        aps=tuple(aps),
        num_states=n,
        initial=0,
        accepting=frozenset(accepting),
        edges=tuple(BuchiEdge(s, d, g) for s, d, g in edges),
        method="spot",
        stutter_invariant=True,
    )
    return build_product(ts, nba, ts.state("R1"))


def test_accepting_state_on_no_cycle_is_not_in_fstar() -> None:
    # 0 -> 1 (accepting) -> 2 -> 2 ...: the run visits an accepting state once, never again.
    product = line_product([(0, 1, TRUE), (1, 2, TRUE), (2, 2, TRUE)], {1})
    field = PotentialField(product)
    assert product.accepting.any()
    assert not field.fstar.any()
    assert np.isinf(field.V).all()  # every state is a trap
    with pytest.raises(UnsatisfiableError):
        optimal_lasso(field, product.initial, 10.0)


def test_cycle_reachable_from_f_but_not_through_f() -> None:
    # 0 -> 1 (accepting) -> 2 (accepting) -> 2: from an f in state 1 a cycle is reachable,
    # but it does not pass through f, so f is not in F*; states of 2 are.
    product = line_product([(0, 1, TRUE), (1, 2, TRUE), (2, 2, TRUE)], {1, 2})
    field = PotentialField(product)
    ones = product.nba_state == 1
    twos = product.nba_state == 2
    assert ones.any() and twos.any()
    assert not field.fstar[ones].any()
    assert field.fstar[twos].all()
    lasso = optimal_lasso(field, product.initial, 10.0)
    assert product.nba_state[lasso.accepting] == 2
    assert lasso.accepting in lasso.cycle  # the cycle passes through its accepting state


def test_dead_end_state_is_a_trap_not_a_crash() -> None:
    # state 1 (accepting) has no outgoing edge: (R3, 1) is a dead end; b leads to a loop.
    a, b = 1, 2
    edges = [(0, 1, ((a, 0),)), (0, 0, TRUE), (0, 2, ((b, 0),)), (2, 2, TRUE)]
    product = line_product(edges, {1, 2})
    field = PotentialField(product)
    dead = product.nba_state == 1
    assert dead.any()
    assert (np.diff(product.indptr)[dead] == 0).all()
    assert np.isinf(field.V[dead]).all()
    assert not field.fstar[dead].any()
    lasso = optimal_lasso(field, product.initial, 10.0)
    assert product.nba_state[lasso.accepting] == 2


@pytest.mark.parametrize("seed", range(8))
def test_fstar_and_potential_match_networkx(seed: int) -> None:
    case = random_product(100 + seed)
    product, nba, graph, node = case.product, case.nba, case.graph, case.pid
    field = PotentialField(product)
    on_cycle = {
        n
        for n in graph.nodes
        if graph.has_edge(n, n)
        or any(n in c for c in nx.strongly_connected_components(graph) if len(c) > 1)
    }
    fstar = {n for n in on_cycle if n[1] in nba.accepting}
    assert {n for n, p in node.items() if field.fstar[p]} == fstar
    rev = graph.reverse()
    dist = nx.multi_source_dijkstra_path_length(rev, fstar) if fstar else {}
    for n, p in node.items():
        assert field.V[p] == pytest.approx(dist.get(n, math.inf))
    # next state towards F*: following it costs exactly V
    nxt = field.toward_fstar()
    for p in np.flatnonzero(np.isfinite(field.V))[:20].tolist():
        total, q = 0.0, p
        while nxt[q] >= 0:
            r = int(nxt[q])
            lo, hi = product.indptr[q], product.indptr[q + 1]
            k = lo + int(np.flatnonzero(product.indices[lo:hi] == r)[0])
            total += float(product.weights[k])
            q = r
        assert field.fstar[q]
        assert total == pytest.approx(field.V[p])


def test_potential_is_one_reverse_search(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []
    real = potential_module.dijkstra

    def counting(*args, **kwargs):
        calls.append(kwargs.get("indices"))
        return real(*args, **kwargs)

    monkeypatch.setattr(potential_module, "dijkstra", counting)
    sc = grid_scenario(
        4, 4, "([]<> a || []<> b) && [] !c", labels={"R6": ["a"], "R11": ["b"], "R7": ["c"]}
    )
    ts = build_transition_system(sc)
    nba = translate(parse_task(sc.robots[0].task, sc.propositions))
    product = build_product(ts, nba, ts.state("R1"))
    field = PotentialField(product)
    assert len(calls) == 1
    assert sorted(np.asarray(calls[0]).tolist()) == np.flatnonzero(field.fstar).tolist()
