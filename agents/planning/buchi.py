"""Non-deterministic Büchi automata over integer states and bitmask letters (thesis 3.2.3).

An automaton ``B = (S, S0, 2^AP, delta, F)`` is stored as plain ints: states ``0..n-1``, one
initial state, the accepting set ``F`` (state-based acceptance: a run is accepting when it
visits ``F`` infinitely often), and edges whose guards are disjunctions of *cubes*. A cube
``(pos, neg)`` holds for a letter when every proposition of ``pos`` is true and every one of
``neg`` false; propositions are bits of the automaton's ``aps`` (bit ``i`` is ``aps[i]``) and a
letter is the bitmask of the propositions true in it. Guard evaluation is cached per
(state, letter) (`Buchi.successors`), which makes the product construction and the
execution-time tracker cheap: a grid of 10,000 regions has only a handful of distinct letters
once labels are projected onto the formula's propositions.

Convention used everywhere in this package: a run reads the label of every state it *enters*,
starting with the start state's label, so the Büchi state paired with a region is the state
after reading that region's label (`delta(S0, L(x0))` at the start).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

__all__ = ["Buchi", "BuchiEdge", "Cube", "cube_holds", "guard_holds"]

Cube = tuple[int, int]
"""``(pos, neg)`` bitmasks over the automaton's propositions."""


def cube_holds(cube: Cube, letter: int) -> bool:
    """Whether the letter (bitmask of true propositions) satisfies the cube."""
    pos, neg = cube
    return (letter & pos) == pos and not (letter & neg)


def guard_holds(guard: tuple[Cube, ...], letter: int) -> bool:
    """Whether the letter satisfies the guard (a disjunction of cubes)."""
    return any((letter & pos) == pos and not (letter & neg) for pos, neg in guard)


@dataclass(frozen=True)
class BuchiEdge:
    """``src --guard--> dst``; the guard is a disjunction of satisfiable cubes."""

    src: int
    dst: int
    guard: tuple[Cube, ...]


@dataclass(frozen=True, eq=False)
class Buchi:
    """A state-based Büchi automaton; see the module docstring for the encoding."""

    formula: str
    """the task in Spot's syntax."""
    aps: tuple[str, ...]
    num_states: int
    initial: int
    accepting: frozenset[int]
    edges: tuple[BuchiEdge, ...]
    method: str
    """how it was built: ``"spot"`` (Spot's translator) or ``"counter"`` (direct
    construction for surveillance tasks, `agents.planning.counter_automaton`)."""
    stutter_invariant: bool
    """whether the language is closed under repeating letters (no ``X`` that matters)."""
    _out: tuple[tuple[BuchiEdge, ...], ...] = field(init=False, repr=False)
    _bits: dict[str, int] = field(init=False, repr=False)
    _cache: dict[tuple[int, int], tuple[int, ...]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        out: list[list[BuchiEdge]] = [[] for _ in range(self.num_states)]
        for e in self.edges:
            if not (0 <= e.src < self.num_states and 0 <= e.dst < self.num_states):
                raise ValueError(f"edge {e.src}->{e.dst} outside states 0..{self.num_states - 1}")
            out[e.src].append(e)
        if not 0 <= self.initial < self.num_states:
            raise ValueError(f"initial state {self.initial} outside 0..{self.num_states - 1}")
        object.__setattr__(self, "_out", tuple(tuple(es) for es in out))
        object.__setattr__(self, "_bits", {ap: 1 << i for i, ap in enumerate(self.aps)})
        object.__setattr__(self, "_cache", {})

    @property
    def num_edges(self) -> int:
        """Number of edges (Spot's ``num_edges()`` for automata from Spot)."""
        return len(self.edges)

    def letter(self, propositions: Iterable[str]) -> int:
        """Bitmask of the letter in which exactly these propositions are true; names the
        formula does not mention are ignored (the automaton cannot see them)."""
        bits = self._bits
        mask = 0
        for p in propositions:
            mask |= bits.get(p, 0)
        return mask

    def out(self, state: int) -> tuple[BuchiEdge, ...]:
        """Outgoing edges of a state."""
        return self._out[state]

    def successors(self, state: int, letter: int) -> tuple[int, ...]:
        """``delta(state, letter)``, sorted; cached per (state, letter)."""
        key = (state, letter)
        hit = self._cache.get(key)
        if hit is None:
            hit = tuple(sorted({e.dst for e in self._out[state] if guard_holds(e.guard, letter)}))
            self._cache[key] = hit
        return hit

    def step(self, states: Iterable[int], letter: int) -> frozenset[int]:
        """``delta(states, letter)``: every state some state of ``states`` moves to."""
        out: set[int] = set()
        for s in states:
            out.update(self.successors(s, letter))
        return frozenset(out)

    def post(self, states: Iterable[int]) -> frozenset[int]:
        """``Post(states)`` (thesis 3.2.3): successors under some letter."""
        return frozenset(e.dst for s in states for e in self._out[s])

    def is_empty(self) -> bool:
        """Whether the automaton accepts no word: no accepting state that is reachable from
        the initial state and lies on a cycle (every guard is satisfiable by construction)."""
        reach = {self.initial}
        todo = [self.initial]
        while todo:
            s = todo.pop()
            for e in self._out[s]:
                if e.dst not in reach:
                    reach.add(e.dst)
                    todo.append(e.dst)
        for f in self.accepting & reach:
            seen: set[int] = set()
            todo = [e.dst for e in self._out[f]]
            while todo:
                s = todo.pop()
                if s == f:
                    return False
                if s not in seen:
                    seen.add(s)
                    todo.extend(e.dst for e in self._out[s])
        return True
