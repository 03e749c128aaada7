"""The robot's weighted finite transition system (wFTS, thesis 3.2.1 and 4.3.1).

One state per region that is not blocked, or, with an action model (thesis 4.1.2), one per
(region, load state). Moves go to the 4-connected neighbours (8-connected with
``PlanningParams.diagonal``; a diagonal move needs both cells it cuts past to be free, so the
robot never grazes a blocked corner) and keep the load; an action changes the load at its
region and keeps the region, so every transition changes one dimension only. Every state has a
self-loop ("stay") of weight 0. Weights: the distance between region centres for a move
[m] (``cell`` or ``cell * sqrt(2)``), the declared cost for an action. With right-hand
traffic (``PlanningParams.keep_right``) a move into a region `off_lane` for its direction
weighs ``1 + keep_right`` times its distance, so the weights are directed.

The labelling ``L(x)`` is the region's name, its declared labels and the load state's name.

States are ints ``x = slot * n_loads + load`` (``slot`` = rank of the region among the free
regions, row-major) and the transition relation is a CSR adjacency (``indptr``,
``indices``, ``weights``, ``action``), sorted by source then target, self-loops included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from agents.planning.errors import PlanningError
from protocol.scenario import ActionModel, Scenario
from protocol.workspace import Workspace

__all__ = [
    "NO_ACTION",
    "Transition",
    "TransitionSystem",
    "Transitions",
    "build_transition_system",
    "transition_system",
]

NO_ACTION = -1
"""``action`` value of moves and stays."""


class Transition(NamedTuple):
    """One transition: its weight and its action's name (None for a move or a stay)."""

    weight: float
    action: str | None


class Transitions(NamedTuple):
    """Several transitions: weights and action indices (`NO_ACTION` for moves and stays)."""

    weights: np.ndarray
    actions: np.ndarray


@dataclass(frozen=True, eq=False)
class TransitionSystem:
    """A wFTS over integer states; see the module docstring."""

    workspace: Workspace
    loads: tuple[str, ...]
    """load states of the action model, () without one."""
    action_names: tuple[str, ...]
    region_of: np.ndarray
    """``(num_states,)`` row-major workspace region index of each state."""
    load_of: np.ndarray
    """``(num_states,)`` load index of each state (0 without an action model)."""
    state_of: np.ndarray
    """``(num_regions * n_loads,)`` state of (region index, load), -1 for blocked regions."""
    indptr: np.ndarray
    indices: np.ndarray
    weights: np.ndarray
    """[m] for moves (centre distance; times ``1 + keep_right`` off the lane), the
    action's cost for actions, 0 for stays."""
    action: np.ndarray
    """index into ``action_names`` per edge, `NO_ACTION` for moves and stays."""
    initial_load: int
    diagonal: bool
    _label_regions: dict[str, np.ndarray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        ws = self.workspace
        marked: dict[str, list[int]] = {}
        for name, labels in ws.labels.items():
            for p in labels:
                marked.setdefault(p, []).append(ws.index(name))
        arrays = {p: np.array(sorted(v), dtype=np.int64) for p, v in marked.items()}
        object.__setattr__(self, "_label_regions", arrays)

    @property
    def n_loads(self) -> int:
        return max(1, len(self.loads))

    @property
    def num_states(self) -> int:
        return int(self.region_of.shape[0])

    @property
    def num_edges(self) -> int:
        """Transitions, self-loops included."""
        return int(self.indices.shape[0])

    def state(self, region: str, load: str | None = None) -> int:
        """The state of a free region (and load state; the initial one when omitted)."""
        ws = self.workspace
        if region not in ws:
            raise PlanningError(f"unknown region {region!r} (regions are R1..R{ws.rows * ws.cols})")
        li = self.load_index(load)
        x = int(self.state_of[ws.index(region) * self.n_loads + li])
        if x < 0:
            raise PlanningError(f"region {region} is blocked (a static obstacle)")
        return x

    def load_index(self, load: str | None) -> int:
        """Index of a load state; the initial one for None."""
        if load is None:
            return self.initial_load
        if load not in self.loads:
            known = ", ".join(self.loads) if self.loads else "none: no action model"
            raise PlanningError(f"unknown load state {load!r} (load states: {known})")
        return self.loads.index(load)

    def region(self, x: int) -> str:
        """Region name of state ``x``."""
        return f"R{int(self.region_of[x]) + 1}"

    def load(self, x: int) -> str | None:
        """Load state name of ``x``, None without an action model."""
        return self.loads[int(self.load_of[x])] if self.loads else None

    def labels(self, x: int) -> tuple[str, ...]:
        """``L(x)``: region name, declared labels, load state."""
        name = self.region(x)
        out = self.workspace.region_labels(name)
        return (*out, self.loads[int(self.load_of[x])]) if self.loads else out

    def successors(self, x: int) -> np.ndarray:
        """States reachable in one transition (the state itself included)."""
        return self.indices[self.indptr[x] : self.indptr[x + 1]]

    def edge(self, x: int, y: int) -> Transition:
        """Weight and action name (None for a move or stay) of the transition ``x -> y``."""
        found = self.edges([x], [y])
        a = int(found.actions[0])
        return Transition(float(found.weights[0]), None if a == NO_ACTION else self.action_names[a])

    def edges(self, xs: list[int], ys: list[int]) -> Transitions:
        """Weights and action indices (`NO_ACTION` for moves and stays) of the transitions
        ``xs[i] -> ys[i]``, vectorised; `PlanningError` if one is not a transition."""
        # Each state has a handful of transitions: compare the wanted target with every
        # slot of the source's CSR row at once (no per-system index to build).
        x = np.asarray(xs, dtype=np.int64)
        y = np.asarray(ys, dtype=np.int64)
        if x.size == 0:
            return Transitions(self.weights[:0], self.action[:0])
        start = self.indptr[x].astype(np.int64)
        degree = self.indptr[x + 1] - start
        slots = np.arange(int(degree.max()))
        pos = start[:, None] + slots[None, :]
        inside = slots[None, :] < degree[:, None]
        hit = inside & (self.indices[np.where(inside, pos, 0)] == y[:, None])
        bad = ~hit.any(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise PlanningError(
                f"no transition {self.describe(int(xs[i]))} -> {self.describe(int(ys[i]))}"
            )
        k = pos[np.arange(x.size), hit.argmax(axis=1)]
        return Transitions(self.weights[k], self.action[k])

    def describe(self, x: int) -> str:
        """``R7`` or ``R7/loaded``."""
        load = self.load(x)
        return self.region(x) if load is None else f"{self.region(x)}/{load}"

    def proposition_states(self, proposition: str) -> np.ndarray:
        """States whose label holds ``proposition``, sorted."""
        ws = self.workspace
        if proposition in self.loads:
            return np.flatnonzero(self.load_of == self.loads.index(proposition))
        if proposition in ws:
            regions = np.array([ws.index(proposition)], dtype=np.int64)
        else:
            regions = self._label_regions.get(proposition, np.zeros(0, dtype=np.int64))
        n = self.n_loads
        states = self.state_of[(regions[:, None] * n + np.arange(n)[None, :]).ravel()]
        return states[states >= 0]

    def proposition_mask(self, proposition: str) -> np.ndarray:
        """``(num_states,)`` bool: where ``proposition`` is in ``L(x)``."""
        ws = self.workspace
        if proposition in self.loads:
            return self.load_of == self.loads.index(proposition)
        if proposition in ws:
            return self.region_of == ws.index(proposition)
        marked = np.zeros(ws.rows * ws.cols, dtype=bool)
        marked[self._label_regions.get(proposition, np.zeros(0, dtype=np.int64))] = True
        return marked[self.region_of]


def build_transition_system(scenario: Scenario) -> TransitionSystem:
    """The wFTS of a scenario's workspace, action model, ``planning.diagonal`` and
    ``planning.keep_right``."""
    planning = scenario.planning
    return transition_system(
        scenario.workspace, scenario.actions, planning.diagonal, planning.keep_right
    )


def off_lane(free: np.ndarray, dr: int, dc: int) -> np.ndarray:
    """``(rows, cols)`` bool: entering the cell moving by ``(dr, dc)`` (rows up, columns
    right) keeps the robot out of its right-hand lane: the cell has free cells on its right
    (looking along the move) and no fewer there than on its left. A one-cell street has no
    lane to keep; in a wider one the right half is the lane, the centre line is not in it.

    ``free``: ``(rows, cols)`` bool, the regions that are not blocked (a blocked cell is
    never off its lane). Runs of free cells are counted straight across the move (the right
    of ``(dx, dy)`` is ``(dy, -dx)``), up to the first blocked cell or the map's edge."""
    rows, cols = free.shape
    right, left = (-dc, dr), (dc, -dr)  # (dr, dc) of the perpendicular steps

    n = max(rows, cols)  # the longest run across; pad that far with "no cell"
    padded = np.zeros((rows + 2 * n, cols + 2 * n), dtype=bool)
    padded[n : n + rows, n : n + cols] = free

    def run(step: tuple[int, int]) -> np.ndarray:
        """Consecutive free cells from each cell's neighbour on, along ``step``."""
        count = np.zeros((rows, cols), dtype=np.int64)
        going = np.ones((rows, cols), dtype=bool)
        for k in range(1, n):
            r0, c0 = n + k * step[0], n + k * step[1]
            going &= padded[r0 : r0 + rows, c0 : c0 + cols]
            if not going.any():
                break  # every run has met a wall: streets end the loop early
            count += going
        return count

    on_right = run(right)
    return free & (on_right > 0) & (on_right >= run(left))


def transition_system(
    ws: Workspace,
    actions: ActionModel | None = None,
    diagonal: bool = False,
    keep_right: float = 0.0,
) -> TransitionSystem:
    """The wFTS of a workspace (its ``blocked`` regions left out) and optional actions.

    Built as a padded table of transition *slots* per state, laid out in increasing target
    order (the neighbours below, the left one, this region at each load -- the stay and the
    actions --, the right one, the neighbours above), so the CSR needs no sort.

    ``keep_right``: a move that enters a region `off_lane` for its direction weighs that
    fraction more (right-hand traffic: two robots of one street drive in opposite lanes and
    meet no more head-on); 0 keeps the weights the distances."""
    loads = actions.states if actions is not None else ()
    n_loads = max(1, len(loads))
    rows, cols = ws.rows, ws.cols
    n_regions = rows * cols
    free = np.ones(n_regions, dtype=bool)
    for name in ws.blocked:
        free[ws.index(name)] = False
    free_idx = np.flatnonzero(free)
    n_free = free_idx.size
    n_states = n_free * n_loads
    state_of = np.full(n_regions * n_loads, -1, dtype=np.int64)
    region_of = np.repeat(free_idx, n_loads)
    load_of = np.tile(np.arange(n_loads), n_free)
    state_of[region_of * n_loads + load_of] = np.arange(n_states)

    if diagonal:
        before = [(-1, -1), (-1, 0), (-1, 1), (0, -1)]
        after = [(0, 1), (1, -1), (1, 0), (1, 1)]
    else:
        before = [(-1, 0), (0, -1)]
        after = [(0, 1), (1, 0)]
    # TS state of every (row, col, load), padded with a border of -1 (no state).
    padded = np.full((rows + 2, cols + 2, n_loads), -1, dtype=np.int64)
    padded[1:-1, 1:-1, :] = state_of.reshape(rows, cols, n_loads)

    def shifted(dr: int, dc: int) -> np.ndarray:
        return padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols, :]

    def move_slot(dr: int, dc: int) -> tuple[np.ndarray, float | np.ndarray]:
        """The targets ``(n_free, n_loads)`` of the move ``(dr, dc)`` and their weight: one
        for all, or ``(n_free,)`` with ``keep_right``."""
        target = shifted(dr, dc)
        if dr and dc:  # no corner cutting past a blocked cell
            target = np.where((shifted(dr, 0) >= 0) & (shifted(0, dc) >= 0), target, -1)
        target = target.reshape(n_regions, n_loads)[free_idx]
        weight = ws.cell * (math.sqrt(2.0) if dr and dc else 1.0)
        if keep_right <= 0.0:
            return target, weight
        # The entered region's lane, read at the source: shift the grid by the move.
        entered = np.zeros((rows + 2, cols + 2), dtype=bool)
        entered[1:-1, 1:-1] = off_lane(free.reshape(rows, cols), dr, dc)
        entered = entered[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols].ravel()[free_idx]
        return target, weight * (1.0 + keep_right * entered)

    moves_before = [move_slot(dr, dc) for dr, dc in before]
    here = np.arange(n_states).reshape(n_free, n_loads)
    mid = np.full((n_free, n_loads, n_loads), -1, dtype=np.int64)
    li = np.arange(n_loads)
    mid[:, li, li] = here  # the stay, weight 0
    mid_w = mid_a = None  # the middle columns' own weights and actions, with actions only
    action_names: tuple[str, ...] = ()
    initial_load = 0
    if actions is not None:
        mid_w = np.zeros((n_free, n_loads, n_loads))
        mid_a = np.full((n_free, n_loads, n_loads), NO_ACTION, dtype=np.int64)
        action_names = tuple(a.name for a in actions.actions)
        initial_load = loads.index(actions.initial)
        slot_of_region = np.full(n_regions, -1, dtype=np.int64)
        slot_of_region[free_idx] = np.arange(n_free)
        for k, a in enumerate(actions.actions):
            if a.from_state == a.to_state:
                continue  # changes nothing: the stay already does it for free
            sl = int(slot_of_region[ws.index(a.region)])
            lf, lt = loads.index(a.from_state), loads.index(a.to_state)
            if mid[sl, lf, lt] < 0 or a.cost < mid_w[sl, lf, lt]:  # keep the cheapest
                mid[sl, lf, lt] = here[sl, lt]
                mid_w[sl, lf, lt] = a.cost
                mid_a[sl, lf, lt] = k
    moves_after = [move_slot(dr, dc) for dr, dc in after]
    table = [t[:, :, None] for t, _ in moves_before] + [mid]
    table += [t[:, :, None] for t, _ in moves_after]
    full = np.concatenate(table, axis=2)  # (state slot, load, column)
    present = full >= 0
    # A move's weight is its direction's (without lanes), so weights and actions go by
    # column; only the middle columns (the stays and the actions) differ per state.
    n_before = len(moves_before)
    col_w = [w for _, w in moves_before] + [0.0] * n_loads + [w for _, w in moves_after]
    if mid_w is None and keep_right <= 0.0:
        weights = np.broadcast_to(np.array(col_w), full.shape)[present]
        action = np.full(weights.shape, NO_ACTION, dtype=np.int64)
    else:
        full_w = np.empty(full.shape)
        for j, w in enumerate(col_w):
            full_w[:, :, j] = w[:, None] if isinstance(w, np.ndarray) else w
        full_a = np.full(full.shape, NO_ACTION, dtype=np.int64)
        if mid_w is not None:
            mid_cols = slice(n_before, n_before + n_loads)
            full_w[:, :, mid_cols] = mid_w
            full_a[:, :, mid_cols] = mid_a
        weights, action = full_w[present], full_a[present]
    # Row pointers: the running count of present slots at the end of each state's row (a
    # flat cumsum is far cheaper than counting along the short last axis).
    indptr = np.zeros(n_states + 1, dtype=np.int64)
    running = np.cumsum(present.ravel())
    indptr[1:] = running[full.shape[2] - 1 :: full.shape[2]]
    return TransitionSystem(
        workspace=ws,
        loads=loads,
        action_names=action_names,
        region_of=region_of,
        load_of=load_of,
        state_of=state_of,
        indptr=indptr,
        indices=full[present],
        weights=weights.astype(np.float64, copy=False),
        action=action,
        initial_load=initial_load,
        diagonal=diagonal,
    )
