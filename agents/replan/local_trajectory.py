"""localTrajectory, thesis Algorithm 2 (chapter 5): a local tree from the current state that
leaves the sensing ball without ever making the robot's LTL task unsatisfiable.

Algorithm 2, line by line, as implemented by `LocalTrajectory.solve`:

1. The tree starts at ``xi(t_k) = (x, y, theta)`` (world frame, m and rad) with the robot's
   tracked belief ``B(xi(t_k))`` (`agents.planning.tracking.Belief`). It lives in
   preallocated arrays; node ``d`` levels deep is reached at ``t_k + d tau_s``.
2. At most ``N_max`` samples (`ReplanParams.n_max`).
3. ``generateSample(SA(t_k))``: a point uniform in the ball of radius ``R + eta`` around the
   current position (``R`` the sensing radius, `ReplanParams.eta` so the tree can get out of
   the ball of radius ``R``). With probability `ReplanParams.goal_bias` the sample is the
   caller's ``goal`` (the plan's next region centre), moved onto the sampling ball's
   boundary if beyond it; the thesis samples uniformly (``goal_bias = 0``). The heading is
   not sampled but chosen: every edge turns toward ``theta_ref`` (`ControlParams.theta_goal`,
   the heading the navigation MPC wants) as far as ``w_max tau_s`` allows; it does not
   matter for a disc-shaped omni base and keeps the robot aligned as the thesis does.
   ``nearest(S, xi_s)``: Euclidean on position, vectorised over the tree.
   ``P(xi_n, xi_s, tau_s)``, the state closest to the sample reachable from ``xi_n`` within
   ``tau_s``, in closed form: the position moves straight toward the sample by at most
   ``v tau_s`` and the heading by at most ``w_max tau_s``, with
   ``v = v_max sinc(w_max tau_s / 2)``. Why this is inside the reachable set for every
   heading: a constant world velocity ``v_w`` with ``|v_w| <= v`` and a constant turn rate
   ``w`` are realised exactly at the edge's end by the constant body twist
   ``world_to_body_command(theta_n, v_w, w, tau_s)`` (`agents.control.kinematics`, the exact
   inverse of the arc step), whose speed is ``|v_w| / sinc(w tau_s / 2) <= v_max``: inside
   the disc of radius ``v_max``, which is inside the body box ``|vx|, |vy| <= v_max`` at
   every heading. Tracked tick by tick instead (``dt < tau_s``), the straight segment needs
   ``|v_w| / sinc(w dt / 2) <= v_max``, weaker. The norm of line 3 is separable in position
   and heading on this inner set, so clipping each is the minimiser there. The edge's input
   is kept (world velocity and the body twist).
4-6. The edge is tested by `agents.replan.motion_check.MotionChecker`: the Büchi states for
   every region it crosses, in order, ``B != {}`` and ``V < inf`` (line 6, with the exact
   ``delta``, see there), ``isObstFree`` (footprint off blocked regions and walls, a margin
   to trap regions) and ``safeMotion`` (``safe_distance`` to every obstacle at matching
   times). Only a kept edge adds a node.
8-10. The first *kept* node outside the ball of radius ``R`` ends the search (the thesis
   writes the test after the ``if``, which would also stop at a rejected ``xi_r``: a slip).
12. Returned: the path from the root to that node (`LocalPath`: node times, poses, inputs,
   beliefs, the regions entered along each edge) and its end belief, from which the caller
   re-plans (`RobotPlanner.plan(result.end_belief)`).

After a path is found it is straightened (`ReplanParams.shortcut`): a stretch between path
nodes ``i < j`` is replaced by the straight line with the same node times (so the timing
against timed obstacles is unchanged and every new edge is shorter, hence feasible), only
when every new edge passes the same test and the belief at ``j`` is unchanged; the path is
then cut at its first node outside the ball.

No path within ``N_max`` samples: `ReplanStatus.EXHAUSTED` with the best partial path (the
kept node farthest from the root; every edge of it passed the test), never a path that
leaves the live product states. The caller stops, waits `ReplanParams.retry_interval` and
retries (issue 6). A root whose own belief is not live: `ReplanStatus.NOT_LIVE`.

Randomness comes from the ``rng`` passed in (`numpy.random.Generator`); the same seed and
inputs give the same result. Everything here is pure and allocation-light: tree in
preallocated arrays, nearest vectorised, edge tests vectorised over their check instants.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from agents.control.kinematics import BodyTwist, arc_gain, world_to_body_command, wrap_angle
from agents.planning.planner import RobotPlanner
from agents.planning.tracking import Belief
from agents.replan.errors import ReplanInputError
from agents.replan.motion_check import (
    REJECT_HORIZON,
    REJECT_OBSTACLE,
    REJECT_REGION,
    REJECT_STATIC,
    MotionChecker,
)
from agents.replan.obstacles import Obstacle
from protocol.messages import MAX_TRAJECTORY
from protocol.scenario import ReplanParams, RobotParams, Scenario

__all__ = [
    "CHECK_STEP",
    "LocalPath",
    "LocalTrajectory",
    "LocalTrajectoryResult",
    "Rejections",
    "ReplanStatus",
]

CHECK_STEP = 0.05  # [s] largest spacing of the instants at which an edge is checked
MIN_STEP = 1e-3  # [m] a steered edge shorter than this is dropped (the sample is at a node)
DEPTH_FACTOR = 3.0  # the tree's depth limit in straight-line exits of the sampling ball


class ReplanStatus(enum.Enum):
    """How a localTrajectory call ended."""

    FOUND = "found"
    """A kept node left the ball of radius R; ``path`` ends there."""
    EXHAUSTED = "exhausted"
    """``N_max`` samples without leaving the ball; ``path`` is the best partial one."""
    NOT_LIVE = "not_live"
    """The root's own belief is empty or has ``V = inf``: no local path can keep the task."""


@dataclass(frozen=True, slots=True)
class Rejections:
    """Why samples added no node (counts)."""

    region: int = 0
    """line 6: a crossed region leaves no live Büchi state"""
    static: int = 0
    """isObstFree: blocked region, wall or trap margin"""
    obstacle: int = 0
    """safeMotion"""
    horizon: int = 0
    """beyond the depth limit"""
    short: int = 0
    """the sample was at its nearest node"""


@dataclass(frozen=True, eq=False)
class LocalPath:
    """A local path: ``n`` nodes, node 0 the root at clock time ``t0`` [s].

    ``times`` ``(n,)`` [s] after ``t0`` (``k tau_s``); ``states`` ``(n, 3)`` world poses
    ``(x [m], y [m], theta [rad])``; ``inputs`` ``(n - 1, 3)`` world velocity of each edge
    ``(vx [m/s], vy [m/s], w [rad/s])`` (a straight segment at constant speed);
    ``body_inputs`` ``(n - 1, 3)`` the constant body twist ``(vx, vy, w)`` that, held for the
    edge's ``tau_s`` from its start pose, lands exactly on its end pose (thesis
    ``xi_n --u--> xi_r``; the arc in between bulges at most a few mm off the segment);
    ``beliefs`` the tracked belief at each node; ``entered`` per edge, the regions its
    segment enters, in order (a grid-corner pass lists the diagonal region, as the tracker
    sees it).
    """

    t0: float
    times: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    body_inputs: np.ndarray
    beliefs: tuple[Belief, ...]
    entered: tuple[tuple[str, ...], ...]

    @property
    def size(self) -> int:
        """Number of nodes (1: the root alone)."""
        return int(self.times.shape[0])

    @property
    def duration(self) -> float:
        """[s] from the root to the end node."""
        return float(self.times[-1])

    @property
    def end_pose(self) -> tuple[float, float, float]:
        """The end node's ``(x, y, theta)`` [m, m, rad]."""
        x, y, th = self.states[-1]
        return (float(x), float(y), float(th))

    @property
    def end_belief(self) -> Belief:
        """The end node's region and Büchi states: re-plan from here."""
        return self.beliefs[-1]

    @property
    def regions(self) -> tuple[str, ...]:
        """The region trace: the root's region, then every region entered, in order."""
        out = [self.beliefs[0].region]
        for e in self.entered:
            out.extend(e)
        return tuple(out)

    def _edge_at(self, t: float) -> tuple[int, float]:
        s = t - self.t0
        if s <= 0.0 or self.size == 1:
            return (0, 0.0)
        k = int(np.searchsorted(self.times, s, side="right")) - 1
        if k >= self.size - 1:
            return (self.size - 1, 0.0)
        return (k, s - float(self.times[k]))

    def pose_at(self, t: float) -> tuple[float, float, float]:
        """Pose at clock time ``t`` [s] along the segments; the root before ``t0``, the end
        node after the end."""
        k, ds = self._edge_at(t)
        x, y, th = self.states[k]
        if k >= self.size - 1 or ds == 0.0:
            return (float(x), float(y), float(th))
        vx, vy, w = self.inputs[k]
        return (float(x + vx * ds), float(y + vy * ds), float(th + w * ds))

    def command(self, t: float, theta: float, dt: float) -> BodyTwist:
        """Feed-forward body twist to hold for ``dt`` [s] from clock time ``t`` at the
        measured heading ``theta`` [rad]: the current edge's world velocity (the first edge's
        before ``t0``) through the exact inverse arc step (`world_to_body_command`); zero
        after the end. A tracker (PID, the local MPC) adds the feedback."""
        k, _ = self._edge_at(t)
        if k >= self.size - 1:
            return BodyTwist(0.0, 0.0, 0.0)
        vx, vy, w = (float(v) for v in self.inputs[k])
        return world_to_body_command(theta, vx, vy, w, dt)

    def waypoint(self, t: float, lookahead: float) -> tuple[float, float, float]:
        """Point of the path ``lookahead`` [s] after clock time ``t`` (held at the end): the
        local MPC's waypoint (its ``waypoint`` argument) in communication-free mode."""
        return self.pose_at(t + lookahead)

    def trajectory(self, dt: float = 0.1) -> tuple[tuple[float, float, float], ...]:
        """The committed trajectory ``((t [s], x [m], y [m]), ...)`` in clock time, every
        ``dt`` [s] from ``t0`` and at the end node (at most `MAX_TRAJECTORY` points): what
        `RobotState.trajectory` broadcasts, and what a lower-priority neighbour turns into a
        `TimedTrajectory` obstacle (held at its last point after it ends)."""
        if not dt > 0.0:
            raise ReplanInputError(f"dt must be positive, got {dt}")
        n = min(math.floor(self.duration / dt + 1e-9) + 1, MAX_TRAJECTORY - 1)
        ts = [self.t0 + i * dt for i in range(n)]
        if ts[-1] < self.t0 + self.duration - 1e-9:
            ts.append(self.t0 + self.duration)
        out = []
        for t in ts:
            x, y, _ = self.pose_at(t)
            out.append((t, x, y))
        return tuple(out)


@dataclass(frozen=True, eq=False)
class LocalTrajectoryResult:
    """One localTrajectory call: ``status``; ``path`` (found, or the best partial; the root
    alone at worst, never None); ``samples`` used; ``nodes`` in the tree; ``rejections``."""

    status: ReplanStatus
    path: LocalPath
    samples: int
    nodes: int
    rejections: Rejections

    @property
    def ok(self) -> bool:
        """A path out of the sensing ball was found."""
        return self.status is ReplanStatus.FOUND

    @property
    def end_belief(self) -> Belief:
        """The belief at the path's end node (re-plan from it)."""
        return self.path.end_belief


class LocalTrajectory:
    """Algorithm 2 for one robot (module docstring). Built once; `solve` per conflict.

    ``v_max``/``w_max`` [m/s, rad/s]: the input bounds the path is planned for (default the
    robot's; the local MPC's `LocalMpcParams.v_max`/``w_max`` when the local MPC tracks it, so
    the node times are ones it can keep). ``theta_ref`` [rad]: the heading edges turn toward.
    """

    def __init__(
        self,
        planner: RobotPlanner,
        robot: RobotParams,
        replan: ReplanParams,
        *,
        v_max: float | None = None,
        w_max: float | None = None,
        theta_ref: float = 0.0,
    ) -> None:
        v = robot.v_max if v_max is None else float(v_max)
        w = robot.w_max if w_max is None else float(w_max)
        if not (v > 0.0 and w >= 0.0 and math.isfinite(v) and math.isfinite(w)):
            raise ReplanInputError(f"v_max must be > 0 and w_max >= 0, got {v}, {w}")
        if not math.isfinite(theta_ref):
            raise ReplanInputError(f"theta_ref must be finite, got {theta_ref}")
        self.planner = planner
        self.robot = robot
        self.params = replan
        self.tau = replan.tau_s
        self.turn = w * self.tau
        """[rad] largest heading change of one edge."""
        self.step = v * arc_gain(w, self.tau) * self.tau
        """[m] largest position change of one edge."""
        self.radius = robot.sensing_radius
        self.sample_radius = robot.sensing_radius + replan.eta
        self.theta_ref = float(theta_ref)
        substeps = max(1, math.ceil(self.tau / CHECK_STEP - 1e-9))
        self.max_depth = max(2, math.ceil(DEPTH_FACTOR * self.sample_radius / self.step))
        """Deepest tree level: ``DEPTH_FACTOR`` straight exits of the sampling ball."""
        self.reach = self.radius + max(replan.eta, self.step)
        """[m] no node (or shortcut point) is farther from the root than this."""
        self.checker = MotionChecker(
            planner,
            robot,
            replan,
            speed=self.step / self.tau,
            turn_rate=w,
            substeps=substeps,
            max_depth=self.max_depth,
        )
        n = replan.n_max + 1
        self._x = np.empty(n)
        self._y = np.empty(n)

    @classmethod
    def from_scenario(
        cls,
        scenario: Scenario,
        robot_id: str,
        planner: RobotPlanner,
        *,
        tracker: str = "navigation",
    ) -> LocalTrajectory:
        """With the robot's parameters and the scenario's ``replan`` section. ``tracker``:
        ``"navigation"`` plans at the robot's input bounds (priority mode),
        ``"local_mpc"`` at the local MPC's (communication-free mode, thesis 6.3: 0.25)."""
        params = scenario.robot(robot_id).params
        if tracker == "navigation":
            v, w = params.v_max, params.w_max
        elif tracker == "local_mpc":
            v, w = scenario.local_mpc.v_max, scenario.local_mpc.w_max
        else:
            raise ReplanInputError(f"tracker must be 'navigation' or 'local_mpc', got {tracker!r}")
        return cls(
            planner,
            params,
            scenario.replan,
            v_max=v,
            w_max=w,
            theta_ref=scenario.control.theta_goal,
        )

    # -- Algorithm 2 -------------------------------------------------------------------------

    def solve(
        self,
        pose: Sequence[float],
        belief: Belief,
        obstacles: Sequence[Obstacle] = (),
        *,
        rng: np.random.Generator,
        t: float = 0.0,
        goal: tuple[float, float] | None = None,
        exits: int = 1,
    ) -> LocalTrajectoryResult:
        """A local path from ``pose = (x, y, theta)`` (world, m and rad) at clock time ``t``
        [s] with the tracked ``belief`` (its region must be the pose's), among ``obstacles``
        (`MovingDisc`, `TimedTrajectory`; world frame, clock times), toward ``goal``
        ``(x, y)`` [m] when goal-biased. ``exits``: the tree grows on until that many nodes
        have left the ball (or the samples run out) and the path to the one nearest ``goal``
        is taken (1: the first, as Algorithm 2). Raises `ReplanInputError` for unusable
        inputs."""
        try:
            x0, y0, th0 = (float(v) for v in pose)
        except (TypeError, ValueError):
            raise ReplanInputError(f"pose must be (x, y, theta), got {pose!r}") from None
        chk = self.checker
        root = chk.begin((x0, y0, th0), belief, obstacles, t, self.reach)
        xs, ys = self._x, self._y
        xs[0], ys[0] = x0, y0
        th = [th0]
        parent = [-1]
        depth = [0]
        bids = [root]
        entered: list[tuple[int, ...]] = [()]
        if not chk.live(belief):
            path = self._path(t, [0], xs, ys, th, bids, entered)
            return LocalTrajectoryResult(ReplanStatus.NOT_LIVE, path, 0, 1, Rejections())

        params = self.params
        n_max = params.n_max
        u = rng.random((n_max, 3))
        rad = self.sample_radius * np.sqrt(u[:, 0])
        ang = 2.0 * math.pi * u[:, 1]
        sx = x0 + rad * np.cos(ang)
        sy = y0 + rad * np.sin(ang)
        if goal is not None and params.goal_bias > 0.0:
            gx, gy = float(goal[0]), float(goal[1])
            if not (math.isfinite(gx) and math.isfinite(gy)):
                raise ReplanInputError(f"goal must be finite, got {goal!r}")
            d = math.hypot(gx - x0, gy - y0)
            if d > self.sample_radius:
                gx = x0 + (gx - x0) * self.sample_radius / d
                gy = y0 + (gy - y0) * self.sample_radius / d
            biased = u[:, 2] < params.goal_bias
            sx[biased] = gx
            sy[biased] = gy
        sxl, syl = sx.tolist(), sy.tolist()
        # nearest(S, xi_s) for every sample at once, kept up to date as nodes are added
        # (exits are leaves: never the nearest): squared distance and index of each
        # sample's nearest node so far. The first of equally near nodes wins, as argmin's.
        near_d2 = (sx - x0) ** 2 + (sy - y0) ** 2
        near_i = np.zeros(n_max, dtype=np.intp)

        r2 = self.radius * self.radius
        step, turn, tref = self.step, self.turn, self.theta_ref
        rejects = [0, 0, 0, 0, 0]  # region, static, obstacle, horizon, short
        n = 1
        best, best_d2 = 0, 0.0
        end = -1
        out: list[int] = []
        samples = 0
        for k in range(n_max):
            samples = k + 1
            qx, qy = sxl[k], syl[k]
            i = int(near_i[k])  # nearest(S, xi_s)
            xn, yn = float(xs[i]), float(ys[i])
            # P(xi_n, xi_s, tau_s)
            ex, ey = qx - xn, qy - yn
            dist = math.hypot(ex, ey)
            if dist < MIN_STEP:
                rejects[4] += 1
                continue
            if dist > step:
                ex *= step / dist
                ey *= step / dist
            xr, yr = xn + ex, yn + ey
            thn = th[i]
            dth = float(wrap_angle(tref - thn))
            dth = min(max(dth, -turn), turn)
            # Lines 4-6
            b = chk.edge(xn, yn, xr, yr, depth[i], bids[i])
            if b < 0:
                rejects[_REJECT_SLOT[b]] += 1
                continue
            xs[n], ys[n] = xr, yr
            th.append(thn + dth)
            parent.append(i)
            depth.append(depth[i] + 1)
            bids.append(b)
            entered.append(chk.entered)
            n += 1
            dr2 = (xr - x0) ** 2 + (yr - y0) ** 2
            if dr2 > r2:  # lines 8-10: out of the ball of radius R
                out.append(n - 1)
                if len(out) >= exits:
                    break
                continue  # an exit is a leaf: the tree grows on from the others
            later = slice(k + 1, n_max)
            d2 = (sx[later] - xr) ** 2 + (sy[later] - yr) ** 2
            closer = d2 < near_d2[later]
            near_d2[later][closer] = d2[closer]
            near_i[later][closer] = n - 1
            if dr2 > best_d2:
                best, best_d2 = n - 1, dr2
        if out:
            if goal is not None and len(out) > 1:
                gx, gy = float(goal[0]), float(goal[1])
                end = min(out, key=lambda j: (float(xs[j]) - gx) ** 2 + (float(ys[j]) - gy) ** 2)
            else:
                end = out[0]

        rej = Rejections(*rejects)
        if end < 0:
            chain = self._chain(parent, best)
            path = self._path(t, chain, xs, ys, th, bids, entered)
            return LocalTrajectoryResult(ReplanStatus.EXHAUSTED, path, samples, n, rej)
        chain = self._chain(parent, end)
        px = [float(xs[j]) for j in chain]
        py = [float(ys[j]) for j in chain]
        pth = [th[j] for j in chain]
        pb = [bids[j] for j in chain]
        pe = [entered[j] for j in chain]
        if params.shortcut:
            px, py, pth, pb, pe = self._shortcut(px, py, pth, pb, pe)
        path = self._build(t, px, py, pth, pb, pe)
        return LocalTrajectoryResult(ReplanStatus.FOUND, path, samples, n, rej)

    def connect(
        self,
        pose: Sequence[float],
        belief: Belief,
        target: tuple[float, float],
        obstacles: Sequence[Obstacle] = (),
        *,
        t: float = 0.0,
    ) -> LocalTrajectoryResult:
        """The straight motion from ``pose`` to ``target`` ``(x, y)`` [m] at the planning
        speed, as edges of ``tau_s``, each passing the same test as a tree edge (heading
        turned toward ``theta_ref``). ``FOUND`` with the path when every edge passes (whether
        or not it leaves the ball; the root alone for a target within `MIN_STEP`); otherwise
        ``EXHAUSTED`` with the part that passed. Raises `ReplanInputError` for a target
        beyond the depth limit (`max_depth` edges)."""
        try:
            x0, y0, th0 = (float(v) for v in pose)
            gx, gy = (float(v) for v in target)
        except (TypeError, ValueError):
            raise ReplanInputError(
                f"pose and target must be numbers: {pose!r}, {target!r}"
            ) from None
        chk = self.checker
        root = chk.begin((x0, y0, th0), belief, obstacles, t, self.reach)
        if not (math.isfinite(gx) and math.isfinite(gy)):
            raise ReplanInputError(f"target must be finite, got {target!r}")
        px, py, pth, pb, pe = [x0], [y0], [th0], [root], [()]
        if not chk.live(belief):
            path = self._build(t, px, py, pth, pb, pe)
            return LocalTrajectoryResult(ReplanStatus.NOT_LIVE, path, 0, 1, Rejections())
        d = math.hypot(gx - x0, gy - y0)
        if d < MIN_STEP:
            path = self._build(t, px, py, pth, pb, pe)
            return LocalTrajectoryResult(ReplanStatus.FOUND, path, 0, 1, Rejections())
        m = math.ceil(d / self.step - 1e-9)
        if m > self.max_depth:
            raise ReplanInputError(
                f"target {d:.2f} m away is beyond the depth limit ({self.max_depth} edges)"
            )
        rejects = [0, 0, 0, 0, 0]
        status = ReplanStatus.FOUND
        for k in range(1, m + 1):
            xr = x0 + (gx - x0) * k / m
            yr = y0 + (gy - y0) * k / m
            b = chk.edge(px[-1], py[-1], xr, yr, k - 1, pb[-1])
            if b < 0:
                rejects[_REJECT_SLOT[b]] += 1
                status = ReplanStatus.EXHAUSTED
                break
            dth = float(wrap_angle(self.theta_ref - pth[-1]))
            px.append(xr)
            py.append(yr)
            pth.append(pth[-1] + min(max(dth, -self.turn), self.turn))
            pb.append(b)
            pe.append(chk.entered)
        path = self._build(t, px, py, pth, pb, pe)
        return LocalTrajectoryResult(status, path, len(px) - 1, len(px), Rejections(*rejects))

    # -- the path ----------------------------------------------------------------------------

    @staticmethod
    def _chain(parent: list[int], node: int) -> list[int]:
        chain = []
        while node >= 0:
            chain.append(node)
            node = parent[node]
        chain.reverse()
        return chain

    def _path(
        self,
        t0: float,
        chain: list[int],
        xs: np.ndarray,
        ys: np.ndarray,
        th: list[float],
        bids: list[int],
        entered: list[tuple[int, ...]],
    ) -> LocalPath:
        return self._build(
            t0,
            [float(xs[j]) for j in chain],
            [float(ys[j]) for j in chain],
            [th[j] for j in chain],
            [bids[j] for j in chain],
            [entered[j] for j in chain],
        )

    def _shortcut(
        self,
        px: list[float],
        py: list[float],
        pth: list[float],
        pb: list[int],
        pe: list[tuple[int, ...]],
    ) -> tuple[list[float], list[float], list[float], list[int], list[tuple[int, ...]]]:
        """Straighten the path greedily (module docstring), then cut it at its first node
        outside the ball of radius R. Node ``k`` stays at time ``k tau_s``."""
        chk = self.checker
        n = len(px)
        i = 0
        while i < n - 2:
            nxt = i + 1
            for j in range(n - 1, i + 1, -1):
                m = j - i
                xs_, ys_, ths_, bs_, es_ = [], [], [], [], []
                b = pb[i]
                xa, ya = px[i], py[i]
                ok = True
                for k in range(1, m + 1):
                    if k == m:
                        xb, yb = px[j], py[j]
                    else:
                        xb = px[i] + (px[j] - px[i]) * k / m
                        yb = py[i] + (py[j] - py[i]) * k / m
                    b = chk.edge(xa, ya, xb, yb, i + k - 1, b)
                    if b < 0:
                        ok = False
                        break
                    xs_.append(xb)
                    ys_.append(yb)
                    ths_.append(pth[i] + (pth[j] - pth[i]) * k / m)
                    bs_.append(b)
                    es_.append(chk.entered)
                    xa, ya = xb, yb
                if ok and b == pb[j]:
                    ths_[-1] = pth[j]
                    px[i + 1 : j + 1] = xs_
                    py[i + 1 : j + 1] = ys_
                    pth[i + 1 : j + 1] = ths_
                    pb[i + 1 : j + 1] = bs_
                    pe[i + 1 : j + 1] = es_
                    nxt = j
                    break
            i = nxt
        x0, y0 = px[0], py[0]
        r2 = self.radius * self.radius
        for k in range(1, n):
            if (px[k] - x0) ** 2 + (py[k] - y0) ** 2 > r2:
                n = k + 1
                break
        return px[:n], py[:n], pth[:n], pb[:n], pe[:n]

    def _build(
        self,
        t0: float,
        px: list[float],
        py: list[float],
        pth: list[float],
        pb: list[int],
        pe: list[tuple[int, ...]],
    ) -> LocalPath:
        n = len(px)
        tau = self.tau
        states = np.column_stack((px, py, pth)) if n else np.empty((0, 3))
        times = tau * np.arange(n, dtype=float)
        inputs = np.diff(states, axis=0) / tau
        body = np.empty_like(inputs)
        for k in range(n - 1):
            body[k] = world_to_body_command(
                pth[k], float(inputs[k, 0]), float(inputs[k, 1]), float(inputs[k, 2]), tau
            )
        for a in (states, times, inputs, body):
            a.setflags(write=False)
        names = self.checker.names
        beliefs = tuple(self.checker.beliefs[b] for b in pb)
        entered = tuple(tuple(names[r] for r in e) for e in pe[1:])
        return LocalPath(float(t0), times, states, inputs, body, beliefs, entered)


_REJECT_SLOT = {REJECT_REGION: 0, REJECT_STATIC: 1, REJECT_OBSTACLE: 2, REJECT_HORIZON: 3}
