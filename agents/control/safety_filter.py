"""Hard safety filter: a control-barrier-function QP on every command (beyond the thesis,
whose Eq. 5.1 only penalises closeness).

Body frame in, body frame out. For every other body ``j`` within the sensing radius, with
``d_j`` the centre distance [m], ``n_j`` the unit vector from the body to us (world frame) and
``h_j = d_j - d_safe_j`` (``d_safe_j = max(safe_distance, radius + radius_j)``), the command
must satisfy the barrier condition ``d_dot >= -alpha h`` under the assumption that the other
body moves toward us at up to ``c_j`` over the period: its maximum speed for a robot
(`SafetyParams.other_speed`: a robot's command may change at once) and for a person whose
velocity is unknown (``human_speed``); for a tracked person, the speed at which its measured
velocity ``v_j`` brings it toward us plus what a person can change within the period,
``c_j = -n_j' v_j + human_accel dt + velocity_error`` clipped to ``[0, human_speed]`` (a
person walking past is not assumed to turn at us at 1 m/s, so the robot may step aside
instead of fleeing straight ahead of them); unless the `Body` says otherwise:

    n_j' R(theta) v_b  >=  b_j = c_j + eps - alpha h_j                          (row j)

``R(theta) v_b`` is the world velocity of the body command at the current heading and
``eps = sqrt(2) v_max w_max dt / 2`` [m/s] covers the turn during the period: the arc
driven in ``tau <= dt`` differs from ``tau R(theta) v_b`` by at most
``|v_b| w_max tau^2 / 2 <= eps tau``.

Why it holds between ticks, not only at them. The distance is a convex function of the
relative position, so ``d(t_k + tau) >= d_k + n_j' (dp_self(tau) - dp_j(tau))
>= d_k + tau (n_j' R v_b - eps - c_j)``, a lower bound linear in ``tau``. With row ``j``
it is ``>= d_k - tau alpha h_k``, so ``h >= (1 - alpha dt) h_k >= 0`` over the whole period
when ``alpha dt <= 1``. Two robots that both run the filter add their two rows: ``h`` then
shrinks at most by ``2 alpha dt h_k`` per period, safe for ``alpha dt <= 1/2`` (0.2 at the
defaults), whatever their real speeds.

The QP, in the body-frame velocity ``v = (vx, vy)`` (``w`` is not part of the barrier and
passes through)::

    min  |v - v_ref|^2   s.t.   n_j' R v >= b_j  (every j),   |vx|, |vy| <= v_max

When it has a solution (status ``FILTERED``) that is the closest safe command. When it has
none (a person faster than the robot walking at it), the robot brakes as hard as the bounds
allow: among the commands that never move toward a threatened body (``n_j' R v >= 0`` where
``b_j > 0``) and keep every other barrier (``n_j' R v >= b_j`` where ``b_j <= 0``), it takes
one that minimises the worst violation ``max_j (b_j - n_j' R v)`` (closest to the request
among those), and it does not turn (``w = 0``), so the motion over the period is a straight
line and "never toward" holds over all of it (status ``BRAKE``). ``v = 0`` satisfies those
rows, so there is always an answer.

Walking people. A command that takes the robot past a tracked, walking person at the safe
distance or more (closest approach of the two constant-velocity motions within
`SafetyParams.pass_horizon`, from a safe distance now) may leave that person's row unmet:
getting out of someone's walk shrinks the distance for a while, which the distance barrier
alone would forbid, braking the robot straight ahead of them. The rule holds for the command
sent, not only the one requested (re-checked at every tick, so a person who turns is a row
again). And a person faster than the robot can flee along their row (their speed plus the
velocity error, against the box's best speed that way) is *urgent*: fleeing keeps their row
for a while but they catch up, so among the commands that qualify the filter prefers those
that miss every urgent person by the safe distance however long both go on (out of their
line), as soon as one exists, although the request keeps the row. With people in range the
closest qualifying command is searched among candidates (the request, the QP's solutions with
one or every person's row left out, the box's edge at 32 headings and at half speed,
standing still, the request's nearest points on each person's velocity obstacle, and both
directions across each walk): exact for the rows, a close choice among the passes (status
``FILTERED``). What this cannot do: no command misses a faster person by ``d_safe`` once
they are closer than ``d_safe / sin(atan(v_robot / v_person))`` on their line (stepping
across the walk at ``v_robot`` misses by ``d sin(atan(v_robot / v_person))``; 0.95 m for a
person at 0.6 m/s behind a robot at 0.49 m/s); the filter then keeps their row, the robot
flees ahead of them and brakes, and a person who does not stop walks into it.

A robot in the way out. Another robot's row assumes it may come at us at ``other_speed``:
with a robot 0.8 m away (``h`` = 0.2 m at the defaults) we may close on it at 0.04 m/s. A
robot with another on its side of a person's walk then cannot step out of it, flees ahead
of them, and a person it cannot outrun walks into it (the crowds of the encounter suite).
So while a person in range is one the robot cannot outrun along their row (`outrun`; at
any distance, inside the safe distance too), the other robots' rows are taken at closing
speed 0, which allows the full 0.35 m/s there (static obstacles and bodies with a
``max_speed`` keep theirs). The barrier between the two robots still holds: every robot
of the fleet runs this filter on every command (teleoperated ones too), and two rows that
each allow ``h`` to shrink by at most ``alpha dt h`` per period add up to the two-robot
argument above, whatever the other's real speed.

Solved exactly, not iteratively. With two decision variables the optimum has at most two
linearly independent active constraints, so it is the request itself, its projection onto
one constraint line, or the crossing of two; the braking problem (an LP in ``(v, s)``) has
its optimum at a crossing of two lines among the hard rows and the lines of equal violation
of two threatened rows. `SafetyFilter` enumerates these candidates with numpy (a few hundred
2x2 solves, tens of microseconds) and keeps the best feasible one: the result is exact to
rounding, deterministic in time and cannot fail. A pre-built OSQP formulation of the same
problem with a slack (tried first, kept in `benchmarks/bench_control.py`, which measures
both) is as fast, but on the degenerate "boxed in by five bodies" scenes it occasionally
stops at its iteration cap (4 in 3000 when measured) with up to 7e-4 m/s left on a
"never toward" row: close, but not the exact property, and it needs a fallback path.

A command that already satisfies every row is returned unchanged, bit for bit (status
``PASS``), without calling the solver; one outside the input box is saturated first.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from agents.control.errors import SettingsError, StateError
from agents.control.kinematics import BodyTwist, OmniKinematics, finite3
from protocol.scenario import RobotParams, SafetyParams
from protocol.sensing import reach_distance

__all__ = ["Body", "FilterResult", "FilterStatus", "Rollout", "SafetyFilter"]

_FEAS_TOL = 1e-12  # [m/s] rounding accepted on a constraint row by the enumeration
_DET_TOL = 1e-12  # two constraint lines closer to parallel than this do not cross
_HEADINGS = 32  # directions on the input box's edge tried as evasions


@dataclass(frozen=True, slots=True)
class _Walker:
    """A tracked, walking person of a barrier row, as the evasion sees them: ``(px, py)``
    [m] from them to the robot and their velocity ``(vx, vy)`` [m/s] (world frame), the
    centre distance ``d_safe`` [m] to keep, and ``urgent``: faster than the robot can flee
    from them along the row."""

    px: float
    py: float
    vx: float
    vy: float
    d_safe: float
    urgent: bool


class FilterStatus(enum.Enum):
    """What the filter did to the requested command."""

    PASS = "pass"
    """Returned unchanged (bit for bit)."""
    SATURATED = "saturated"
    """Only clipped to the input box; then safe."""
    FILTERED = "filtered"
    """Changed to the closest command that meets every barrier row."""
    BRAKE = "brake"
    """No command meets every barrier row: the least-violating retreat, never toward a
    threat, without turning."""


@dataclass(frozen=True, slots=True)
class Body:
    """Another body as the filter (and the local MPC) sees it: centre ``(x, y)`` [m] in the
    world frame, ``radius`` [m], ``velocity`` estimate ``(vx, vy)`` [m/s] in the world frame
    when known (the local MPC's prediction, and the filter's closing speed of a person),
    ``max_speed`` [m/s] (None: `SafetyParams.human_speed` or ``other_speed``);
    ``clearance`` [m] the centre distance to keep from it (None:
    ``max(safe_distance, radius + body radius)``). A static obstacle (a wall, a blocked or a
    forbidden region) is its nearest point with ``radius = 0``, ``max_speed = 0`` and its own
    clearance: the distance to a convex set is convex too, so the barrier argument holds."""

    x: float
    y: float
    radius: float = 0.275
    velocity: tuple[float, float] | None = None
    max_speed: float | None = None
    is_human: bool = False
    id: str = ""
    clearance: float | None = None


@dataclass(frozen=True, slots=True)
class FilterResult:
    """``command`` to send (body frame, m/s and rad/s); ``requested`` as given; ``status``;
    ``considered`` bodies within the sensing radius (at most ``max_bodies``, the most
    constraining); ``slack`` [m/s] the barrier violation left (> 0 only for ``BRAKE``);
    ``min_clearance`` [m] the smallest ``d - d_safe`` among them (inf if none)."""

    command: BodyTwist
    requested: BodyTwist
    status: FilterStatus
    considered: int
    slack: float
    min_clearance: float

    @property
    def modified(self) -> bool:
        """Whether ``command`` differs from ``requested`` (any status but ``PASS``)."""
        return self.status is not FilterStatus.PASS


@dataclass(frozen=True, slots=True)
class Rollout:
    """A request held through the filter (`SafetyFilter.rollout`): ``least`` [m] the least
    clearance ``d - d_safe`` to the moving bodies on the way (walls not counted), and where
    the robot ends, ``(x, y)`` [m] (world frame)."""

    least: float
    x: float
    y: float


class SafetyFilter:
    """The barrier QP of the module docstring for one robot.

    ``robot``: bounds, sensing radius, safe distance, radius; ``safety``: ``alpha`` and the
    assumed speeds; ``dt`` [s] the period a command is held (``1 / ControlParams.rate``);
    ``sensing_rule`` which bodies are in range (`protocol.sensing`: ``edge`` or ``centre``);
    at most ``max_bodies`` bodies (the most constraining) make rows, which bounds the work
    per call (8 by default, about as many bodies of 0.25-0.275 m radius as fit around the
    robot within the 0.8 m sensing radius; beyond that the least constraining are left out).
    """

    def __init__(
        self,
        robot: RobotParams,
        safety: SafetyParams,
        dt: float,
        *,
        max_bodies: int = 8,
        sensing_rule: str = "edge",
    ) -> None:
        if not dt > 0:
            raise ValueError(f"dt must be positive, got {dt}")
        if safety.alpha * dt > 0.5:
            raise SettingsError(
                f"alpha * dt = {safety.alpha * dt:g} > 1/2: two filtered robots could cross "
                "their barrier between two ticks"
            )
        if max_bodies < 1:
            raise ValueError(f"max_bodies must be >= 1, got {max_bodies}")
        self.robot = robot
        self.safety = safety
        self.dt = dt
        self.kin = OmniKinematics(robot.v_max, robot.w_max)
        self.max_bodies = max_bodies
        self.sensing_rule = sensing_rule
        """which bodies count as in range (`protocol.sensing`, the scenario's sensing rule)"""
        self.turn_margin = math.sqrt(2.0) * robot.v_max * robot.w_max * dt / 2.0
        """[m/s] ``eps``: the turn during one period (module docstring)."""
        vm = robot.v_max
        self._box_g = np.array(((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)))
        self._box_b = np.full(4, -vm)
        heading = np.linspace(0.0, 2.0 * math.pi, _HEADINGS, endpoint=False)
        edge = np.column_stack((np.cos(heading), np.sin(heading)))
        edge *= vm / np.max(np.abs(edge), axis=1, keepdims=True)
        self._perimeter = np.vstack((edge, 0.5 * edge, np.zeros((1, 2))))
        """body-frame evasion candidates: the box's edge and half of it, and standing still"""
        self._pairs: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def closing_speed(self, body: Body, nx: float = 0.0, ny: float = 0.0) -> float:
        """[m/s] the speed at which ``body`` is assumed to come at us over the period;
        ``(nx, ny)`` the unit vector from it to us (module docstring)."""
        if body.max_speed is not None:
            return float(body.max_speed)
        sp = self.safety
        if not body.is_human:
            return sp.other_speed
        if body.velocity is None:
            return sp.human_speed
        vx, vy = body.velocity
        toward = vx * nx + vy * ny
        return min(max(toward + sp.human_accel * self.dt + sp.velocity_error, 0.0), sp.human_speed)

    def solve(
        self,
        state: Sequence[float] | np.ndarray,
        command: Sequence[float] | BodyTwist,
        bodies: Sequence[Body] = (),
    ) -> FilterResult:
        """Filter ``command`` (body frame) for the robot at ``state = (x, y, theta)`` (world
        frame, m and rad) among ``bodies`` (those beyond the sensing radius are ignored)."""
        x, y, theta = finite3(state, "state (x, y, theta)")
        requested = BodyTwist(*finite3(command, "command (vx, vy, w)"))
        sat = BodyTwist(*self.kin.saturate(*requested))
        base = FilterStatus.PASS if sat == requested else FilterStatus.SATURATED
        if not self.safety.enabled:
            return FilterResult(sat, requested, base, 0, 0.0, math.inf)

        rows = self._rows(x, y, theta, bodies)
        if not rows:
            return FilterResult(sat, requested, base, 0, 0.0, math.inf)
        min_clear = min(r[3] for r in rows)
        arr = np.array(rows)
        a, b = arr[:, :2], arr[:, 2]
        ref = np.array((sat.vx, sat.vy))
        walkers = self._walkers(x, y, bodies, arr)
        if self._outrun(bodies, arr):
            # a person we cannot outrun: the other robots' filters keep their half (module
            # docstring, "A robot in the way out")
            rows = self._rows(x, y, theta, bodies, robots_filtered=True)
            arr = np.array(rows)
            a, b = arr[:, :2], arr[:, 2]
            walkers = self._walkers(x, y, bodies, arr)
        if not walkers:
            if np.all(a @ ref >= b):
                return FilterResult(sat, requested, base, len(rows), 0.0, min_clear)
            v = self._closest(np.vstack((a, self._box_g)), np.concatenate((b, self._box_b)), ref)
        else:
            one = ref[None, :]
            stays = self._qualify(theta, a, b, walkers, one) & self._out_of_line(
                theta, walkers, one
            )
            if stays[0]:
                return FilterResult(sat, requested, base, len(rows), 0.0, min_clear)
            v = self._evade(theta, arr, walkers, ref)
            if v is ref:
                return FilterResult(sat, requested, base, len(rows), 0.0, min_clear)
        if v is not None:
            vx, vy = self.kin.saturate(float(v[0]), float(v[1]), 0.0)[:2]
            return FilterResult(
                BodyTwist(vx, vy, sat.w),
                requested,
                FilterStatus.FILTERED,
                len(rows),
                0.0,
                min_clear,
            )
        v, slack = self._brake(a, b, ref)
        vx, vy = self.kin.saturate(float(v[0]), float(v[1]), 0.0)[:2]
        return FilterResult(
            BodyTwist(vx, vy, 0.0), requested, FilterStatus.BRAKE, len(rows), slack, min_clear
        )

    def rollout(
        self,
        state: Sequence[float] | np.ndarray,
        velocity: tuple[float, float],
        bodies: Sequence[Body],
        duration: float,
        statics: Callable[[float, float], Sequence[Body]] | None = None,
    ) -> Rollout:
        """What holding a request achieves, not what it asks: the robot at ``state = (x, y,
        theta)`` (world frame) asks for the world velocity ``velocity`` [m/s] for
        ``duration`` [s] without turning, every period's command passed through this filter,
        the bodies moving on at their velocity (standing without one); ``statics(x, y)`` the
        walls and blocked regions at a point, kept as hard rows. A step out of a person's
        walk that the filter turns along the walk (a robot beside the way out) ends in the
        walk, however clear the step looked. The rollout stops at the first period that
        ends inside a body's safe distance (``least < 0``): the request has failed there."""
        x, y, theta = finite3(state, "state (x, y, theta)")
        vx_w, vy_w = velocity
        c, s = math.cos(theta), math.sin(theta)
        cmd = BodyTwist(c * vx_w + s * vy_w, -s * vx_w + c * vy_w, 0.0)
        moves = [(b, *(b.velocity or (0.0, 0.0))) for b in bodies]
        safe = [self._d_safe(b) for b in bodies]
        least = math.inf
        dt = self.dt
        for k in range(max(1, round(duration / dt))):
            t = k * dt  # the bodies where they are at this period's start, then at its end
            now = [replace(b, x=b.x + vx * t, y=b.y + vy * t) for b, vx, vy in moves]
            walls = statics(x, y) if statics is not None else ()
            u = self.solve((x, y, theta), cmd, [*now, *walls]).command
            x += dt * (c * u.vx - s * u.vy)
            y += dt * (s * u.vx + c * u.vy)
            t += dt
            for (b, vx, vy), d_safe in zip(moves, safe, strict=True):
                least = min(least, math.hypot(x - b.x - vx * t, y - b.y - vy * t) - d_safe)
            if least < 0.0:
                break
        return Rollout(least, x, y)

    def barrier_rows(
        self,
        state: Sequence[float] | np.ndarray,
        bodies: Sequence[Body],
        *,
        robots_filtered: bool | None = None,
    ) -> np.ndarray:
        """The barrier rows for the robot at ``state`` as a ``(k, 4)`` array: body-frame row
        ``(a_x, a_y)``, bound ``b`` [m/s] and clearance ``h`` [m] per body considered, most
        constraining first (for diagnostics and reference solvers); ``robots_filtered``
        whether other robots' rows are taken at closing speed 0 (None: as `solve` takes
        them among these ``bodies``, `outrun`)."""
        x, y, theta = finite3(state)
        if robots_filtered is None:
            robots_filtered = self.outrun(state, bodies)
        rows = self._rows(x, y, theta, bodies, robots_filtered=robots_filtered)
        return np.array(rows, dtype=float).reshape(-1, 5)[:, :4]

    def outrun(self, state: Sequence[float] | np.ndarray, bodies: Sequence[Body]) -> bool:
        """Whether a tracked, walking person among ``bodies`` is faster than the robot at
        ``state`` can flee from them along their row: then `solve` takes the other robots'
        rows at closing speed 0 (module docstring, "A robot in the way out")."""
        x, y, theta = finite3(state)
        rows = self._rows(x, y, theta, bodies)
        return bool(rows) and self._outrun(bodies, np.array(rows))

    def _outrun(self, bodies: Sequence[Body], rows: np.ndarray) -> bool:
        """Whether a row's body is a person the robot cannot outrun (`_urgent`), at any
        distance: one already inside the safe distance most of all."""
        return any(self._urgent(bodies[int(j)], ax, ay) for ax, ay, _, _, j in rows.tolist())

    def _urgent(self, body: Body, ax: float, ay: float) -> bool:
        """Whether ``body`` is a tracked person faster than the robot can flee from along
        its row ``(ax, ay)`` (body frame) at the box's best speed that way."""
        if not body.is_human or body.velocity is None:
            return False
        speed = math.hypot(*body.velocity) + self.safety.velocity_error
        return speed >= self.robot.v_max * (abs(ax) + abs(ay))

    def _rows(
        self,
        x: float,
        y: float,
        theta: float,
        bodies: Sequence[Body],
        *,
        robots_filtered: bool = False,
    ) -> list[tuple[float, float, float, float, int]]:
        """Barrier rows ``(a_x, a_y, b, h, j)``: ``a = R(theta)' n`` (the row in the body
        frame) of ``bodies[j]``, most constraining (largest ``b``) first, at most
        ``max_bodies``; ``robots_filtered``: another robot's closing speed is 0, not the
        assumed one (its own filter keeps its half of the barrier)."""
        c, s = math.cos(theta), math.sin(theta)
        alpha = self.safety.alpha
        sensing = self.robot.sensing_radius
        rows = []
        for j, body in enumerate(bodies):
            dx, dy = x - body.x, y - body.y
            d = math.hypot(dx, dy)
            if not math.isfinite(d):
                raise StateError(f"body {body.id!r} has a non-finite position")
            if reach_distance(dx, dy, body.radius, self.sensing_rule) > sensing:
                continue
            if d > 1e-9:
                nx, ny = dx / d, dy / d
            else:  # on top of us: retreat backwards along our heading
                nx, ny = -c, -s
            d_safe = self._d_safe(body)
            h = d - d_safe
            if robots_filtered and not body.is_human and body.max_speed is None:
                closing = 0.0
            else:
                closing = self.closing_speed(body, nx, ny)
            b = closing + self.turn_margin - alpha * h
            rows.append((nx * c + ny * s, -nx * s + ny * c, b, h, j))
        rows.sort(key=lambda r: -r[2])
        return rows[: self.max_bodies]

    def _d_safe(self, body: Body) -> float:
        """[m] the centre distance to keep from ``body``."""
        if body.clearance is not None:
            return body.clearance
        return max(self.robot.safe_distance, self.robot.radius + body.radius)

    def _walkers(
        self, x: float, y: float, bodies: Sequence[Body], rows: np.ndarray
    ) -> dict[int, _Walker]:
        """The rows' bodies a command may pass instead of keeping their row: tracked, walking
        people at the safe distance or more now, by row index."""
        if self.safety.pass_horizon <= 0.0:
            return {}
        out = {}
        for i, (ax, ay, _, _, j) in enumerate(rows.tolist()):
            body = bodies[int(j)]
            if not body.is_human or body.velocity is None:
                continue
            d_safe = self._d_safe(body)
            px, py = x - body.x, y - body.y
            if math.hypot(px, py) < d_safe:
                continue
            vx, vy = body.velocity
            out[i] = _Walker(px, py, vx, vy, d_safe, self._urgent(body, ax, ay))
        return out

    def _miss(self, walker: _Walker, theta: float, cand: np.ndarray, horizon: float) -> np.ndarray:
        """[m] how close each body-frame velocity of ``cand`` ``(k, 2)`` takes the robot to
        ``walker`` within ``horizon`` [s] (may be inf), both keeping their velocities: the
        closest approach of the relative motion."""
        c, s = math.cos(theta), math.sin(theta)
        ux = c * cand[:, 0] - s * cand[:, 1] - walker.vx
        uy = s * cand[:, 0] + c * cand[:, 1] - walker.vy
        uu = ux * ux + uy * uy
        still = uu < 1e-12
        tau = -(walker.px * ux + walker.py * uy) / np.where(still, 1.0, uu)
        tau = np.where(still, 0.0, np.clip(tau, 0.0, horizon))
        return np.hypot(walker.px + ux * tau, walker.py + uy * tau)

    def _evade(
        self, theta: float, rows: np.ndarray, walkers: dict[int, _Walker], ref: np.ndarray
    ) -> np.ndarray | None:
        """The command for a scene with walking people (body frame, m/s): ``ref`` itself
        (the same object) when it may stay, else the candidate closest to it that meets
        every row or passes the row's person, preferring those that pass every *urgent*
        person (one faster than the robot can flee: keeping the distance row alone would
        end in braking straight ahead of them, which they catch up with), None if no
        candidate qualifies. Candidates: ``ref``; the closest command meeting every row, one
        person's row or every person's row left out; the box's edge at 32 headings and at
        half speed; standing still; and for each person, ``ref``'s nearest points on the
        boundary of its velocity obstacle (the two tangent legs and the horizon's circle,
        in the velocity relative to the person) and both directions across the walk."""
        a, b = rows[:, :2], rows[:, 2]
        cand = [ref[None, :], self._perimeter]
        g_all = np.vstack((a, self._box_g))
        b_all = np.concatenate((b, self._box_b))
        drops = [(), *((i,) for i in walkers)] + ([tuple(walkers)] if len(walkers) > 1 else [])
        for drop in drops:
            keep = np.ones(len(b_all), dtype=bool)
            keep[list(drop)] = False
            v = self._closest(g_all[keep], b_all[keep], ref)
            if v is not None:
                cand.append(v[None, :])
        c, s = math.cos(theta), math.sin(theta)
        for w in walkers.values():
            cand.append(self._obstacle_boundary(w, c, s, ref))
        cand = np.vstack(cand)
        ok = np.all(np.abs(cand) <= self.robot.v_max + _FEAS_TOL, axis=1)
        ok &= ~np.any(np.isnan(cand), axis=1)
        ok &= self._qualify(theta, a, b, walkers, cand)
        if not ok.any():
            return None
        k = np.flatnonzero(ok)
        out_of_line = self._out_of_line(theta, walkers, cand[k])
        if out_of_line.any():
            k = k[out_of_line]
        best = k[np.argmin(np.sum((cand[k] - ref) ** 2, axis=1))]
        return ref if best == 0 else cand[best]

    def _qualify(
        self,
        theta: float,
        a: np.ndarray,
        b: np.ndarray,
        walkers: dict[int, _Walker],
        cand: np.ndarray,
    ) -> np.ndarray:
        """Which body-frame velocities ``cand`` ``(k, 2)`` meet every row ``a v >= b`` or
        pass the walking person of a row they do not meet (within the pass horizon)."""
        meets = cand @ a.T >= b - _FEAS_TOL
        for i, w in walkers.items():
            meets[:, i] |= self._miss(w, theta, cand, self.safety.pass_horizon) >= w.d_safe
        return np.all(meets, axis=1)

    def _out_of_line(
        self, theta: float, walkers: dict[int, _Walker], cand: np.ndarray
    ) -> np.ndarray:
        """Which body-frame velocities ``cand`` ``(k, 2)`` miss every urgent walker by their
        safe distance however long both keep going: out of their line for good (a person
        faster than the robot's flight would otherwise catch up, at any range)."""
        out = np.ones(len(cand), dtype=bool)
        for w in walkers.values():
            if w.urgent:
                out &= self._miss(w, theta, cand, math.inf) >= w.d_safe
        return out

    def _obstacle_boundary(self, w: _Walker, c: float, s: float, ref: np.ndarray) -> np.ndarray:
        """Body-frame velocities nearest ``ref`` on the boundary of the velocity obstacle of
        walker ``w`` (relative velocity ``u``: ``|p + u tau| < d_safe`` for some ``tau`` in
        ``(0, T]``, a cone from the origin around ``-p`` cut by the circle of centre ``-p/T``
        and radius ``d_safe/T``), just outside it, and the two full-speed directions across
        the walk; rows of a ``(5, 2)`` array (``nan`` where undefined)."""
        horizon = self.safety.pass_horizon
        d = math.hypot(w.px, w.py)
        out = np.full((5, 2), np.nan)
        # ref in the world frame, relative to the person
        ux = c * ref[0] - s * ref[1] - w.vx
        uy = s * ref[0] + c * ref[1] - w.vy
        pts = []
        beta = math.asin(min(w.d_safe / d, 1.0)) + 1e-6
        ax, ay = -w.px / d, -w.py / d
        for sign in (1.0, -1.0):  # the legs, rotated slightly outward
            lx = ax * math.cos(beta) - sign * ay * math.sin(beta)
            ly = sign * ax * math.sin(beta) + ay * math.cos(beta)
            t = max(ux * lx + uy * ly, 0.0)
            pts.append((t * lx, t * ly))
        cx, cy, r = -w.px / horizon, -w.py / horizon, w.d_safe / horizon * (1.0 + 1e-6)
        ex, ey = ux - cx, uy - cy
        e = math.hypot(ex, ey)
        if e > 1e-12:
            pts.append((cx + r * ex / e, cy + r * ey / e))
        for k, (qx, qy) in enumerate(pts):  # back to the robot's velocity, body frame
            wx, wy = qx + w.vx, qy + w.vy
            out[k] = (c * wx + s * wy, -s * wx + c * wy)
        speed = math.hypot(w.vx, w.vy)
        if speed > 1e-9:  # across the walk, at the box's full speed that way
            bx, by = (-w.vy * c + w.vx * s) / speed, (w.vy * s + w.vx * c) / speed
            scale = self.robot.v_max / max(abs(bx), abs(by))
            out[3] = (scale * bx, scale * by)
            out[4] = (-scale * bx, -scale * by)
        return out

    def _pair_index(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        pairs = self._pairs.get(k)
        if pairs is None:
            pairs = np.triu_indices(k, 1)
            self._pairs[k] = pairs
        return pairs

    def _candidates(self, lines: np.ndarray, rhs: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """Projections of ``ref`` onto each line ``lines[i] @ v = rhs[i]`` and the crossing
        of every pair of lines, as an ``(n, 2)`` array."""
        nrm2 = np.einsum("ij,ij->i", lines, lines)
        real = nrm2 > _DET_TOL  # equal rows make a degenerate "equal violation" line
        lines, rhs, nrm2 = lines[real], rhs[real], nrm2[real]
        proj = ref + ((rhs - lines @ ref) / nrm2)[:, None] * lines
        i, k = self._pair_index(lines.shape[0])
        g1, g2 = lines[i], lines[k]
        det = g1[:, 0] * g2[:, 1] - g1[:, 1] * g2[:, 0]
        ok = np.abs(det) > _DET_TOL
        i, k, det = i[ok], k[ok], det[ok]
        cx = (rhs[i] * lines[k, 1] - lines[i, 1] * rhs[k]) / det
        cy = (lines[i, 0] * rhs[k] - rhs[i] * lines[k, 0]) / det
        return np.vstack((proj, np.column_stack((cx, cy))))

    def _closest(self, g: np.ndarray, rhs: np.ndarray, ref: np.ndarray) -> np.ndarray | None:
        """``argmin |v - ref|`` subject to ``g @ v >= rhs``, or None if that is empty."""
        cand = self._candidates(g, rhs, ref)
        feasible = np.all(cand @ g.T >= rhs - _FEAS_TOL, axis=1)
        if not feasible.any():
            return None
        cand = cand[feasible]
        return cand[np.argmin(np.sum((cand - ref) ** 2, axis=1))]

    def _brake(self, a: np.ndarray, b: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, float]:
        """The least-violating command that never moves toward a threatened body (module
        docstring) and its worst violation [m/s]."""
        threat = b > 0.0
        hard_g = np.vstack((a, self._box_g))
        hard_b = np.concatenate((np.minimum(b, 0.0), self._box_b))
        at, bt = a[threat], b[threat]
        i, k = self._pair_index(at.shape[0])
        lines = np.vstack((hard_g, at[i] - at[k]))
        rhs = np.concatenate((hard_b, bt[i] - bt[k]))
        cand = np.vstack((self._candidates(lines, rhs, ref), np.zeros((1, 2))))
        cand = cand[np.all(cand @ hard_g.T >= hard_b - _FEAS_TOL, axis=1)]
        violation = np.max(bt[None, :] - cand @ at.T, axis=1)
        best = violation <= violation.min() + _FEAS_TOL
        cand, violation = cand[best], violation[best]
        j = int(np.argmin(np.sum((cand - ref) ** 2, axis=1)))
        return cand[j], max(float(violation[j]), 0.0)
