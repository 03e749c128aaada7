"""LTL -> state-based Büchi automaton (thesis 4.1.2, "LTL to NBA"; Lemma 3.2.1).

Two routes, same language:

* Spot (``spot.translate(f, "BA", "state-based", "small", "high")``), the general route. For
  the thesis' tasks it gives 3 states / 8 edges for ``[]<> R8 && []<> R20`` and 2 states /
  4 edges for ``([]<> R14 || []<> R15) && [] !R20``, the sizes of thesis Tables 6.1-6.2.
* The counter automaton (`agents.planning.counter_automaton`) for surveillance tasks
  (``GF`` goals with optional ``G !`` safety conjuncts): the automaton Spot would end with,
  built directly, because Spot's translation time explodes beyond about ten goals.

``method="auto"`` takes the counter route whenever the task has the surveillance shape.
Guards become cubes over the automaton's propositions (one per BDD path).
"""

from __future__ import annotations

import buddy
import spot

from agents.planning.buchi import Buchi, BuchiEdge, Cube
from agents.planning.counter_automaton import counter_automaton, surveillance_pattern
from agents.planning.errors import TaskError
from agents.planning.ltl import Task

__all__ = ["METHODS", "from_spot", "to_spot", "translate", "translate_with_spot"]

METHODS = ("auto", "spot", "counter")


def translate(task: Task, method: str = "auto") -> Buchi:
    """The Büchi automaton of a task. ``method``: ``"auto"`` (counter automaton for
    surveillance tasks, Spot otherwise), ``"spot"`` or ``"counter"`` (a `TaskError` if the
    task is not a surveillance task)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if method in ("auto", "counter"):
        pattern = surveillance_pattern(task.formula)
        if pattern is not None:
            return counter_automaton(pattern, task.spot_text)
        if method == "counter":
            raise TaskError(
                f"task {task.text!r} is not a surveillance task (GF goals and G ! safety "
                "conjuncts), so it has no counter automaton"
            )
    return translate_with_spot(task)


def translate_with_spot(task: Task) -> Buchi:
    """Spot's state-based Büchi automaton of the task (small, high effort)."""
    aut = spot.translate(task.formula, "BA", "state-based", "small", "high")
    return from_spot(aut, task.spot_text, bool(spot.is_stutter_invariant(task.formula)))


def from_spot(aut: spot.twa_graph, formula: str, stutter_invariant: bool) -> Buchi:
    """Convert a state-based Büchi `spot.twa_graph` (from ``translate(..., "BA")``)."""
    bdict = aut.get_dict()
    aps = tuple(str(ap) for ap in aut.ap())
    bit_of_var = {bdict.varnum(ap): 1 << i for i, ap in enumerate(aut.ap())}
    all_accepting = aut.acc().is_t()
    edges: list[BuchiEdge] = []
    accepting = set()
    for s in range(aut.num_states()):
        if all_accepting or aut.state_is_accepting(s):
            accepting.add(s)
        for e in aut.out(s):
            cubes = _cubes(e.cond, bit_of_var)
            if cubes:
                edges.append(BuchiEdge(s, int(e.dst), cubes))
    return Buchi(
        formula=formula,
        aps=aps,
        num_states=aut.num_states(),
        initial=aut.get_init_state_number(),
        accepting=frozenset(accepting),
        edges=tuple(edges),
        method="spot",
        stutter_invariant=stutter_invariant,
    )


def _cubes(cond: buddy.bdd, bit_of_var: dict[int, int]) -> tuple[Cube, ...]:
    """The BDD's paths to true as disjoint cubes."""
    out: list[Cube] = []
    stack = [(cond, 0, 0)]
    while stack:
        b, pos, neg = stack.pop()
        if b == buddy.bddfalse:
            continue
        if b == buddy.bddtrue:
            out.append((pos, neg))
            continue
        bit = bit_of_var[buddy.bdd_var(b)]
        stack.append((buddy.bdd_high(b), pos | bit, neg))
        stack.append((buddy.bdd_low(b), pos, neg | bit))
    return tuple(sorted(out))


def to_spot(nba: Buchi) -> spot.twa_graph:
    """The automaton as a `spot.twa_graph` on Spot's default BDD dictionary, the one
    ``spot.translate`` uses (for ``spot.are_equivalent`` and ``to_str("hoa")``)."""
    aut = spot.make_twa_graph(spot._bdd_dict)
    variables = [aut.register_ap(ap) for ap in nba.aps]
    aut.set_buchi()
    aut.prop_state_acc(True)
    aut.new_states(nba.num_states)
    aut.set_init_state(nba.initial)
    for e in nba.edges:
        cond = buddy.bddfalse
        for pos, neg in e.guard:
            cube = buddy.bddtrue
            for i, var in enumerate(variables):
                if pos >> i & 1:
                    cube = cube & buddy.bdd_ithvar(var)
                elif neg >> i & 1:
                    cube = cube & buddy.bdd_nithvar(var)
            cond = cond | cube
        aut.new_edge(e.src, e.dst, cond, [0] if e.src in nba.accepting else [])
    return aut
