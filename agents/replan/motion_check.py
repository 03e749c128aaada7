"""The test every edge of the local tree must pass (thesis Algorithm 2, lines 3-4 and 6):
Büchi states along the edge, ``V < inf``, ``isObstFree`` and ``safeMotion``.

An edge is the straight segment ``[xi_n, xi_r]`` driven in ``tau_s`` seconds (one tree level;
node ``d`` levels deep is reached at ``t0 + d tau_s``). It is kept only if all of these hold:

1. **Region trace (line 6, for every region crossed).** The segment's grid cells, in order
   (`agents.replan.grid_traversal`), are entered one by one from the parent's belief,
   ``B <- delta(B, L(region))`` (`RobotPlanner.advance`), and after each the belief must be
   non-empty with ``V_Tc(region, B) < inf`` (Def. 3.2.5). A segment through a grid corner
   is checked through *both* cells sharing the corner, each on its own, and then takes the
   tracker's belief for the diagonal move (the union over the two), so whichever cell the
   robot is seen in, its tracked belief stays live.

   Line 6 writes ``beta(xi_r) ∩ (B ∪ Post(B))``: ``Post`` over *any* letter, an
   over-approximation of the states the run can be in, under which a path could look live
   while the states the robot's tracker will actually hold are not (``delta`` with the
   region's own letter is a subset of ``Post``). We use the exact ``delta``, the belief the
   robot's executive will hold when it drives the path, so every edge kept here is also kept
   by line 6, and the caller re-plans from exactly the end node's tracked belief.

2. **isObstFree (line 4).** The robot's footprint stays out of the statically blocked
   regions and inside the workspace: the centre keeps ``footprint / 2`` [m] from every
   blocked box and from the walls (thesis: "tested considering the base footprint of the HEBI
   Rosie base, set to 0.64 meters"; the navigation MPC keeps the same square inside its
   boxes). It also keeps `ReplanParams.trap_margin` from the boxes of the trap regions of
   the beliefs at both ends (`RobotPlanner.trap_mask`): never entering them is item 1, the
   margin is room for the tracker.

3. **safeMotion (line 4).** At every time of the edge the centre keeps each obstacle's
   keep-out radius (``safe_distance`` plus its prediction growth, `agents.replan.obstacles`)
   from the obstacle's centre *at that time* (timed trajectories at matching times).

Checks 2 and 3 are evaluated at ``substeps + 1`` evenly spaced instants of the edge, ``h``
apart, and made exact in between by a Lipschitz margin (distance functions change at most at
the relative speed ``L``, the robot's planning speed plus the obstacle's bound):
``min f >= min_k f_k - L h / 2``. The edge's arc, when its constant body twist is
held for the whole edge instead of tracked, bulges at most
``(L / 2) tan(w_max tau_s / 4)`` beyond its chord of length ``L`` (`chord_sagitta`); that is
added too.

Escape rule. A robot that is already closer than a clearance (pushed by a person, or a body
that walked up) could otherwise not move at all. For each constraint with value
``f = distance - clearance`` at the edge's start, the edge must keep ``f >= margin`` at
every check instant (so ``f >= 0`` at every instant) when it starts with ``f >= margin``,
and otherwise must never make ``f`` smaller than at its start at the check instants. The
margins are the same for every edge, so by induction: a root with ``f >= margin`` gives a
path with ``f >= 0`` throughout; a root inside the margin band gives a path that is never
worse than the root at the check instants and at most ``L h / 2`` (about 2 cm) below it in
between; the safety filter's hard constraint covers the rest.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from agents.planning.errors import TrackingError
from agents.planning.planner import RobotPlanner
from agents.planning.tracking import Belief
from agents.replan.errors import ReplanInputError
from agents.replan.grid_traversal import crossed_cells
from agents.replan.obstacles import Obstacle, ObstacleTimeline
from protocol.scenario import ReplanParams, RobotParams

__all__ = [
    "REJECT_HORIZON",
    "REJECT_OBSTACLE",
    "REJECT_REGION",
    "REJECT_STATIC",
    "MotionChecker",
]

REJECT_REGION = -1
"""Line 6: a crossed region empties the belief or makes ``V`` infinite."""
REJECT_STATIC = -2
"""isObstFree: footprint into a blocked region or a wall, or within the trap margin."""
REJECT_OBSTACLE = -3
"""safeMotion: closer than the clearance to an obstacle at some time of the edge."""
REJECT_HORIZON = -4
"""The edge ends beyond the timeline (the tree's depth limit)."""

_WALL = 1.0e3  # [m] thickness of the boxes standing for the walls around the workspace
_CACHE_LIMIT = 20_000  # belief transitions kept across calls (cleared beyond)


class MotionChecker:
    """The edge test of Algorithm 2 for one robot (module docstring).

    Built once per robot. `begin` sets up one call of localTrajectory (root, obstacles);
    `edge` then tests edges of that call. Beliefs are interned: the tree stores small ints
    (`belief`), and the belief transitions (`RobotPlanner.advance` + ``V``) are cached across
    calls until the planner's blocked set changes.
    """

    def __init__(
        self,
        planner: RobotPlanner,
        robot: RobotParams,
        replan: ReplanParams,
        *,
        speed: float,
        turn_rate: float,
        substeps: int,
        max_depth: int,
    ) -> None:
        if substeps < 1 or max_depth < 1:
            raise ReplanInputError("substeps and max_depth must be >= 1")
        self.planner = planner
        self.robot = robot
        self.replan = replan
        ws = planner.ts.workspace
        self.workspace = ws
        self.x_org, self.y_org, xmax, ymax = ws.bounds
        self.cell = ws.cell
        self.rows, self.cols = ws.rows, ws.cols
        self.names = ws.regions
        self.blocked = frozenset(ws.index(r) for r in ws.blocked)
        self.tau = replan.tau_s
        self.substeps = substeps
        self.h = self.tau / substeps
        self.max_depth = max_depth
        self.speed = speed
        # The arc of the edge's constant body twist vs its chord (chord <= speed tau).
        self.sagitta = 0.5 * speed * self.tau * math.tan(0.25 * abs(turn_rate) * self.tau)
        # Plain floats: an edge is 11 instants against a few boxes and bodies, where NumPy's
        # per-call cost was three quarters of the test (36 us against 7 us an edge).
        self._s: list[float] = np.linspace(0.0, 1.0, substeps + 1).tolist()
        # Lipschitz margins (module docstring), the same for every edge so that a node that
        # met them at the end of one edge meets them at the start of the next.
        self._static_margin = 0.5 * speed * self.h + self.sagitta
        self._bodies: tuple[tuple[list[float], list[float], list[float], float], ...] = ()
        self._region_boxes = ws.boxes()
        x0, y0 = self.x_org, self.y_org
        walls = np.array(
            [
                (x0 - _WALL, y0 - _WALL, x0, ymax + _WALL),
                (xmax, y0 - _WALL, xmax + _WALL, ymax + _WALL),
                (x0 - _WALL, y0 - _WALL, xmax + _WALL, y0),
                (x0 - _WALL, ymax, xmax + _WALL, ymax + _WALL),
            ]
        )
        blocked = self._region_boxes[sorted(self.blocked)] if self.blocked else np.empty((0, 4))
        self._static_boxes = np.vstack((walls, blocked))
        self._static_req = np.full(self._static_boxes.shape[0], 0.5 * robot.footprint)
        self.beliefs: list[Belief] = []
        self._ids: dict[Belief, int] = {}
        self._steps: dict[tuple[int, int], int] = {}
        self._corners: dict[tuple[int, int, int], int] = {}
        self._revision = planner.revision
        # Per call (set by `begin`).
        self.root = (0.0, 0.0)
        self.timeline = ObstacleTimeline((), 0.0, self.h, max_depth * substeps, (0.0, 0.0), 0.0)
        self._near: np.ndarray = np.ones(0, dtype=bool)
        self._static_near: tuple[np.ndarray, np.ndarray] = (self._static_boxes, self._static_req)
        self._boxes: dict[tuple[int, int], tuple[tuple[float, ...], ...]] = {}
        self.entered: tuple[int, ...] = ()
        """Region indices entered by the last accepted edge, in order."""

    # -- beliefs -----------------------------------------------------------------------------

    def intern(self, belief: Belief) -> int:
        """The id of ``belief`` in `beliefs`."""
        bid = self._ids.get(belief)
        if bid is None:
            bid = len(self.beliefs)
            self.beliefs.append(belief)
            self._ids[belief] = bid
        return bid

    def live(self, belief: Belief) -> bool:
        """Non-empty with ``V_Tc(region, B) < inf`` (Algorithm 2 line 6's test)."""
        if not belief.states:
            return False
        return self.planner.potential(belief.region, belief.states, belief.load) < math.inf

    def _step(self, bid: int, idx: int) -> int:
        """Belief id after entering region ``idx`` (4-adjacent) from belief ``bid``, or -1
        when that leaves nothing live."""
        key = (bid, idx)
        out = self._steps.get(key)
        if out is None:
            out = -1 if idx in self.blocked else self._enter(bid, idx)
            self._steps[key] = out
        return out

    def _enter(self, bid: int, idx: int) -> int:
        """Belief id after the tracker sees region ``idx`` from belief ``bid`` (a diagonal
        entry is its union), or -1 when that is untrackable or leaves nothing live."""
        try:
            nxt = self.planner.advance(self.beliefs[bid], self.names[idx])
        except TrackingError:
            return -1
        return self.intern(nxt) if self.live(nxt) else -1

    def _corner(self, bid: int, prev: int, idx: int) -> int:
        """Belief id after passing diagonally from ``prev`` to ``idx`` through their shared
        corner: both side cells must be free and live on their own; the result is the
        tracker's diagonal belief (the union)."""
        key = (bid, prev, idx)
        out = self._corners.get(key)
        if out is None:
            pr, pc = divmod(prev, self.cols)
            r, c = divmod(idx, self.cols)
            sides = (pr * self.cols + c, r * self.cols + pc)
            through = all(
                (b := self._step(bid, via)) >= 0 and self._step(b, idx) >= 0 for via in sides
            )
            out = self._enter(bid, idx) if through else -1
            self._corners[key] = out
        return out

    # -- one call ----------------------------------------------------------------------------

    def begin(
        self,
        pose: tuple[float, float, float],
        belief: Belief,
        obstacles: Sequence[Obstacle],
        t: float,
        reach: float,
    ) -> int:
        """Set up one localTrajectory call from ``pose`` (world, m and rad) at clock time
        ``t`` [s] with ``belief`` (its region must be the pose's); ``reach`` [m] bounds how far
        from the root the tree can get. Returns the root's belief id."""
        x, y, theta = (float(v) for v in pose)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(theta)):
            raise ReplanInputError(f"pose must be finite, got {pose!r}")
        if not math.isfinite(t):
            raise ReplanInputError(f"time must be finite, got {t!r}")
        region = self.workspace.region_at(x, y)
        if region is None:
            raise ReplanInputError(f"pose ({x:.3f}, {y:.3f}) is outside the workspace")
        if region != belief.region:
            raise ReplanInputError(
                f"pose ({x:.3f}, {y:.3f}) is in {region} but the belief is at {belief.region}: "
                "track the region entry (Executive.observe) before re-planning"
            )
        if self.planner.revision != self._revision or len(self._steps) > _CACHE_LIMIT:
            self._steps.clear()
            self._corners.clear()
            self.beliefs.clear()
            self._ids.clear()
            self._revision = self.planner.revision
        self.root = (x, y)
        steps = self.max_depth * self.substeps
        self.timeline = ObstacleTimeline(obstacles, t, self.h, steps, (x, y), reach + 0.1)
        tl = self.timeline
        margin = (self.speed + tl.speeds) * (0.5 * self.h) + self.sagitta
        # Per body: centre x, y and keep-out radius at each timeline step, and its margin.
        columns = (tl.cx.T.tolist(), tl.cy.T.tolist(), tl.radius.T.tolist(), margin.tolist())
        self._bodies = tuple(zip(*columns, strict=True))
        b = self._region_boxes
        clear = max(0.5 * self.robot.footprint, self.replan.trap_margin) + 0.1
        dx = np.maximum(np.maximum(b[:, 0] - x, x - b[:, 2]), 0.0)
        dy = np.maximum(np.maximum(b[:, 1] - y, y - b[:, 3]), 0.0)
        self._near = np.hypot(dx, dy) <= reach + clear
        s = self._static_boxes
        dx = np.maximum(np.maximum(s[:, 0] - x, x - s[:, 2]), 0.0)
        dy = np.maximum(np.maximum(s[:, 1] - y, y - s[:, 3]), 0.0)
        near_static = np.hypot(dx, dy) <= reach + clear
        self._static_near = (s[near_static], self._static_req[near_static])
        self._boxes = {}
        return self.intern(belief)

    def _boxes_for(self, a: int, b: int) -> tuple[tuple[float, ...], ...]:
        """Keep-out boxes near the root for an edge from belief ``a`` to ``b``: the static
        ones (walls, blocked regions; ``footprint / 2``) and the trap regions of both beliefs
        (``trap_margin``), each as ``(xmin, ymin, xmax, ymax, clearance)`` [m]."""
        key = (a, b)
        out = self._boxes.get(key)
        if out is None:
            boxes, req = self._static_near
            margin = self.replan.trap_margin
            if margin > 0.0:
                traps = self.planner.trap_mask(self.beliefs[a])
                if b != a:
                    traps = traps | self.planner.trap_mask(self.beliefs[b])
                sel = traps & self._near
                if sel.any():
                    tb = self._region_boxes[sel]
                    boxes = np.vstack((boxes, tb))
                    req = np.concatenate((req, np.full(tb.shape[0], margin)))
            out = tuple(map(tuple, np.column_stack((boxes, req)).tolist()))
            self._boxes[key] = out
        return out

    def edge(self, x0: float, y0: float, x1: float, y1: float, depth: int, bid: int) -> int:
        """Test the edge from ``(x0, y0)`` (a node ``depth`` levels deep, belief ``bid``) to
        ``(x1, y1)`` [m]. Returns the end's belief id (>= 0; `entered` then holds the regions
        crossed), or a negative ``REJECT_*`` code."""
        if depth >= self.max_depth:
            return REJECT_HORIZON
        cell, xo, yo = self.cell, self.x_org, self.y_org
        r0 = math.floor((y0 - yo) / cell)
        c0 = math.floor((x0 - xo) / cell)
        r1 = math.floor((y1 - yo) / cell)
        c1 = math.floor((x1 - xo) / cell)
        new = bid
        entered: tuple[int, ...] = ()
        if r0 != r1 or c0 != c1:
            if not (0 <= r1 < self.rows and 0 <= c1 < self.cols):
                return REJECT_STATIC
            crossings = crossed_cells(x0, y0, x1, y1, xo, yo, cell)
            if not crossings or crossings[-1].row != r1 or crossings[-1].col != c1:
                return REJECT_REGION
            prev = r0 * self.cols + c0
            path = []
            for cr in crossings:
                if not (0 <= cr.row < self.rows and 0 <= cr.col < self.cols):
                    return REJECT_STATIC
                idx = cr.row * self.cols + cr.col
                new = self._corner(new, prev, idx) if cr.corner else self._step(new, idx)
                if new < 0:
                    return REJECT_REGION
                path.append(idx)
                prev = idx
            entered = tuple(path)

        ex, ey = x1 - x0, y1 - y0
        points = [(x0 + s * ex, y0 + s * ey) for s in self._s]
        hypot = math.hypot
        # isObstFree: footprint off blocked regions and walls, trap margin. Each constraint
        # f = distance - clearance must stay >= min(margin, f at the start) (escape rule);
        # `not f >= bound` also rejects a NaN distance.
        margin = self._static_margin
        for bx0, by0, bx1, by1, req in self._boxes_for(bid, new):
            bound = None
            for px, py in points:
                # distance to the box, its sides being ordered (xmin <= xmax)
                dx = bx0 - px if px < bx0 else (px - bx1 if px > bx1 else 0.0)
                dy = by0 - py if py < by0 else (py - by1 if py > by1 else 0.0)
                f = hypot(dx, dy) - req
                if bound is None:
                    bound = min(margin, f)
                if not f >= bound:
                    return REJECT_STATIC
        # safeMotion: every obstacle at the matching times.
        k = depth * self.substeps
        for cx, cy, radius, margin in self._bodies:
            bound = None
            for i, (px, py) in enumerate(points, k):
                f = hypot(px - cx[i], py - cy[i]) - radius[i]
                if bound is None:
                    bound = min(margin, f)
                if not f >= bound:
                    return REJECT_OBSTACLE
        self.entered = entered
        return new
