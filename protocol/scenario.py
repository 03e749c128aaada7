"""Scenario files: one YAML file describes a run; this module loads it into frozen dataclasses.

Every process reads the same file. Every parameter has exactly one home here, with the
thesis' values (chapter 6) as defaults. Every error names the file, the field path (e.g.
``robots[1].task``) and what was expected; unknown fields are errors too, so a typo never
silently falls back to a default.

The format, field by field, is documented in README.md ("Scenario files") and by the
dataclasses below; `load_scenario` accepts a path or the name of a shipped scenario
(``exp1_local`` for ``scenarios/exp1_local.yaml``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import yaml

from protocol.clock import MAX_LEAD
from protocol.errors import FleetError
from protocol.keys import KeyExprError, validate_chunk
from protocol.workspace import Workspace

__all__ = [
    "COORDINATION_MODES",
    "SHIPPED_SUITES",
    "ActionModel",
    "ActionSpec",
    "ControlParams",
    "HilParams",
    "HumanSpec",
    "LocalMpcParams",
    "PlanningParams",
    "RandomWalk",
    "ReplanParams",
    "RobotParams",
    "RobotSpec",
    "SafetyParams",
    "Scenario",
    "ScenarioError",
    "SimParams",
    "TeamSpec",
    "TeleopSpec",
    "Workspace",
    "load_scenario",
    "parse_scenario",
    "shipped_scenarios",
]

COORDINATION_MODES = ("priority", "comm_free")
SENSING_RULES = ("edge", "centre")
"""`ReplanParams.sensing`: how a body enters the sensing area."""
CLOCK_RATE_MIN = 1.0 / MAX_LEAD
"""[Hz] the slowest ``sim.clock_rate``: a reader of the clock alone never stands still."""
ADVANCE_RULES = ("centre", "region")
"""`ControlParams.advance`: when a move's step is done."""
TIE_RULES = ("search", "lowest")
"""`PlanningParams.ties`: which of several equally short routes a plan takes."""
_PROPOSITION = re.compile(r"^[a-z_][a-z0-9_]*$")
# Spot's own operator letters and constants cannot be atomic propositions.
_RESERVED = {"true", "false", "X", "F", "G", "U", "R", "W", "M", "V", "xor"}


class ScenarioError(FleetError, ValueError):
    """A scenario that cannot be used; the message names file, field path and expectation."""

    def __init__(self, source: str, path: str, message: str) -> None:
        self.source = source
        self.path = path
        self.message = message
        where = f"{source}: {path}" if path else source
        super().__init__(f"{where}: {message}")


# -- the scenario's dataclasses ------------------------------------------------------------


@dataclass(frozen=True)
class RobotParams:
    """Per-robot physical and sensing parameters (thesis 6.3); a robot may override any."""

    v_max: float = 0.35
    """[m/s] bound on body-frame |vx| and |vy|."""
    w_max: float = 0.35
    """[rad/s] bound on |w|."""
    sensing_radius: float = 0.8
    """[m] radius R within which a robot sees other bodies (and, in priority mode, talks)."""
    safe_distance: float = 0.6
    """[m] least centre-to-centre distance kept to any other body."""
    radius: float = 0.275
    """[m] body radius; a collision is two discs overlapping."""
    footprint: float = 0.64
    """[m] base footprint, kept inside the start+goal region box while navigating (Eq. 4.4)."""


@dataclass(frozen=True)
class RobotSpec:
    """One robot: id, start region, LTL task, priority (0 = highest) and parameters."""

    id: str
    start: str
    task: str
    """the robot's own task; with a ``team`` section it may be omitted, and is then
    ``true`` (the robot does only what the team allocation gives it)."""
    priority: int
    params: RobotParams


@dataclass(frozen=True)
class RandomWalk:
    """A person walking at ``speed`` [m/s] towards random points, turning every
    ``turn_interval`` [s] on average; ``start`` is a region name or None for a random one.
    ``yields``: a polite walker that keeps out of robots' personal space; by default a
    walker is oblivious and walks through wherever robots are (`sim.humans`)."""

    speed: float = 0.8
    seed: int = 0
    turn_interval: float = 4.0
    start: str | None = None
    yields: bool = False


@dataclass(frozen=True)
class SocialForce:
    """A person of the social-force crowd (`sim.humans.SocialForceWalker`): walks the
    centres of the ``goals`` regions in turn, forever, at the desired ``speed`` [m/s],
    starting in ``start`` (None: the last goal), avoiding the other people and the walls;
    robots only with ``avoid_robots`` (by default it does not yield to robots)."""

    goals: tuple[str, ...]
    speed: float = 1.0
    start: str | None = None
    avoid_robots: bool = False


@dataclass(frozen=True)
class HumanSpec:
    """A moving obstacle: a scripted ``path`` of ``(x [m], y [m], t [s])`` waypoints
    (linear in between, standing still after the last), a `RandomWalk` or a member of the
    `SocialForce` crowd."""

    id: str
    radius: float = 0.25
    path: tuple[tuple[float, float, float], ...] = ()
    random_walk: RandomWalk | None = None
    social_force: SocialForce | None = None


@dataclass(frozen=True)
class ActionSpec:
    """An action of the action dimension (thesis 4.1.2): at ``region``, change the load state
    from ``from_state`` to ``to_state`` at ``cost``."""

    name: str
    region: str
    from_state: str
    to_state: str
    cost: float = 1.0


@dataclass(frozen=True)
class ActionModel:
    """The load dimension of the transition system: states, initial state and actions.
    Each load state is also an atomic proposition (e.g. ``loaded``, ``unloaded``)."""

    initial: str
    actions: tuple[ActionSpec, ...]

    @property
    def states(self) -> tuple[str, ...]:
        seen = [self.initial]
        for a in self.actions:
            for s in (a.from_state, a.to_state):
                if s not in seen:
                    seen.append(s)
        return tuple(seen)


@dataclass(frozen=True)
class PlanningParams:
    """Offline planner (thesis 3.2, 4.1)."""

    gamma: float = 10.0
    """weight of the suffix cost against the prefix cost in the plan objective."""
    diagonal: bool = False
    """8-connected moves instead of 4-connected: for planning only (`ltl-fleet plan`). The
    navigation MPC drives a step only between regions that share an edge (thesis 4.3.1),
    so the agents, `ltl-fleet run` and `ltl-fleet validate` refuse it
    (`agents.control.mpc.check_drivable`)."""
    ties: str = "search"
    """of several equally short routes: ``search``, whichever the planner's search settles
    first (deterministic, but no rule to read off the map); ``lowest``, the one through the
    lowest-numbered regions, the rule of the thesis' planner (Tables 6.1-6.2,
    `agents.planning.tie_break`)."""
    keep_right: float = 0.0
    """right-hand traffic: a move into a region that is not in the right half of its street
    (looking along the move; `agents.planning.transition_system.off_lane`) weighs this
    fraction more, so robots of one street keep to opposite lanes instead of meeting head-on.
    0 (default): weights are distances, the thesis' plans. Above 1/3 a 3-cell street's
    robots take their lane (8 cells instead of the centre line's 6)."""


@dataclass(frozen=True)
class ControlParams:
    """Navigation MPC (thesis Eq. 4.4). Weights are diagonals of Q, R and Q_N on
    ``(x [m], y [m], theta [rad])`` and ``(vx [m/s], vy [m/s], w [rad/s])``."""

    rate: float = 10.0
    """[Hz] control tick."""
    horizon: int = 15
    """prediction horizon N in ticks."""
    q: tuple[float, float, float] = (10.0, 10.0, 1.0)
    """Q: Q/R = 10 on position gives an LQ gain of ~2.7 1/s (settles in about a second)."""
    r: tuple[float, float, float] = (1.0, 1.0, 0.5)
    """R: applied to the world-frame velocity, equal to the body-frame cost when r[0] == r[1]."""
    q_terminal: tuple[float, float, float] = (50.0, 50.0, 50.0)
    """Q_N: large enough that e' Q_N e decreases under an admissible local law on the
    terminal set (needs ~42 for position, ~45 for heading; see agents/control/mpc.py)."""
    goal_tolerance: float = 0.1
    """[m] a goal region counts as reached once the robot is inside it and this close to its
    centre (with ``advance: centre``)."""
    advance: str = "centre"
    """when a move's step is done: ``centre``, within ``goal_tolerance`` of the goal region's
    centre (robots drive on the regions' centre lines); ``region``, as soon as the robot is
    in the goal region, as the thesis does ("as soon as the robot reaches the given region,
    it immediately changes the target to the LTL planner's subsequent action", 6.3): robots
    cut the corners of their routes, as the thesis' real robots did. Actions (``pick``) are
    always performed at the centre."""
    terminal_margin: float = 0.15
    """[m] half-side of the terminal set around the goal centre (appendix B), clipped to the
    goal region shrunk by footprint/2."""
    theta_goal: float = 0.0
    """[rad] desired heading at every goal (the thesis keeps the robot aligned with x)."""


@dataclass(frozen=True)
class LocalMpcParams:
    """Communication-free local MPC (thesis Eq. 5.1). The obstacle and trap terms
    ``P/dist`` are gated: they act only within ``gate`` [m] of the body or trap region."""

    horizon: int = 10
    p_obstacle: float = 2.0
    """P_o, weight of the obstacle term; larger than P_ot (safety over task)."""
    p_trap: float = 0.5
    """P_ot, weight of the trap-state term."""
    obstacle_gate: float = 0.8
    """[m] obstacle terms vanish beyond this distance (default: the sensing radius, so a
    term switches on continuously when a body comes into view)."""
    trap_gate: float = 0.5
    """[m] trap terms vanish beyond this distance to the trap region."""
    v_max: float = 0.25
    """[m/s] linear bound while tracking a local trajectory (thesis 6.3: 0.25)."""
    w_max: float = 0.25
    """[rad/s] angular bound while tracking a local trajectory."""


@dataclass(frozen=True)
class ReplanParams:
    """Online re-planning, localTrajectory (thesis Algorithm 2) and coordination (5.1-5.2)."""

    eta: float = 0.3
    """[m] sampling ball radius beyond the sensing radius (R + eta)."""
    n_max: int = 400
    """samples before localTrajectory gives up."""
    tau_s: float = 0.5
    """[s] steering time of one tree edge."""
    wait_timeout: float = 2.0
    """[s] longest wait for a higher-priority neighbour's broadcast."""
    neighbour_timeout: float = 0.5
    """[s] a neighbour state older than this is an uncooperative obstacle."""
    retry_interval: float = 0.5
    """[s] wait before retrying a failed localTrajectory."""
    deadlock_time: float = 6.0
    """[s] no progress along the plan while in conflict for this long is a deadlock."""
    goal_bias: float = 0.1
    """probability that a localTrajectory sample is the plan's next region instead of a
    uniform point of the sampling ball (the thesis samples uniformly: 0)."""
    trap_margin: float = 0.1
    """[m] least distance from a local path's centre line to the boxes of trap regions (on top
    of never entering one), room for the tracking error; 0 checks the region trace only."""
    prediction_horizon: float = 1.0
    """[s] a robot seen with a velocity is predicted at constant velocity this long, then held."""
    human_horizon: float = 3.0
    """[s] the same for a person: people do not stop for robots, so a person walking is
    predicted on along its line for as long as a local path lasts (0.8 m at 0.25 m/s)."""
    human_growth: float = 0.3
    """[m/s] the uncertainty growth of a person's prediction: people speed up, slow down
    and turn far more than the velocity estimate's error (``prediction_growth``)."""
    prediction_growth: float = 0.1
    """[m/s] rate at which a predicted body's uncertainty radius grows over the horizon."""
    conflict_hysteresis: float = 0.05
    """[m] a conflict ends only when the body is farther than R plus this (no recount from
    sensor noise at the boundary)."""
    progress_distance: float = 0.1
    """[m] a decrease of the distance to the current goal by more than this is progress."""
    shortcut: bool = True
    """straighten the found local path (same checks, same node times)."""
    sensing: str = "edge"
    """when a body "enters the sensing area" (thesis 5.1), one rule for the whole tick
    (perception, conflicts, occupancy, the safety filter): ``edge``, its disc's edge comes
    within the sensing radius R (centre distance ``d <= R + r``: a robot of 0.275 m is
    sensed at 1.075 m; the thesis as written, the default); ``centre``, its centre does
    (``d <= R``: at 0.8 m, so robots on neighbouring lanes 1 m apart never meet)."""
    drive_on: bool = True
    """communication-free (5.2): on a conflict with robots only (no person in range) that
    driving on passes with the clearance (full speed toward where the plan goes, every robot
    in range predicted at its velocity, `agents.replan.crossing`), the robot drives on,
    judged again at every tick while the conflict lasts, instead of a local path out and
    back; false: every conflict onset runs localTrajectory, 5.2 as written (issue 14,
    lockstep, seeds 0-15: the communication-free doorway 219 -> 231 goal entries, crossing
    252 -> 256)."""
    right_of_way: bool = True
    """communication-free (5.2): a robot that no body in range has the right of way over
    (`agents.replan.refuge.who_yields`: the regions sensed, then the scenario's priorities,
    which every robot knows without talking) keeps its course on a conflict, under its
    safety filter, and the others re-plan around it; false: every robot re-plans around
    every body in range, 5.2 as written (issue 14: the four-way crossing served 9 goals in
    120 s that way, 18 with the right of way)."""


@dataclass(frozen=True)
class SafetyParams:
    """Hard safety filter (control-barrier-function QP) applied to every command."""

    enabled: bool = True
    alpha: float = 2.0
    """[1/s] class-K gain of the barrier constraint; larger lets the robot approach faster."""
    other_speed: float = 0.35
    """[m/s] speed assumed for other robots moving towards us."""
    human_speed: float = 1.0
    """[m/s] speed assumed for humans moving towards us when their velocity is unknown
    (untracked, or just seen)."""
    human_accel: float = 2.0
    """[m/s^2] the most a tracked person's velocity changes by: within a control period a
    person walking at ``v`` toward us comes at most ``v + human_accel dt +
    velocity_error`` (never more than ``human_speed``)."""
    velocity_error: float = 0.1
    """[m/s] error of the velocity estimated from mocap poses (finite differences)."""
    pass_horizon: float = 2.0
    """[s] a command that passes a tracked, walking person at the safe distance or more
    within this horizon (both going on as now) needs no barrier row for that person: the
    robot may step out of a walk although the distance shrinks meanwhile (judged on the
    command sent, re-checked every tick); a person faster than the robot's flight is got
    out of the way of for good when some command can (`agents.control.safety_filter`);
    0 keeps every row."""


@dataclass(frozen=True)
class SimParams:
    """Simulator and the mocap it imitates."""

    rate: float = 100.0
    """[Hz] integration and mocap publication rate."""
    clock_rate: float = 20.0
    """[Hz] how often the simulator publishes ``<ns>/clock`` while it publishes mocap frames
    (every step without them): agents follow the frames' stamps in between
    (`protocol.clock.SimClock.follow`). At least 20 Hz, so that a process reading the clock
    alone, which extrapolates at most `protocol.clock.MAX_LEAD` (50 ms) past a message,
    never stands still (`CLOCK_RATE_MIN`); at most ``rate``."""
    watchdog: float = 0.3
    """[s] a robot whose last command is older than this is stopped."""
    pose_noise: float = 0.0
    """[m] standard deviation of position noise on published poses (yaw: same in rad)."""
    dropout: float = 0.0
    """probability that a published pose is untracked."""
    slip: float = 0.0
    """standard deviation of the wheels' velocity error, as a fraction of the commanded
    speed (omni wheels slip; 0: each robot drives exactly its command). See `sim.world`."""
    slip_time: float = 1.0
    """[s] correlation time of the wheels' velocity error."""
    seed: int = 0
    outages: tuple[tuple[str, float, float], ...] = ()
    """scripted mocap outages ``(body, start [s], duration [s])``: the body is reported
    untracked meanwhile (the YAML form is a list of ``{body, start, duration}``)."""


@dataclass(frozen=True)
class HilParams:
    """Human in the loop (thesis 5.3): mixed-initiative blending."""

    d_s: float = 0.6
    """[m] safety distance in kappa: no human authority closer than this to an obstacle or trap."""
    eps: float = 0.4
    """[m] buffer over which the human's authority grows from 0 to 1."""
    v_max: float = 0.5
    """[m/s] human linear velocity limit (thesis 6.5)."""
    w_max: float = 0.8
    """[rad/s] human angular velocity limit (thesis 6.5)."""
    blend: str = "min"
    """``min``: kappa = min(kappa_o, kappa_t) (default, safe); ``gmix``: the thesis' G_mix blend."""
    g_mix: float = 0.5
    teleop_timeout: float = 0.2
    """[s] teleop older than this counts as no input."""


@dataclass(frozen=True)
class TeleopSpec:
    """A scripted human operator for a robot: lines of ``t vx vy w`` in ``script``."""

    robot: str
    script: Path


@dataclass(frozen=True)
class TeamSpec:
    """One task for the whole fleet (``team: {task: ...}``): its propositions mean "some
    robot is in that region" (or labelled region, or load state). Safety conjuncts
    (``[] !R20``) bind every robot; the others are subtasks allocated to robots and
    re-allocated online (`agents.planning.team`)."""

    task: str
    """the team formula (thesis or Spot syntax), checked like a robot's task."""
    reallocate_after: float = 10.0
    """[s] a robot lost (its liveliness token gone), driven by a person, or stuck (no
    progress toward acceptance while its plan is not a stay) for longer than this leaves
    the team; the remaining robots take over its subtasks."""


@dataclass(frozen=True)
class Scenario:
    """A whole run. ``source`` is the file it was read from (for messages)."""

    name: str
    namespace: str
    duration: float
    coordination: str
    workspace: Workspace
    defaults: RobotParams
    robots: tuple[RobotSpec, ...]
    humans: tuple[HumanSpec, ...] = ()
    actions: ActionModel | None = None
    planning: PlanningParams = PlanningParams()
    control: ControlParams = ControlParams()
    local_mpc: LocalMpcParams = LocalMpcParams()
    replan: ReplanParams = ReplanParams()
    safety: SafetyParams = SafetyParams()
    sim: SimParams = SimParams()
    hil: HilParams = HilParams()
    teleop: tuple[TeleopSpec, ...] = ()
    team: TeamSpec | None = None
    source: str = "<scenario>"

    def robot(self, robot_id: str) -> RobotSpec:
        """The robot with this id; `ScenarioError` listing the known ids otherwise."""
        for r in self.robots:
            if r.id == robot_id:
                return r
        known = ", ".join(r.id for r in self.robots)
        raise ScenarioError(self.source, "robots", f"no robot {robot_id!r} (robots: {known})")

    @property
    def propositions(self) -> tuple[str, ...]:
        """Every atomic proposition a task may use: region names, declared labels and the
        load states of the action model."""
        props = dict.fromkeys(self.workspace.regions)
        for labels in self.workspace.labels.values():
            props.update(dict.fromkeys(labels))
        if self.actions is not None:
            props.update(dict.fromkeys(self.actions.states))
        return tuple(props)

    def body_ids(self) -> tuple[str, ...]:
        """Ids of every body the simulator tracks: robots first, then humans."""
        return tuple(r.id for r in self.robots) + tuple(h.id for h in self.humans)

    def with_overrides(self, **changes: Any) -> Scenario:
        """A copy with some top-level fields replaced (e.g. ``duration``)."""
        return replace(self, **changes)


# -- reading ---------------------------------------------------------------------------------

_REQUIRED = object()


class _Node:
    """A value of the YAML document with its field path, for precise error messages."""

    __slots__ = ("path", "source", "value")

    def __init__(self, value: Any, path: str, source: str) -> None:
        self.value = value
        self.path = path
        self.source = source

    def error(self, message: str) -> ScenarioError:
        return ScenarioError(self.source, self.path, message)

    def _child_path(self, name: str | int) -> str:
        if isinstance(name, int):
            return f"{self.path}[{name}]"
        return f"{self.path}.{name}" if self.path else name

    def mapping(self, allowed: tuple[str, ...]) -> _Node:
        if not isinstance(self.value, dict):
            raise self.error(f"expected a mapping, got {_describe(self.value)}")
        for key in self.value:
            if key not in allowed:
                raise ScenarioError(
                    self.source,
                    self._child_path(str(key)),
                    f"unknown field (expected one of: {', '.join(allowed)})",
                )
        return self

    def get(self, name: str, default: Any = _REQUIRED) -> _Node:
        path = self._child_path(name)
        if name not in self.value or (self.value[name] is None and default is not _REQUIRED):
            if default is _REQUIRED:
                raise ScenarioError(self.source, path, "required field is missing")
            return _Node(default, path, self.source)
        return _Node(self.value[name], path, self.source)

    def has(self, name: str) -> bool:
        return isinstance(self.value, dict) and name in self.value

    def items(self) -> list[_Node]:
        if not isinstance(self.value, list):
            raise self.error(f"expected a list, got {_describe(self.value)}")
        return [_Node(v, self._child_path(i), self.source) for i, v in enumerate(self.value)]

    def entries(self) -> list[tuple[str, _Node]]:
        if not isinstance(self.value, dict):
            raise self.error(f"expected a mapping, got {_describe(self.value)}")
        return [
            (str(k), _Node(v, self._child_path(str(k)), self.source)) for k, v in self.value.items()
        ]

    def number(
        self, lo: float = -math.inf, hi: float = math.inf, *, strict_lo: bool = False
    ) -> float:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(f"expected a number, got {_describe(v)}")
        v = float(v)
        if not math.isfinite(v):
            raise self.error(f"expected a finite number, got {v}")
        if strict_lo and v <= lo:
            raise self.error(f"expected a number greater than {lo:g}, got {v:g}")
        if v < lo or v > hi:
            raise self.error(f"expected a number in [{lo:g}, {hi:g}], got {v:g}")
        return v

    def positive(self, hi: float = math.inf) -> float:
        return self.number(0.0, hi, strict_lo=True)

    def integer(self, lo: int | None = None, hi: int | None = None) -> int:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(f"expected an integer, got {_describe(v)}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            lo_s = "-inf" if lo is None else lo
            hi_s = "inf" if hi is None else hi
            raise self.error(f"expected an integer in [{lo_s}, {hi_s}], got {v}")
        return v

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            raise self.error(f"expected true or false, got {_describe(self.value)}")
        return self.value

    def text(self) -> str:
        if not isinstance(self.value, str) or not self.value.strip():
            raise self.error(f"expected a non-empty string, got {_describe(self.value)}")
        return self.value

    def choice(self, options: tuple[str, ...]) -> str:
        if self.value not in options:
            raise self.error(f"expected one of {', '.join(options)}, got {_describe(self.value)}")
        return self.value

    def ident(self, what: str) -> str:
        try:
            return validate_chunk(self.value, what)
        except KeyExprError as exc:
            raise self.error(str(exc)) from None

    def vector3(self) -> tuple[float, float, float]:
        items = self.items()
        if len(items) != 3:
            raise self.error(f"expected a list of 3 numbers, got {len(items)} items")
        a, b, c = (n.number(0.0) for n in items)
        return (a, b, c)


def _describe(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"{str(value).lower()}"
    if isinstance(value, (int, float)):
        return f"{value!r}"
    if isinstance(value, str):
        return f"{value[:40]!r}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return type(value).__name__


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate mapping keys instead of keeping the last one."""


def _construct_mapping(
    loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False
) -> dict:
    mapping: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in mapping:
            mark = key_node.start_mark
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (line {mark.line + 1})", mark
            )
        mapping[key] = loader.construct_object(value_node, deep=deep)
    return mapping


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _dataclass_section(node: _Node, cls: type, checks: Mapping[str, Callable[[_Node], Any]]) -> Any:
    """Read a flat parameter section into ``cls``; fields missing from the file keep the
    dataclass defaults (the thesis' values)."""
    names = tuple(f.name for f in fields(cls))
    node.mapping(names)
    values = {}
    for name in names:
        if node.has(name):
            values[name] = checks[name](node.get(name))
    return cls(**values)


_ROBOT_PARAM_CHECKS: dict[str, Callable[[_Node], Any]] = {
    "v_max": lambda n: n.positive(5.0),
    "w_max": lambda n: n.positive(10.0),
    "sensing_radius": lambda n: n.positive(100.0),
    "safe_distance": lambda n: n.positive(100.0),
    "radius": lambda n: n.positive(10.0),
    "footprint": lambda n: n.positive(10.0),
}


def _check_robot_params(node: _Node, params: RobotParams, cell: float) -> None:
    if params.safe_distance < 2 * params.radius:
        raise node.error(
            f"safe_distance {params.safe_distance:g} m is smaller than two body radii "
            f"({2 * params.radius:g} m): robots could touch while keeping it"
        )
    if params.sensing_radius <= params.safe_distance:
        raise node.error(
            f"sensing_radius {params.sensing_radius:g} m must exceed safe_distance "
            f"{params.safe_distance:g} m, or a robot could not see what it must keep away from"
        )
    if params.footprint >= cell:
        raise node.error(
            f"footprint {params.footprint:g} m does not fit in a {cell:g} m region "
            "(the navigation MPC keeps the footprint inside the start+goal box)"
        )


def _read_workspace(node: _Node) -> Workspace:
    node.mapping(("rows", "cols", "cell", "origin", "blocked", "labels"))
    rows = node.get("rows").integer(1, 1000)
    cols = node.get("cols").integer(1, 1000)
    cell = node.get("cell", 1.0).positive(1000.0)
    n = rows * cols

    def region(rn: _Node) -> str:
        name = rn.value
        if (
            not isinstance(name, str)
            or not re.fullmatch(r"R[1-9][0-9]*", name)
            or int(name[1:]) > n
        ):
            raise rn.error(f"expected a region name R1..R{n}, got {_describe(name)}")
        return name

    origin = region(node.get("origin", "R1"))
    blocked: list[str] = []
    for item in node.get("blocked", []).items():
        name = region(item)
        if name in blocked:
            raise item.error(f"{name} is listed twice")
        blocked.append(name)
    labels: dict[str, tuple[str, ...]] = {}
    for key, value in node.get("labels", {}).entries():
        name = region(_Node(key, value.path, value.source))
        props = []
        for p in value.items():
            prop = p.text()
            if not _PROPOSITION.match(prop) or prop in _RESERVED:
                raise p.error(
                    f"label {prop!r} is not a valid proposition (lower-case letters, digits and _, "
                    "starting with a letter; not a Spot keyword)"
                )
            props.append(prop)
        labels[name] = tuple(props)
    return Workspace(rows, cols, cell, origin, frozenset(blocked), labels)


def _read_actions(node: _Node, ws: Workspace) -> ActionModel:
    node.mapping(("initial", "actions"))
    initial = node.get("initial").text()
    actions = []
    for item in node.get("actions").items():
        item.mapping(("name", "region", "from", "to", "cost"))
        name = item.get("name").text()
        reg = item.get("region")
        if reg.value not in ws:
            raise reg.error(
                f"unknown region {_describe(reg.value)} (regions are R1..R{len(ws.regions)})"
            )
        if reg.value in ws.blocked:
            raise reg.error(f"{reg.value} is blocked")
        states = []
        for key in ("from", "to"):
            s = item.get(key)
            state = s.text()
            if not _PROPOSITION.match(state) or state in _RESERVED:
                raise s.error(f"load state {state!r} is not a valid proposition")
            states.append(state)
        cost = item.get("cost", 1.0).number(0.0)
        actions.append(ActionSpec(name, reg.value, states[0], states[1], cost))
    if not actions:
        raise node.get("actions").error("expected at least one action")
    return ActionModel(initial, tuple(actions))


def _read_path(node: _Node, ws: Workspace) -> tuple[tuple[float, float, float], ...]:
    xmin, ymin, xmax, ymax = ws.bounds
    points = []
    last_t = -math.inf
    for item in node.items():
        coords = item.items()
        if len(coords) != 3:
            raise item.error("expected [x, y, t] (m, m, s)")
        x, y, t = (c.number() for c in coords)
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            raise item.error(
                f"point ({x:g}, {y:g}) is outside the workspace "
                f"[{xmin:g}, {xmax:g}] x [{ymin:g}, {ymax:g}]"
            )
        if t < 0 or t <= last_t:
            raise item.error(f"times must start at >= 0 and strictly increase, got t={t:g}")
        last_t = t
        points.append((x, y, t))
    if not points:
        raise node.error("expected at least one [x, y, t] point")
    return tuple(points)


def _free_region(node: _Node, ws: Workspace) -> str | None:
    """A free region's name, or None when the field is absent."""
    if node.value is not None and (node.value not in ws or node.value in ws.blocked):
        raise node.error(f"expected a free region, got {_describe(node.value)}")
    return node.value


def _read_human(node: _Node, ws: Workspace) -> HumanSpec:
    node.mapping(("id", "radius", "path", "random_walk", "social_force"))
    hid = node.get("id").ident("human id")
    radius = node.get("radius", 0.25).positive(10.0)
    kinds = [k for k in ("path", "random_walk", "social_force") if node.has(k)]
    if len(kinds) != 1:
        raise node.error("expected exactly one of 'path', 'random_walk' or 'social_force'")
    if kinds[0] == "path":
        return HumanSpec(hid, radius, path=_read_path(node.get("path"), ws))
    if kinds[0] == "social_force":
        sn = node.get("social_force")
        sn.mapping(("goals", "speed", "start", "avoid_robots"))
        goals = tuple(_free_region(g, ws) for g in sn.get("goals").items())
        if not goals:
            raise sn.get("goals").error("expected at least one goal region")
        crowd = SocialForce(
            goals=goals,
            speed=sn.get("speed", 1.0).positive(5.0),
            start=_free_region(sn.get("start", None), ws),
            avoid_robots=sn.get("avoid_robots", False).boolean(),
        )
        return HumanSpec(hid, radius, social_force=crowd)
    wn = node.get("random_walk")
    wn.mapping(("speed", "seed", "turn_interval", "start", "yields"))
    walk = RandomWalk(
        speed=wn.get("speed", 0.8).positive(5.0),
        seed=wn.get("seed", 0).integer(0),
        turn_interval=wn.get("turn_interval", 4.0).positive(),
        start=_free_region(wn.get("start", None), ws),
        yields=wn.get("yields", False).boolean(),
    )
    return HumanSpec(hid, radius, random_walk=walk)


def _read_outages(node: _Node) -> tuple[tuple[str, float, float], ...]:
    out = []
    for item in node.items():
        item.mapping(("body", "start", "duration"))
        body = item.get("body").ident("body id")
        out.append((body, item.get("start").number(0.0), item.get("duration").positive()))
    return tuple(out)


_TOP_LEVEL = (
    "name",
    "namespace",
    "duration",
    "coordination",
    "workspace",
    "actions",
    "defaults",
    "robots",
    "humans",
    "planning",
    "control",
    "local_mpc",
    "replan",
    "safety",
    "sim",
    "hil",
    "teleop",
    "team",
)


def parse_scenario(
    document: Any,
    source: str = "<scenario>",
    base_dir: Path | None = None,
    check_files: bool = True,
) -> Scenario:
    """Validate an already-parsed YAML document; ``source`` names it in errors and
    ``base_dir`` resolves relative files (teleop scripts), which must exist unless
    ``check_files`` is false (a scenario read back from a recording)."""
    root = _Node(document, "", source)
    if not isinstance(document, dict):
        raise ScenarioError(
            source, "", f"expected a mapping at the top level, got {_describe(document)}"
        )
    root.mapping(_TOP_LEVEL)
    name = root.get("name").text()
    namespace = root.get("namespace", "fleet").ident("namespace")
    duration = root.get("duration", 60.0).positive(1e7)
    coordination = root.get("coordination", "priority").choice(COORDINATION_MODES)
    ws = _read_workspace(root.get("workspace"))

    defaults = _dataclass_section(root.get("defaults", {}), RobotParams, _ROBOT_PARAM_CHECKS)
    _check_robot_params(root.get("defaults", {}), defaults, ws.cell)

    actions = None
    if root.has("actions") and root.value["actions"] is not None:
        actions = _read_actions(root.get("actions"), ws)

    team = None
    if root.has("team") and root.value["team"] is not None:
        tn = root.get("team")
        tn.mapping(("task", "reallocate_after"))
        team = TeamSpec(
            task=tn.get("task").text(),
            reallocate_after=tn.get("reallocate_after", 10.0).positive(1e6),
        )

    robot_keys = ("id", "start", "task", "priority", *(f.name for f in fields(RobotParams)))
    robots: list[RobotSpec] = []
    robots_node = root.get("robots")
    items = robots_node.items()
    if not items:
        raise robots_node.error("expected at least one robot")
    for i, rn in enumerate(items):
        rn.mapping(robot_keys)
        rid = rn.get("id").ident("robot id")
        for other in robots:
            if other.id == rid:
                raise rn.get("id").error(f"duplicate robot id {rid!r}")
        start_node = rn.get("start")
        start = start_node.value
        if start not in ws:
            raise start_node.error(
                f"unknown region {_describe(start)} (regions are R1..R{len(ws.regions)})"
            )
        if start in ws.blocked:
            raise start_node.error(f"{start} is blocked (a static obstacle)")
        for other in robots:
            if other.start == start:
                raise start_node.error(f"{start} is already the start of {other.id}")
        # With a team task a robot may have no task of its own ("true": no constraint).
        task = rn.get("task", "true" if team is not None else _REQUIRED).text()
        prio_node = rn.get("priority", i)
        priority = prio_node.integer(0, 1_000_000)
        if coordination == "priority":
            for other in robots:
                if other.priority == priority:
                    raise prio_node.error(
                        f"priority {priority} is already {other.id}'s; priorities must be unique "
                        "in priority mode"
                    )
        overrides = {
            f.name: _ROBOT_PARAM_CHECKS[f.name](rn.get(f.name))
            for f in fields(RobotParams)
            if rn.has(f.name)
        }
        params = replace(defaults, **overrides)
        _check_robot_params(rn, params, ws.cell)
        robots.append(RobotSpec(rid, start, task, priority, params))

    humans: list[HumanSpec] = []
    for hn in root.get("humans", []).items():
        human = _read_human(hn, ws)
        if human.id in {r.id for r in robots} | {h.id for h in humans}:
            raise hn.get("id").error(f"duplicate body id {human.id!r}")
        humans.append(human)

    planning = _dataclass_section(
        root.get("planning", {}),
        PlanningParams,
        {
            "gamma": lambda n: n.number(0.0),
            "diagonal": lambda n: n.boolean(),
            "ties": lambda n: n.choice(TIE_RULES),
            "keep_right": lambda n: n.number(0.0),
        },
    )
    control = _dataclass_section(
        root.get("control", {}),
        ControlParams,
        {
            "rate": lambda n: n.positive(1000.0),
            "horizon": lambda n: n.integer(1, 200),
            "q": _Node.vector3,
            "r": _Node.vector3,
            "q_terminal": _Node.vector3,
            "goal_tolerance": lambda n: n.positive(ws.cell / 2),
            "advance": lambda n: n.choice(ADVANCE_RULES),
            "terminal_margin": lambda n: n.positive(ws.cell / 2),
            "theta_goal": lambda n: n.number(-math.pi, math.pi),
        },
    )
    local_mpc = _dataclass_section(
        root.get("local_mpc", {}),
        LocalMpcParams,
        {
            "horizon": lambda n: n.integer(1, 200),
            "p_obstacle": lambda n: n.number(0.0),
            "p_trap": lambda n: n.number(0.0),
            "obstacle_gate": lambda n: n.positive(),
            "trap_gate": lambda n: n.positive(),
            "v_max": lambda n: n.positive(5.0),
            "w_max": lambda n: n.positive(10.0),
        },
    )
    replan = _dataclass_section(
        root.get("replan", {}),
        ReplanParams,
        {
            "eta": lambda n: n.positive(),
            "n_max": lambda n: n.integer(1, 1_000_000),
            "tau_s": lambda n: n.positive(10.0),
            "wait_timeout": lambda n: n.positive(),
            "neighbour_timeout": lambda n: n.positive(),
            "retry_interval": lambda n: n.positive(),
            "deadlock_time": lambda n: n.positive(),
            "goal_bias": lambda n: n.number(0.0, 1.0),
            "trap_margin": lambda n: n.number(0.0, 1.0),
            "prediction_horizon": lambda n: n.number(0.0, 60.0),
            "human_horizon": lambda n: n.number(0.0, 60.0),
            "human_growth": lambda n: n.number(0.0, 10.0),
            "prediction_growth": lambda n: n.number(0.0, 10.0),
            "conflict_hysteresis": lambda n: n.number(0.0, 10.0),
            "progress_distance": lambda n: n.positive(100.0),
            "shortcut": lambda n: n.boolean(),
            "sensing": lambda n: n.choice(SENSING_RULES),
            "drive_on": lambda n: n.boolean(),
            "right_of_way": lambda n: n.boolean(),
        },
    )
    safety = _dataclass_section(
        root.get("safety", {}),
        SafetyParams,
        {
            "enabled": lambda n: n.boolean(),
            "alpha": lambda n: n.positive(),
            "other_speed": lambda n: n.number(0.0, 10.0),
            "human_speed": lambda n: n.number(0.0, 10.0),
            "human_accel": lambda n: n.number(0.0, 100.0),
            "velocity_error": lambda n: n.number(0.0, 10.0),
            "pass_horizon": lambda n: n.number(0.0, 60.0),
        },
    )
    sim = _dataclass_section(
        root.get("sim", {}),
        SimParams,
        {
            "rate": lambda n: n.positive(10_000.0),
            "clock_rate": lambda n: n.number(CLOCK_RATE_MIN, 10_000.0),
            "watchdog": lambda n: n.positive(),
            "pose_noise": lambda n: n.number(0.0, 1.0),
            "dropout": lambda n: n.number(0.0, 1.0),
            "slip": lambda n: n.number(0.0, 0.5),
            "slip_time": lambda n: n.positive(60.0),
            "seed": lambda n: n.integer(0),
            "outages": _read_outages,
        },
    )
    hil = _dataclass_section(
        root.get("hil", {}),
        HilParams,
        {
            "d_s": lambda n: n.positive(),
            "eps": lambda n: n.positive(),
            "v_max": lambda n: n.positive(5.0),
            "w_max": lambda n: n.positive(10.0),
            "blend": lambda n: n.choice(("min", "gmix")),
            "g_mix": lambda n: n.number(0.0, 1.0),
            "teleop_timeout": lambda n: n.positive(),
        },
    )
    teleop: list[TeleopSpec] = []
    robot_ids = [r.id for r in robots]
    for tn in root.get("teleop", []).items():
        tn.mapping(("robot", "script"))
        rnode = tn.get("robot")
        if rnode.value not in robot_ids:
            raise rnode.error(
                f"unknown robot {_describe(rnode.value)} (robots: {', '.join(robot_ids)})"
            )
        script = Path(tn.get("script").text())
        if not script.is_absolute() and base_dir is not None:
            script = base_dir / script
        if check_files and not script.is_file():
            raise tn.get("script").error(f"no such teleop script file: {script}")
        teleop.append(TeleopSpec(rnode.value, script))

    if sim.clock_rate > sim.rate:
        raise ScenarioError(
            source,
            "sim.clock_rate",
            f"{sim.clock_rate:g} Hz is faster than the simulator's steps (sim.rate "
            f"{sim.rate:g} Hz): expected at most {sim.rate:g}",
        )
    bodies = {r.id for r in robots} | {h.id for h in humans}
    for i, (body, _, _) in enumerate(sim.outages):
        if body not in bodies:
            raise ScenarioError(
                source,
                f"sim.outages[{i}].body",
                f"unknown body {body!r} (bodies: {', '.join(sorted(bodies))})",
            )
    return Scenario(
        name=name,
        namespace=namespace,
        duration=duration,
        coordination=coordination,
        workspace=ws,
        defaults=defaults,
        robots=tuple(robots),
        humans=tuple(humans),
        actions=actions,
        planning=planning,
        control=control,
        local_mpc=local_mpc,
        replan=replan,
        safety=safety,
        sim=sim,
        hil=hil,
        teleop=tuple(teleop),
        team=team,
        source=source,
    )


def shipped_dir() -> Path:
    """Directory of the scenarios shipped with the package."""
    import scenarios

    return Path(scenarios.__file__).resolve().parent


SHIPPED_SUITES = ("encounters",)
"""Subdirectories of the shipped scenarios: their scenarios are named ``<suite>/<stem>``."""


def shipped_scenarios(suite: str | None = None) -> tuple[str, ...]:
    """Names of the shipped scenarios: the file stems of ``scenarios/`` (``exp1_local``),
    or, for a ``suite``, ``<suite>/<stem>`` (``encounters/swap4``)."""
    if suite is None:
        return tuple(sorted(p.stem for p in shipped_dir().glob("*.yaml")))
    return tuple(sorted(f"{suite}/{p.stem}" for p in (shipped_dir() / suite).glob("*.yaml")))


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """The path as given if it is a file, else the shipped scenario of that name
    (``exp1_local``, ``exp1_local.yaml`` and ``scenarios/exp1_local.yaml`` all work from any
    directory; so do ``encounters/swap4`` and ``scenarios/encounters/swap4.yaml``)."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    parts = path.parts[1:] if path.parts[:1] == ("scenarios",) else path.parts
    if len(parts) == 1 or (len(parts) == 2 and parts[0] in SHIPPED_SUITES):
        stem = path.stem if path.suffix in (".yaml", ".yml") else path.name
        candidate = shipped_dir().joinpath(*parts[:-1], f"{stem}.yaml")
        if candidate.is_file():
            return candidate
    suite = parts[0] if len(parts) == 2 and parts[0] in SHIPPED_SUITES else None
    if suite is not None:  # a suite's scenario: that suite's names
        shipped = f"shipped in {suite}/: {', '.join(shipped_scenarios(suite))}"
    else:
        suites = ", ".join(f"{s}/<name> ({len(shipped_scenarios(s))})" for s in SHIPPED_SUITES)
        shipped = f"shipped scenarios: {', '.join(shipped_scenarios())}; suites: {suites}"
    raise ScenarioError(str(name_or_path), "", f"no such scenario file ({shipped})")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario file, or a shipped scenario by name."""
    path = resolve_scenario_path(name_or_path)
    source = str(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(source, "", f"cannot read: {exc}") from None
    try:
        document = yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(source, where, f"YAML syntax error: {problem}") from None
    return parse_scenario(document, source, base_dir=path.parent)
