"""Region-constrained navigation MPC (thesis 4.3.3, Eq. 4.4) as a warm-started OSQP QP.

For an action ``goto_<goal>`` taken in region ``start`` the controller solves, every tick,

    min  sum_{k=0}^{N-1} [ e_k' Q e_k + u_k' R u_k ] + e_N' Q_N e_N,   e_k = x_k - x_des
    s.t. x_{k+1} = x_k + dt u_k                           (world-velocity model, exact)
         (x_k, y_k) in X_k            k = 1..N            (start+goal box, footprint/2 in)
         (u_k,x, u_k,y) in P,  |u_k,w| <= w_max           (inner polygon of the body box)
         (x_N, y_N) in X_f                                (terminal set, appendix B)

State ``x = (x, y, theta)`` [m, m, rad] in the world frame; input ``u = (vx, vy, w)`` with
``(vx, vy)`` the *world-frame* velocity [m/s] and ``w`` [rad/s]. ``x_des`` is the goal
region's centre with heading ``theta_goal``; the heading error is wrapped so the robot turns
the short way.

Why a world-velocity input. Eq. 4.2 is nonlinear in theta only through the rotation of the
input. Taking the world velocity as the decision variable makes the position dynamics three
integrators, and sending ``u_0`` as `world_to_body_command` (the exact inverse of the arc the
robot drives in one period) makes the prediction exact at every sample instant, so the QP is
Eq. 4.4 without approximation in the dynamics.

Input bounds, honestly. The body box ``|vx|, |vy| <= v_max`` turns with the heading, which
is itself a decision over the horizon. The QP uses `InputPolygon`: a regular polygon
(16 sides by default, ``cos(pi/16) = 98 %`` of the disc) inscribed in the disc of radius
``v_max sinc(w_max dt / 2)``, which lies in the body square for every heading. This gives up
the square's corners (speeds up to ``sqrt(2) v_max``); in exchange every predicted input is
admissible whatever the heading. The command sent is then mapped to the body frame with the
current heading and saturated as a last guard (a no-op by construction; tests check it).

State box. ``X`` is the bounding box of the start and goal regions shrunk by
``footprint / 2`` (so the base never enters a third region, thesis 4.3.1), shrunk further by
the sagitta of one step's arc (`chord_sagitta`, ~0.15 mm at the defaults): the constraint
holds at sample instants and the arc between two of them bulges at most that much beyond
its chord. Start and goal must be equal or share an edge (`TaskGeometryError` otherwise; the
bounding box of two diagonal neighbours contains two third regions).

Outside the box (a human drove the robot, mocap noise). The QP is not allowed to fail: the
box rows become a funnel, ``X_k`` = the box widened, on each violated side only, to
``x_0 + k dt a`` with re-entry speed ``a = apothem / (2 sqrt 2)`` per axis (a square of
half-side ``a`` lies in ``P``), so the robot is steered back at a bounded speed and the QP
stays feasible by construction. The guard that turns ``u_0`` into the command clips each
world-velocity component so the robot ends the period inside the box, or, on a side it is
already beyond, no further out. So a robot in the box is never commanded out of it.

Terminal set and persistent feasibility (appendix B). For integrators every point is an
equilibrium (``u = 0``), so any box is control invariant. Two terminal sets are used:

* near phase, ``X_f = T``: a box of half-side ``terminal_margin`` around the goal centre,
  clipped to the footprint-shrunk goal region. Engaged when the robot is in the box and
  ``dist(p_0, T) <= N dt apothem`` (then the straight path at constant speed reaches ``T``
  inside ``P`` and, by convexity, inside the box: the QP is feasible). Once engaged it stays
  engaged: the previous plan's tail reaches ``T`` from ``p_1`` in ``N - 1`` steps, so
  ``dist(p_1, T) <= (N - 1) dt radius <= N dt apothem`` as long as
  ``(N - 1) / N <= cos(pi / sides)`` (the constructor picks ``sides`` to ensure it). With
  ``T`` control invariant, Theorem 2 of appendix B gives persistent feasibility; with the
  terminal weight below, appendix A's argument gives a decreasing cost (stability).
* far phase (``T`` not reachable within the horizon, e.g. at the start of a move, 1 m from
  the goal with N dt v_max ~ 0.5 m), ``X_f = X_N``, the state box: control invariant, so
  the problem is persistently feasible too, and the robot moves toward the goal until ``T``
  becomes reachable.

Weights (`protocol.scenario.ControlParams`; defaults): ``Q = diag(10, 10, 1)``,
``R = diag(1, 1, 0.5)``, ``Q_N = diag(50, 50, 50)``. Q/R = 10 gives an LQ gain of about
2.7 1/s (time constant ~0.4 s), so the robot drives at the speed bound when far and settles
within a few centimetres in about a second. ``Q_N`` makes ``V_f = e' Q_N e`` a control
Lyapunov function on ``T``: for the local law ``u = -k e`` (admissible on ``T`` for
``k <= apothem / (sqrt 2 * terminal_margin)``, which keeps ``T`` invariant for ``k dt <= 1``)
the decrease ``V_f(e+) - V_f(e) <= -(e'Qe + u'Ru)`` holds iff
``q_N >= (q + k^2 r) / (1 - (1 - k dt)^2)``: ~42 for position (k = 1.6 1/s) and ~45 for the
heading (k = w_max / pi over all headings), hence 50. The linear part of ``R`` is applied to
the world velocity, which equals Eq. 4.4's body-frame cost exactly because
``|v_world| = |v_body|``; it needs ``r[0] == r[1]`` (otherwise their mean is used).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from agents.control.errors import NoTaskError, TaskGeometryError
from agents.control.kinematics import (
    BodyTwist,
    InputPolygon,
    OmniKinematics,
    chord_sagitta,
    finite3,
    world_to_body_command,
    wrap_angle,
)
from protocol.scenario import ControlParams, RobotParams, Scenario, ScenarioError
from protocol.workspace import Box, Workspace

__all__ = [
    "MpcResult",
    "NavigationMpc",
    "SolveStatus",
    "check_drivable",
    "shares_edge",
]

_SOLVED = (osqp.SolverStatus.OSQP_SOLVED,)
_USABLE = (
    osqp.SolverStatus.OSQP_SOLVED_INACCURATE,
    osqp.SolverStatus.OSQP_MAX_ITER_REACHED,
    osqp.SolverStatus.OSQP_TIME_LIMIT_REACHED,
)


def check_drivable(scenario: Scenario) -> None:
    """`ScenarioError` (naming ``planning.diagonal``) unless the navigation MPC can drive
    every plan of ``scenario``: it drives a step only between regions that share an edge
    (the state box, module docstring, thesis 4.3.1), and an 8-connected plan's diagonal
    steps do not. A robot given one stood where it was, its fault repeated every tick;
    `ltl-fleet plan` still plans such a scenario."""
    if scenario.planning.diagonal:
        raise ScenarioError(
            scenario.source,
            "planning.diagonal",
            "expected false to run robots: the navigation MPC drives between regions that "
            "share an edge (thesis 4.3.1), not diagonally; `ltl-fleet plan` plans "
            "8-connected moves",
        )


class SolveStatus(enum.Enum):
    """How a controller's command was obtained. Every status comes with a safe command."""

    OPTIMAL = "optimal"
    """The solver converged to its tolerances."""
    INACCURATE = "inaccurate"
    """The solver stopped early (iteration limit); its last iterate was used, through the
    guard."""
    FALLBACK = "fallback"
    """The solver failed; the previous plan, shifted by one step, was used, through the
    guard (or a stop if there was none)."""


@dataclass(frozen=True, eq=False)
class MpcResult:
    """One solve. ``command`` is the body-frame twist to send (m/s, rad/s); ``states`` are
    the predicted world poses ``(N + 1, 3)`` (x [m], y [m], theta [rad]) at ``times``
    ``(N + 1,)`` [s] (row 0 is the current state at the ``t`` passed to ``solve``);
    ``inputs`` the planned world-frame inputs ``(N, 3)`` (vx, vy [m/s], w [rad/s]);
    ``cost`` the objective value of the plan (Eq. 4.4 / 5.1, including constant terms);
    ``terminal`` is ``"goal"`` when the terminal set around the goal was imposed and
    ``"box"`` when it was the state box (far phase) or none applies."""

    command: BodyTwist
    status: SolveStatus
    cost: float
    times: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    terminal: str
    iterations: int

    @property
    def ok(self) -> bool:
        """Whether the command came from a converged solve."""
        return self.status is SolveStatus.OPTIMAL

    def trajectory(self) -> tuple[tuple[float, float, float], ...]:
        """The predicted horizon as timed points ``(t [s], x [m], y [m])`` for
        `protocol.messages.RobotState.trajectory` (neighbours' committed trajectory)."""
        return tuple(
            (float(t), float(p[0]), float(p[1]))
            for t, p in zip(self.times, self.states, strict=True)
        )


def shares_edge(a: Box, b: Box, tol: float = 1e-9) -> bool:
    """Whether two axis-aligned boxes ``(xmin, ymin, xmax, ymax)`` [m] are equal or are
    side by side with a whole common edge (two grid regions that are 4-neighbours)."""
    same_x = abs(a[0] - b[0]) <= tol and abs(a[2] - b[2]) <= tol
    same_y = abs(a[1] - b[1]) <= tol and abs(a[3] - b[3]) <= tol
    if same_x and same_y:
        return True
    if same_x:
        return abs(a[3] - b[1]) <= tol or abs(b[3] - a[1]) <= tol
    if same_y:
        return abs(a[2] - b[0]) <= tol or abs(b[2] - a[0]) <= tol
    return False


def _polygon_sides(horizon: int, sides: int) -> int:
    """Smallest multiple of 4 >= ``sides`` with ``cos(pi / n) >= (N - 1) / N``, the condition
    under which the near-phase terminal set stays engaged (module docstring)."""
    n = sides
    while math.cos(math.pi / n) < (horizon - 1) / horizon:
        n += 4
    return n


class NavigationMpc:
    """Eq. 4.4 for one robot (module docstring). Build once; `set_task` (or `set_boxes`)
    for every ``goto`` action, which changes only vectors of the QP; `solve` every tick.

    ``robot`` gives the input bounds and the footprint, ``control`` the rate, horizon,
    weights and terminal set. ``polygon_sides`` is the side count of the inner polygon of
    the input box (raised if the horizon needs more, see `_polygon_sides`); ``eps`` the
    OSQP tolerance (absolute and relative).
    """

    def __init__(
        self,
        robot: RobotParams,
        control: ControlParams,
        *,
        polygon_sides: int = 16,
        eps: float = 1e-4,
        max_iter: int = 4000,
    ) -> None:
        self.robot = robot
        self.control = control
        self._eps = float(eps)
        self._max_iter = int(max_iter)
        self.kin = OmniKinematics(robot.v_max, robot.w_max)
        self.dt = 1.0 / control.rate
        self.horizon = control.horizon
        n = self.horizon
        self.polygon = InputPolygon.for_robot(self.kin, self.dt, _polygon_sides(n, polygon_sides))
        self.margin = chord_sagitta(self.kin.v_max, self.kin.w_max, self.dt) + 1e-6
        """[m] extra shrink of the box: the arc's bulge beyond its chord in one step."""
        self.reentry_speed = self.polygon.apothem / (2.0 * math.sqrt(2.0))
        """[m/s] per-axis speed of the funnel that steers a robot outside the box back."""
        r_lin = 0.5 * (control.r[0] + control.r[1])
        self._q = np.array(control.q, dtype=float)
        self._r = np.array((r_lin, r_lin, control.r[2]), dtype=float)
        self._qn = np.array(control.q_terminal, dtype=float)
        self._m = self.polygon.rows
        self._nu = 3 * n
        self._nz = 6 * n
        self._rows_dyn = 3 * n
        self._rows_box = 2 * n
        self._rows_poly = self._m * n
        self._off_box = self._rows_dyn
        self._off_poly = self._off_box + self._rows_box
        self._off_w = self._off_poly + self._rows_poly
        self._nrows = self._off_w + n
        self._box: np.ndarray | None = None
        self._terminal_box: np.ndarray | None = None
        self._xdes = np.zeros(3)
        self._qvec = np.zeros(self._nz)
        self._l = np.zeros(self._nrows)
        self._u = np.zeros(self._nrows)
        self._z: np.ndarray | None = None
        self._y: np.ndarray | None = None
        self._steps = np.arange(1, n + 1, dtype=float)
        self._build()

    # -- set-up ------------------------------------------------------------------------------

    def _build(self) -> None:
        n, m, dt = self.horizon, self._m, self.dt
        diag = np.concatenate(
            (np.tile(2.0 * self._r, n), np.tile(2.0 * self._q, n - 1), 2.0 * self._qn)
        )
        self._P = sp.diags(diag, format="csc")
        rows: list[int] = []
        cols: list[int] = []
        vals: list[float] = []

        def put(r: int, c: int, v: float) -> None:
            rows.append(r)
            cols.append(c)
            vals.append(v)

        xoff = self._nu
        for k in range(n):
            for i in range(3):
                r = 3 * k + i
                put(r, xoff + 3 * k + i, 1.0)
                put(r, 3 * k + i, -dt)
                if k > 0:
                    put(r, xoff + 3 * (k - 1) + i, -1.0)
            for i in range(2):
                put(self._off_box + 2 * k + i, xoff + 3 * k + i, 1.0)
            for j in range(m):
                r = self._off_poly + m * k + j
                put(r, 3 * k, float(self.polygon.normals[j, 0]))
                put(r, 3 * k + 1, float(self.polygon.normals[j, 1]))
            put(self._off_w + k, 3 * k + 2, 1.0)
        self._A = sp.csc_matrix((vals, (rows, cols)), shape=(self._nrows, self._nz))
        self._l[self._off_poly : self._off_w] = -self.polygon.apothem
        self._u[self._off_poly : self._off_w] = self.polygon.apothem
        self._l[self._off_w :] = -self.kin.w_max
        self._u[self._off_w :] = self.kin.w_max
        self._setup_backend()

    def _setup_backend(self) -> None:
        """Create the OSQP workspace once (matrices never change afterwards)."""
        self._solver = osqp.OSQP()
        self._solver.setup(
            self._P,
            self._qvec,
            self._A,
            self._l,
            self._u,
            verbose=False,
            eps_abs=self._eps,
            eps_rel=self._eps,
            max_iter=self._max_iter,
            polishing=False,
            warm_starting=True,
            check_termination=5,
        )

    # -- task --------------------------------------------------------------------------------

    def set_task(
        self, workspace: Workspace, start: str, goal: str, theta_goal: float | None = None
    ) -> None:
        """Target ``goto_<goal>`` from region ``start`` (names ``R1..Rn`` of ``workspace``).
        `TaskGeometryError` if a region is unknown or the two do not share an edge."""
        for name in (start, goal):
            if name not in workspace:
                raise TaskGeometryError(
                    f"unknown region {name!r} (regions are R1..R{len(workspace.regions)})"
                )
        if start != goal and not workspace.adjacent(start, goal):
            raise TaskGeometryError(
                f"goto_{goal} from {start}: the regions do not share an edge, so their "
                "bounding box would contain a third region"
            )
        self.set_boxes(workspace.box(start), workspace.box(goal), theta_goal)

    def set_boxes(self, start_box: Box, goal_box: Box, theta_goal: float | None = None) -> None:
        """Target the centre of ``goal_box`` from ``start_box`` (world boxes, m), heading
        ``theta_goal`` [rad] (default ``control.theta_goal``). Only QP vectors change."""
        if not shares_edge(start_box, goal_box):
            raise TaskGeometryError(
                f"start box {start_box} and goal box {goal_box} must be equal or share an edge"
            )
        half = 0.5 * self.robot.footprint
        shrink = half + self.margin
        union = (
            min(start_box[0], goal_box[0]),
            min(start_box[1], goal_box[1]),
            max(start_box[2], goal_box[2]),
            max(start_box[3], goal_box[3]),
        )
        box = np.array((union[0] + shrink, union[1] + shrink, union[2] - shrink, union[3] - shrink))
        if not (box[0] < box[2] and box[1] < box[3]):
            raise TaskGeometryError(
                f"footprint {self.robot.footprint:g} m does not fit in the box {union}"
            )
        cx = 0.5 * (goal_box[0] + goal_box[2])
        cy = 0.5 * (goal_box[1] + goal_box[3])
        tm = self.control.terminal_margin
        goal_shrunk = (
            goal_box[0] + shrink,
            goal_box[1] + shrink,
            goal_box[2] - shrink,
            goal_box[3] - shrink,
        )
        terminal = np.array(
            (
                max(cx - tm, goal_shrunk[0]),
                max(cy - tm, goal_shrunk[1]),
                min(cx + tm, goal_shrunk[2]),
                min(cy + tm, goal_shrunk[3]),
            )
        )
        theta = self.control.theta_goal if theta_goal is None else float(theta_goal)
        self._box = box
        self._terminal_box = terminal
        self._xdes = np.array((cx, cy, theta))
        n = self.horizon
        xq = -2.0 * self._q * self._xdes
        self._qvec[self._nu : self._nu + 3 * (n - 1)] = np.tile(xq, n - 1)
        self._qvec[self._nz - 3 :] = -2.0 * self._qn * self._xdes
        self._update_cost_vector()

    def _update_cost_vector(self) -> None:
        self._solver.update(q=self._qvec)

    def reset(self) -> None:
        """Forget the warm start (e.g. after an e-stop or a teleported robot)."""
        self._z = None
        self._y = None

    @property
    def box(self) -> Box:
        """The state box the QP keeps the centre in [m] (footprint and arc margin in)."""
        self._require_task()
        assert self._box is not None
        return tuple(float(v) for v in self._box)  # type: ignore[return-value]

    @property
    def terminal_box(self) -> Box:
        """The near-phase terminal set ``T`` [m]."""
        self._require_task()
        assert self._terminal_box is not None
        return tuple(float(v) for v in self._terminal_box)  # type: ignore[return-value]

    @property
    def goal(self) -> tuple[float, float, float]:
        """``x_des``: goal centre [m] and heading [rad]."""
        return (float(self._xdes[0]), float(self._xdes[1]), float(self._xdes[2]))

    def _require_task(self) -> None:
        if self._box is None:
            raise NoTaskError("NavigationMpc.solve called before set_task / set_boxes")

    # -- solve -------------------------------------------------------------------------------

    def solve(self, state: Sequence[float] | np.ndarray, t: float = 0.0) -> MpcResult:
        """One tick from ``state = (x [m], y [m], theta [rad])`` (world frame) at time ``t``
        [s]: the body twist to send now and the predicted horizon (`MpcResult`)."""
        self._require_task()
        assert self._box is not None and self._terminal_box is not None
        x, y, theta = finite3(state)
        n, dt = self.horizon, self.dt
        box, tbox = self._box, self._terminal_box
        theta_s = self._xdes[2] + float(wrap_angle(theta - self._xdes[2]))
        x0 = np.array((x, y, theta_s))

        # initial-state rows
        self._l[0:3] = x0
        self._u[0:3] = x0
        # box rows: the box, or the funnel back into it (module docstring)
        reach = self._steps * (dt * self.reentry_speed)
        lo_x = np.minimum(box[0], x + reach)
        hi_x = np.maximum(box[2], x - reach)
        lo_y = np.minimum(box[1], y + reach)
        hi_y = np.maximum(box[3], y - reach)
        inside = box[0] <= x <= box[2] and box[1] <= y <= box[3]
        engaged = inside and _box_distance(tbox, x, y) <= n * dt * self.polygon.apothem * (
            1.0 - 1e-9
        )
        if engaged:
            lo_x[-1], lo_y[-1] = tbox[0], tbox[1]
            hi_x[-1], hi_y[-1] = tbox[2], tbox[3]
        ob = self._off_box
        self._l[ob : ob + 2 * n : 2] = lo_x
        self._l[ob + 1 : ob + 2 * n : 2] = lo_y
        self._u[ob : ob + 2 * n : 2] = hi_x
        self._u[ob + 1 : ob + 2 * n : 2] = hi_y

        z, iters, status = self._solve_qp()
        if status is SolveStatus.FALLBACK:
            z = self._shifted_primal(x0)
        inputs = z[: self._nu].reshape(n, 3)
        states = np.empty((n + 1, 3))
        states[0] = x0
        states[1:] = z[self._nu :].reshape(n, 3)
        cost = self._plan_cost(states, inputs)
        command = self._guard(x, y, theta, inputs[0, 0], inputs[0, 1], inputs[0, 2])
        out_states = states.copy()
        out_states[:, 2] += theta - theta_s
        times = t + dt * np.arange(n + 1)
        return MpcResult(
            command=command,
            status=status,
            cost=cost,
            times=times,
            states=out_states,
            inputs=inputs.copy(),
            terminal="goal" if engaged else "box",
            iterations=iters,
        )

    def _solve_qp(self) -> tuple[np.ndarray, int, SolveStatus]:
        """Solve the QP with the current vectors; warm start from the shifted last plan.
        Returns the primal solution, the iteration count and the status."""
        solver = self._solver
        solver.update(l=self._l, u=self._u)
        if self._z is not None and self._y is not None:
            solver.warm_start(x=self._shift_primal(self._z), y=self._shift_dual(self._y))
        res = solver.solve(raise_error=False)
        status_val = res.info.status_val
        if (status_val in _SOLVED or status_val in _USABLE) and np.all(np.isfinite(res.x)):
            self._z = res.x.copy()
            self._y = res.y.copy()
            ok = status_val in _SOLVED
            return (
                self._z,
                int(res.info.iter),
                SolveStatus.OPTIMAL if ok else SolveStatus.INACCURATE,
            )
        return (np.zeros(self._nz), int(res.info.iter), SolveStatus.FALLBACK)

    def _shift_primal(self, z: np.ndarray) -> np.ndarray:
        """Previous plan moved one step ahead, last input 0 and last state repeated."""
        nu = self._nu
        out = np.empty_like(z)
        out[: nu - 3] = z[3:nu]
        out[nu - 3 : nu] = 0.0
        out[nu : self._nz - 3] = z[nu + 3 :]
        out[self._nz - 3 :] = z[self._nz - 3 :]
        return out

    def _shift_dual(self, y: np.ndarray) -> np.ndarray:
        """Multipliers of the step-structured row blocks moved one step ahead."""
        out = np.zeros_like(y)
        blocks = (
            (0, 3),
            (self._off_box, 2),
            (self._off_poly, self._m),
            (self._off_w, 1),
        )
        n = self.horizon
        for off, width in blocks:
            end = off + width * n
            out[off : end - width] = y[off + width : end]
        return out

    def _shifted_primal(self, x0: np.ndarray) -> np.ndarray:
        """The fallback plan: the last plan shifted, re-anchored at ``x0`` (or standing)."""
        n, nu = self.horizon, self._nu
        if self._z is None:
            inputs = np.zeros((n, 3))
        else:
            inputs = self._shift_primal(self._z)[:nu].reshape(n, 3)
        states = x0 + np.cumsum(inputs * self.dt, axis=0)
        return np.concatenate((inputs.ravel(), states.ravel()))

    def _plan_cost(self, states: np.ndarray, inputs: np.ndarray) -> float:
        e = states - self._xdes
        n = self.horizon
        stage = np.sum(e[:n] ** 2 * self._q) + np.sum(inputs**2 * self._r)
        return float(stage + np.sum(e[n] ** 2 * self._qn))

    def _guard(
        self, x: float, y: float, theta: float, vx_w: float, vy_w: float, w: float
    ) -> BodyTwist:
        """World input -> body command that cannot leave the box nor the input bounds:
        clip ``w``; clip each velocity component so ``p + dt v`` stays in the box (or, on a
        side already crossed, no further out); shrink into the polygon; exact body mapping;
        saturate (a no-op by construction, the last guard)."""
        assert self._box is not None
        dt, box = self.dt, self._box
        w = min(max(float(w), -self.kin.w_max), self.kin.w_max)
        vx_w = min(max(float(vx_w), min((box[0] - x) / dt, 0.0)), max((box[2] - x) / dt, 0.0))
        vy_w = min(max(float(vy_w), min((box[1] - y) / dt, 0.0)), max((box[3] - y) / dt, 0.0))
        vx_w, vy_w = self.polygon.scale_into(vx_w, vy_w)
        twist = world_to_body_command(theta, vx_w, vy_w, w, dt)
        return BodyTwist(*self.kin.saturate(*twist))


def _box_distance(box: np.ndarray, x: float, y: float) -> float:
    """Euclidean distance [m] from ``(x, y)`` to a box ``(xmin, ymin, xmax, ymax)``."""
    dx = max(box[0] - x, 0.0, x - box[2])
    dy = max(box[1] - y, 0.0, y - box[3])
    return math.hypot(dx, dy)
