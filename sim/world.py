"""The simulated world: robots integrating their commands, people moving, collisions.

Pure and deterministic: no Zenoh, no clock; time is passed in. The node (``sim/node.py``)
and the lockstep runner drive the same `World`:

    world = World.from_scenario(scenario)
    world.set_command("rosie0", vx, vy, w, t=world.t)     # body frame, saturated here
    collisions = world.step(0.01)                          # one 100 Hz step
    for pose in world.poses(): ...                         # what the mocap would report

Robots follow the omni kinematics (Eq. 4.1-4.3, exact over each step) from their latest
command, saturated at their limits; a command older than ``sim.watchdog`` [s] is replaced by
zero (a robot whose agent died stops by itself), as is every command while the e-stop is
engaged. A collision is two discs overlapping; each new overlap of a pair is one collision.

Wheels slip (``sim.slip``, off by default): a real omni base does not drive exactly the
velocity it is commanded. Each robot executes its body-frame command plus ``speed * eps``
on each translation axis (``speed`` the commanded translation speed [m/s]) and
``|w| * eps`` on the rotation, ``eps`` a first-order Gauss-Markov process per robot and
axis with standard deviation ``sim.slip`` (a fraction) and correlation time
``sim.slip_time`` [s]. A robot commanded to stand still stands still. The process draws
from its own random stream, so turning it on changes neither the people's walks nor the
mocap noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from protocol.kinematics import step_exact_batch, wrap_angle
from protocol.scenario import Scenario
from sim.humans import HumanMotion, Surroundings, make_human

__all__ = ["BodyPose", "Collision", "World"]


@dataclass(frozen=True, slots=True)
class BodyPose:
    """A body's pose as the mocap reports it: world frame [m, rad]; NaN when untracked."""

    body: str
    x: float
    y: float
    yaw: float
    tracked: bool


@dataclass(frozen=True, slots=True)
class Collision:
    """Two bodies' discs started to overlap at ``t`` [s]; ``distance`` between centres [m]."""

    t: float
    a: str
    b: str
    distance: float


@dataclass
class _Stats:
    min_robot_robot: float = math.inf
    min_robot_human: float = math.inf
    collisions: int = 0


@dataclass
class World:
    """Robots (state ``(x, y, theta)`` per row) and humans of a scenario."""

    robot_ids: tuple[str, ...]
    states: np.ndarray
    v_max: np.ndarray
    w_max: np.ndarray
    radii: np.ndarray
    humans: list[HumanMotion]
    human_ids: tuple[str, ...]
    watchdog: float = 0.3
    pose_noise: float = 0.0
    dropout: float = 0.0
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    slip: float = 0.0
    """standard deviation of the wheels' velocity error, a fraction of the commanded speed."""
    slip_time: float = 1.0
    """[s] correlation time of the wheels' velocity error."""
    slip_rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng((0, 1)))
    t: float = 0.0
    estop: bool = False
    stats: _Stats = field(default_factory=_Stats)
    outages: tuple[tuple[str, float, float], ...] = ()
    """Scripted mocap outages ``(body, start [s], duration [s])``: the body is untracked."""

    def __post_init__(self) -> None:
        n = len(self.robot_ids)
        self.commands = np.zeros((n, 3))
        self.command_time = np.full(n, -math.inf)
        self._applied = np.zeros((n, 3))
        # the slip process starts stationary: its first error is already of the stated spread
        self._slip = self.slip_rng.normal(0.0, self.slip, (n, 3)) if self.slip > 0 else None
        self._draw = np.empty((n, 3))
        self._stale = np.ones(n, dtype=bool)
        self.watchdog_stops: list[tuple[str, float, float]] = []
        """``(robot, t [s], last command [s])`` for each robot the watchdog stopped, in
        order: at sim time ``t`` its last command, received at ``last command``, had grown
        older than ``watchdog``. Consumers take and clear it."""
        self._next = np.empty_like(self.states)
        self._index = {rid: i for i, rid in enumerate(self.robot_ids)}
        self._overlapping: set[tuple[str, str]] = set()
        self._all_radii = np.concatenate([self.radii, [h.radius for h in self.humans]])
        self._names = self.robot_ids + self.human_ids
        # pairs (i < j) of all bodies and of the robots, for the contact check each step
        self._pairs = np.triu_indices(len(self._names), 1)
        self._robot_pairs = np.triu_indices(len(self.robot_ids), 1)

    @classmethod
    def from_scenario(cls, scenario: Scenario, seed: int | None = None) -> World:
        """Robots at their start regions' centres facing +x (thesis 6.3: theta_i = 0)."""
        ws = scenario.workspace
        seed = scenario.sim.seed if seed is None else seed
        rng = np.random.default_rng(seed)
        states = np.array([[*ws.center(r.start), 0.0] for r in scenario.robots], dtype=float)
        humans = [make_human(h, ws, rng) for h in scenario.humans]
        return cls(
            robot_ids=tuple(r.id for r in scenario.robots),
            states=states,
            v_max=np.array([r.params.v_max for r in scenario.robots]),
            w_max=np.array([r.params.w_max for r in scenario.robots]),
            radii=np.array([r.params.radius for r in scenario.robots]),
            humans=humans,
            human_ids=tuple(h.id for h in scenario.humans),
            watchdog=scenario.sim.watchdog,
            pose_noise=scenario.sim.pose_noise,
            dropout=scenario.sim.dropout,
            rng=rng,
            slip=scenario.sim.slip,
            slip_time=scenario.sim.slip_time,
            slip_rng=np.random.default_rng((seed, 1)),
            outages=scenario.sim.outages,
        )

    # -- inputs ------------------------------------------------------------------------------

    def has_robot(self, robot_id: str) -> bool:
        return robot_id in self._index

    def set_command(self, robot_id: str, vx: float, vy: float, w: float, t: float) -> None:
        """Latest body-frame command of a robot [m/s, rad/s], received at sim time ``t`` [s];
        saturated at the robot's limits. `KeyError` for an unknown robot."""
        i = self._index[robot_id]
        vm, wm = self.v_max[i], self.w_max[i]
        self.commands[i, 0] = min(max(vx, -vm), vm)
        self.commands[i, 1] = min(max(vy, -vm), vm)
        self.commands[i, 2] = min(max(w, -wm), wm)
        self.command_time[i] = t

    def command_age(self, robot_id: str) -> float:
        """Seconds since the robot's last command (inf if none)."""
        return self.t - self.command_time[self._index[robot_id]]

    # -- stepping ----------------------------------------------------------------------------

    def applied_commands(self) -> np.ndarray:
        """The commands the robots actually execute now: zero when stale or e-stopped."""
        np.copyto(self._applied, self.commands)
        stale = (self.t - self.command_time) > self.watchdog
        self._applied[stale] = 0.0
        if (stale & ~self._stale).any():
            for i in np.flatnonzero(stale & ~self._stale):
                self.watchdog_stops.append((self.robot_ids[i], self.t, float(self.command_time[i])))
        np.copyto(self._stale, stale)
        if self.estop:
            self._applied[:] = 0.0
        return self._applied

    def step(self, dt: float) -> list[Collision]:
        """Advance ``dt`` [s]; returns the collisions that began during the step."""
        applied = self.applied_commands()
        if self._slip is not None:
            applied = self._slipped(applied, dt)
        step_exact_batch(self.states, applied, dt, out=self._next)
        self.states, self._next = self._next, self.states
        self.states[:, 2] = wrap_angle(self.states[:, 2])
        if self.humans:
            around = Surroundings(
                self.states[:, :2],
                self.radii,
                np.array([h.position() for h in self.humans]),
                self._all_radii[len(self.robot_ids) :],
            )
            for i, h in enumerate(self.humans):
                h.step(dt, self.t, around, i)
        self.t = round(self.t + dt, 9)  # no drift over hours of 10 ms steps
        return self._check_contacts()

    def _slipped(self, applied: np.ndarray, dt: float) -> np.ndarray:
        """The velocities the wheels deliver for ``applied`` over the next ``dt`` [s]: the
        Gauss-Markov step ``eps <- k eps + slip sqrt(1 - k^2) n``, ``k = exp(-dt / slip_time)``
        (stationary spread ``slip``), then the error scaled by the commanded speeds. In place
        (``applied`` is this world's own buffer)."""
        eps = self._slip
        k = math.exp(-dt / self.slip_time)
        self.slip_rng.standard_normal(out=self._draw)
        eps *= k
        eps += (self.slip * math.sqrt(1.0 - k * k)) * self._draw
        speed = np.hypot(applied[:, 0], applied[:, 1])
        applied[:, 0] += speed * eps[:, 0]
        applied[:, 1] += speed * eps[:, 1]
        applied[:, 2] += np.abs(applied[:, 2]) * eps[:, 2]
        return applied

    def positions(self) -> np.ndarray:
        """``(n_robots + n_humans, 2)`` true positions [m], robots first."""
        if not self.humans:
            return self.states[:, :2].copy()
        return np.vstack([self.states[:, :2], np.array([h.position() for h in self.humans])])

    def _check_contacts(self) -> list[Collision]:
        xy = self.positions()
        n_r = len(self.robot_ids)
        diff = xy[:, None, :] - xy[None, :, :]
        dist = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
        if n_r > 1:
            rr = dist[:n_r, :n_r][self._robot_pairs]
            self.stats.min_robot_robot = min(self.stats.min_robot_robot, float(rr.min()))
        if self.humans and n_r:
            self.stats.min_robot_human = min(
                self.stats.min_robot_human, float(dist[:n_r, n_r:].min())
            )
        pi, pj = self._pairs
        touching = dist[pi, pj] < self._all_radii[pi] + self._all_radii[pj]
        new: list[Collision] = []
        now: set[tuple[str, str]] = set()
        for k in np.flatnonzero(touching):
            i, j = int(pi[k]), int(pj[k])
            if i >= n_r and j >= n_r:
                continue  # people bumping into each other are not our business
            pair = (self._names[i], self._names[j])
            now.add(pair)
            if pair not in self._overlapping:
                new.append(Collision(self.t, pair[0], pair[1], float(dist[i, j])))
        self._overlapping = now
        self.stats.collisions += len(new)
        return new

    # -- outputs -----------------------------------------------------------------------------

    def _outage(self, body: str) -> bool:
        return any(b == body and s <= self.t < s + d for b, s, d in self.outages)

    def poses(self) -> list[BodyPose]:
        """Every body's pose as the mocap would report it: with the configured noise and
        dropouts (untracked: NaN), robots first."""
        out = []
        noise = self.pose_noise
        for i, rid in enumerate(self.robot_ids):
            x, y, th = self.states[i]
            out.append(self._report(rid, x, y, th, noise))
        for hid, h in zip(self.human_ids, self.humans, strict=True):
            x, y = h.position()
            vx, vy = h.velocity()
            yaw = math.atan2(vy, vx) if vx * vx + vy * vy > 1e-12 else 0.0
            out.append(self._report(hid, x, y, yaw, noise))
        return out

    def _report(self, body: str, x: float, y: float, yaw: float, noise: float) -> BodyPose:
        if self._outage(body) or (self.dropout > 0.0 and self.rng.random() < self.dropout):
            return BodyPose(body, math.nan, math.nan, math.nan, False)
        if noise > 0.0:
            dx, dy, dth = self.rng.normal(0.0, noise, 3)
            x, y, yaw = x + dx, y + dy, float(wrap_angle(yaw + dth))
        return BodyPose(body, float(x), float(y), float(yaw), True)

    def true_pose(self, robot_id: str) -> tuple[float, float, float]:
        """Noise-free pose of a robot (x [m], y [m], theta [rad])."""
        x, y, th = self.states[self._index[robot_id]]
        return (float(x), float(y), float(th))
