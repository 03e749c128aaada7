"""Oracles for the planning tests, independent of the code under test and of Spot's semantics:

* an LTL parser and an evaluator of LTL over lasso words ``u v^omega`` (fixpoints over the
  finitely many positions of the lasso);
* a product built with networkx from a `Buchi` (the guard of every edge evaluated, no cache)
  and the optimal lasso cost by all-pairs shortest paths;
* small scenario builders.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np
import yaml

from agents.planning.buchi import Buchi, guard_holds
from agents.planning.ltl import parse_task
from agents.planning.plan import Plan
from agents.planning.planner import RobotPlanner
from agents.planning.product import Product, build_product
from agents.planning.transition_system import TransitionSystem, build_transition_system
from agents.planning.translation import translate
from protocol.scenario import Scenario, parse_scenario

# -- LTL parsing ----------------------------------------------------------------------------

_TOKEN = re.compile(r"\s*(<->|->|\[\]|<>|&&|\|\||[()!&|]|[A-Za-z_][A-Za-z0-9_]*)")
_UNARY = {"!": "not", "X": "X", "F": "F", "G": "G", "[]": "G", "<>": "F"}
_BINARY_TEMPORAL = {"U": "U", "R": "R", "W": "W"}


@dataclass(frozen=True)
class Node:
    op: str
    args: tuple = ()
    name: str = ""


def parse_ltl(text: str) -> Node:
    """Parse thesis/Spot LTL (tokens separated as in the tests) into a tree. Precedence, low
    to high: <->, ->, ||, &&, U/R/W, unary."""
    tokens: list[str] = []
    pos = 0
    text = text.strip()
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if not m:
            raise ValueError(f"bad token at {pos} in {text!r}")
        tokens.append(m.group(1))
        pos = m.end()
        while pos < len(text) and text[pos].isspace():
            pos += 1
    i = 0

    def peek() -> str | None:
        return tokens[i] if i < len(tokens) else None

    def take() -> str:
        nonlocal i
        i += 1
        return tokens[i - 1]

    def iff() -> Node:
        left = implies()
        if peek() == "<->":
            take()
            return Node("iff", (left, iff()))
        return left

    def implies() -> Node:
        left = disj()
        if peek() == "->":
            take()
            return Node("implies", (left, implies()))
        return left

    def disj() -> Node:
        left = conj()
        while peek() in ("||", "|"):
            take()
            left = Node("or", (left, conj()))
        return left

    def conj() -> Node:
        left = temporal()
        while peek() in ("&&", "&"):
            take()
            left = Node("and", (left, temporal()))
        return left

    def temporal() -> Node:
        left = unary()
        if peek() in _BINARY_TEMPORAL:
            op = _BINARY_TEMPORAL[take()]
            return Node(op, (left, temporal()))
        return left

    def unary() -> Node:
        t = peek()
        if t in _UNARY:
            take()
            return Node(_UNARY[t], (unary(),))
        if t == "(":
            take()
            inner = iff()
            if take() != ")":
                raise ValueError("missing )")
            return inner
        name = take()
        if name == "true":
            return Node("true")
        if name == "false":
            return Node("false")
        return Node("ap", name=name)

    tree = iff()
    if i != len(tokens):
        raise ValueError(f"trailing tokens {tokens[i:]}")
    return tree


def holds(formula: str, word: Sequence[frozenset[str]], loop: int) -> bool:
    """Whether the lasso word ``word[:loop] (word[loop:])^omega`` satisfies ``formula``."""
    n = len(word)
    if not 0 <= loop < n:
        raise ValueError("the loop must start inside the word")
    succ = [i + 1 if i + 1 < n else loop for i in range(n)]

    def ev(node: Node) -> list[bool]:
        op = node.op
        if op == "true":
            return [True] * n
        if op == "false":
            return [False] * n
        if op == "ap":
            return [node.name in w for w in word]
        vals = [ev(a) for a in node.args]
        if op == "not":
            return [not v for v in vals[0]]
        if op == "and":
            return [a and b for a, b in zip(*vals, strict=True)]
        if op == "or":
            return [a or b for a, b in zip(*vals, strict=True)]
        if op == "implies":
            return [(not a) or b for a, b in zip(*vals, strict=True)]
        if op == "iff":
            return [a == b for a, b in zip(*vals, strict=True)]
        if op == "X":
            return [vals[0][succ[i]] for i in range(n)]
        if op == "F":
            return fixpoint(lambda i, cur: vals[0][i] or cur[succ[i]], False)
        if op == "G":
            return fixpoint(lambda i, cur: vals[0][i] and cur[succ[i]], True)
        a, b = vals
        if op == "U":
            return fixpoint(lambda i, cur: b[i] or (a[i] and cur[succ[i]]), False)
        if op == "R":
            return fixpoint(lambda i, cur: b[i] and (a[i] or cur[succ[i]]), True)
        if op == "W":
            return fixpoint(lambda i, cur: b[i] or (a[i] and cur[succ[i]]), True)
        raise ValueError(op)

    def fixpoint(step, start: bool) -> list[bool]:
        cur = [start] * n
        while True:
            new = [step(i, cur) for i in range(n)]
            if new == cur:
                return cur
            cur = new

    return ev(parse_ltl(formula))[0]


def plan_word(planner: RobotPlanner, plan: Plan) -> tuple[list[frozenset[str]], int]:
    """The lasso word the plan makes the robot read: the start's label, the prefix, then the
    suffix forever (a loop starting after the prefix)."""
    ts = planner.ts

    def label(region: str, load: str | None) -> frozenset[str]:
        return frozenset(ts.labels(ts.state(region, load)))

    word = [label(plan.start, plan.start_load)]
    word += [label(s.region, s.load) for s in plan.prefix]
    loop = len(word)
    word += [label(s.region, s.load) for s in plan.suffix]
    return word, loop


def plan_satisfies(planner: RobotPlanner, plan: Plan) -> bool:
    word, loop = plan_word(planner, plan)
    return holds(planner.task.text, word, loop)


# -- product oracle -------------------------------------------------------------------------


def oracle_product(
    ts: TransitionSystem, nba: Buchi, start: int, blocked: frozenset[str] = frozenset()
):
    """networkx product (label of the state entered), reachable part, without transitions
    into ``blocked`` regions; returns (graph, initial nodes)."""
    graph = nx.DiGraph()
    letter0 = nba.letter(ts.labels(start))
    init = [(start, e.dst) for e in nba.out(nba.initial) if guard_holds(e.guard, letter0)]
    todo = list(init)
    graph.add_nodes_from(init)
    while todo:
        x, s = todo.pop()
        for k in range(int(ts.indptr[x]), int(ts.indptr[x + 1])):
            y = int(ts.indices[k])
            if ts.region(y) in blocked:
                continue
            letter = nba.letter(ts.labels(y))
            for e in nba.out(s):
                if guard_holds(e.guard, letter):
                    node = (y, e.dst)
                    if node not in graph:
                        graph.add_node(node)
                        todo.append(node)
                    graph.add_edge((x, s), node, weight=float(ts.weights[k]))
    return graph, init


def oracle_cost(graph: nx.DiGraph, sources, accepting, gamma: float) -> float:
    """min over entries c and accepting f on a closed walk through c of
    d(P0, c) + gamma * (d(c, f) + d(f, c)), by all-pairs Dijkstra (inf if none)."""
    dist = dict(nx.all_pairs_dijkstra_path_length(graph))
    best = math.inf
    d0 = {}
    for s in sources:
        if s in dist:
            for v, d in dist[s].items():
                d0[v] = min(d0.get(v, math.inf), d)
    for f in graph.nodes:
        if not accepting(f):
            continue
        cyc = min(
            (dist[f].get(g, math.inf) + graph.edges[g, f]["weight"] for g in graph.predecessors(f)),
            default=math.inf,
        )
        for c, dc in d0.items():
            walk = cyc if c == f else dist[c].get(f, math.inf) + dist[f].get(c, math.inf)
            if walk < math.inf:
                best = min(best, dc + gamma * walk)
    return best


# -- scenarios ------------------------------------------------------------------------------


def scenario_from_yaml(text: str) -> Scenario:
    return parse_scenario(yaml.safe_load(text), "test.yaml")


def grid_scenario(
    rows: int,
    cols: int,
    task: str,
    start: str = "R1",
    labels: dict[str, list[str]] | None = None,
    blocked: Sequence[str] = (),
    gamma: float = 10.0,
    diagonal: bool = False,
) -> Scenario:
    doc = {
        "name": "test",
        "workspace": {
            "rows": rows,
            "cols": cols,
            "cell": 1.0,
            "blocked": list(blocked),
            "labels": labels or {},
        },
        "robots": [{"id": "r0", "start": start, "task": task}],
        "planning": {"gamma": gamma, "diagonal": diagonal},
    }
    return parse_scenario(doc, "test")


def random_grid(rng: np.random.Generator, rows: int, cols: int, n_blocked: int):
    """A random workspace: blocked cells (never R1), labels a, b, c on random free cells."""
    cells = [f"R{i + 1}" for i in range(rows * cols)]
    blocked = list(rng.choice(cells[1:], size=n_blocked, replace=False)) if n_blocked else []
    free = [c for c in cells if c not in blocked]
    labels: dict[str, list[str]] = {}
    for p in ("a", "b", "c"):
        for cell in rng.choice(free, size=int(rng.integers(1, 3)), replace=False):
            labels.setdefault(str(cell), []).append(p)
    return [str(b) for b in blocked], labels


RANDOM_TASKS = (
    "[]<> a",
    "[]<> a && []<> b",
    "[]<> a && []<> b && [] !c",
    "[]<> a && []<> b && []<> c",
    "([]<> a || []<> b) && [] !c",
    "<>[] a",
    "<> (a && <> b) && [] !c",
    "[] (a -> <> b) && []<> a",
    "!c U a && []<> b",
    "[]<> a && [] (b -> X !b)",
    "[] !c && <> b",
    "<> a && X X b && []<> c",
)


def region_lassos(ts: TransitionSystem, start: int, max_prefix: int, max_cycle: int):
    """Every lasso of wFTS states (prefix walk from ``start`` with at most ``max_prefix``
    steps, then a closed walk of 1..``max_cycle`` steps), with its prefix and cycle costs."""
    succ = {
        x: [
            (int(ts.indices[k]), float(ts.weights[k]))
            for k in range(ts.indptr[x], ts.indptr[x + 1])
        ]
        for x in range(ts.num_states)
    }

    def walks(x: int, length: int):
        if length == 0:
            yield [x], 0.0
            return
        for path, cost in walks(x, length - 1):
            for y, w in succ[path[-1]]:
                yield [*path, y], cost + w

    for lp in range(max_prefix + 1):
        for prefix, pc in walks(start, lp):
            end = prefix[-1]
            for lc in range(1, max_cycle + 1):
                for cycle, cc in walks(end, lc):
                    if cycle[-1] == end:
                        yield prefix, cycle[1:], pc, cc


__all__ = [
    "RANDOM_TASKS",
    "grid_scenario",
    "holds",
    "oracle_cost",
    "oracle_product",
    "parse_ltl",
    "plan_satisfies",
    "plan_word",
    "random_grid",
    "region_lassos",
    "scenario_from_yaml",
]


@dataclass(frozen=True)
class RandomProduct:
    """A product on a random 3 x 4 grid and task, with its independent networkx oracle."""

    ts: TransitionSystem
    nba: Buchi
    start: int
    product: Product
    graph: nx.DiGraph
    initial: list
    pid: dict[tuple[int, int], int]
    """``(wFTS state, Büchi state)`` -> our product state id."""


def random_product(seed: int) -> RandomProduct:
    """`RandomProduct` for ``seed``: random blocked regions and labels, a task of
    `RANDOM_TASKS`, the robot starting in R1."""
    rng = np.random.default_rng(seed)
    blocked, labels = random_grid(rng, 3, 4, int(rng.integers(0, 3)))
    task = RANDOM_TASKS[int(rng.integers(len(RANDOM_TASKS)))]
    sc = grid_scenario(3, 4, task, labels=labels, blocked=blocked)
    ts = build_transition_system(sc)
    nba = translate(parse_task(task, sc.propositions))
    start = ts.state("R1")
    product = build_product(ts, nba, start)
    graph, initial = oracle_product(ts, nba, start)
    pid = {
        (int(product.ts_state[p]), int(product.nba_state[p])): p for p in range(product.num_states)
    }
    return RandomProduct(ts, nba, start, product, graph, initial, pid)
