"""Message types of the bus contract and their msgpack codec.

Every payload is a msgpack map ``{"type": <KIND>, "v": <schema version>, <fields>...}``.
`encode` writes one; `decode` reads one back and validates every field (type, finiteness,
range). `decode` raises `DecodeError` naming the offending field and never anything else,
whatever the bytes: a malformed message from the bus is counted and dropped, never a crash.

Units and frames: positions in m and angles in rad in the world frame; velocities
``vx, vy`` in m/s and ``w`` in rad/s in the robot's body frame (thesis Eq. 4.1-4.3);
times ``t`` in s of the shared clock (wall clock on hardware, simulated clock in simulation).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import MISSING, dataclass, fields
from typing import Any, ClassVar

import msgpack

from protocol.keys import KeyExprError, validate_chunk

__all__ = [
    "EVENT_KINDS",
    "MESSAGE_TYPES",
    "MODES",
    "SCHEMA_VERSION",
    "TWIST_SOURCES",
    "Clock",
    "DecodeError",
    "EStop",
    "Event",
    "Message",
    "MocapFrame",
    "Plan",
    "Pose",
    "RobotState",
    "TeamStatus",
    "Teleop",
    "Twist",
    "decode",
    "encode",
]

SCHEMA_VERSION = 1

# Physical sanity bounds: anything beyond is a corrupted or hostile message, not a robot.
MAX_POSITION = 1.0e4  # [m]
MAX_ANGLE = 100.0  # [rad]; yaw is not required to be wrapped, only finite and sane
MAX_LINEAR = 5.0  # [m/s]
MAX_ANGULAR = 10.0  # [rad/s]
MAX_TIME = 1.0e10  # [s]; wall-clock epochs and simulated times both fit
MAX_SEQ = 2**63 - 1
MAX_TRAJECTORY = 256  # timed points in a committed trajectory
MAX_LIST = 10_000  # regions in a plan, Büchi states
MAX_TEXT = 1024
MAX_BODIES = 1000  # bodies in one mocap frame

TWIST_SOURCES = ("auto", "human", "mixed", "stop")
"""Who produced a velocity command: the autonomous controller, the human alone, the
mixed-initiative blend, or a stop (watchdog, e-stop, stale pose, shutdown)."""

MODES = ("idle", "navigate", "wait", "replan", "local", "yield", "teleop", "stop", "fault", "done")
"""Agent modes broadcast in `RobotState.mode`."""

EVENT_KINDS = (
    "conflict",  # a body entered the sensing radius
    "conflict_end",
    "replan",  # a local or global replan finished (data: latency_ms, ...)
    "replan_failed",
    "mode",  # mode switch (data: from, to)
    "fault",  # stale pose, lost neighbour, solver failure ...
    "task",  # task progress: region entered, goal visited, plan changed
    "collision",  # published by the simulator
    "reject",  # messages rejected per key (data: key, count, reason)
    "deadlock",
    "estop",
    "wheel",  # HEBI wheel feedback
    "mocap",  # mocap bridge statistics
    "hil",  # mixed-initiative control: kappa, distances, autonomous and human inputs
    "team",  # team task re-allocated: who is out and why, who took which subtasks
    "timing",  # what a process achieved: the simulator's real-time factor, late ticks
    "info",
)


class DecodeError(ValueError):
    """A payload that is not a valid message. ``field`` names what was wrong."""

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


# -- field checkers --------------------------------------------------------------------------
# Each takes (value, field name) and returns the value to store, or raises DecodeError.

Checker = Callable[[Any, str], Any]


def _type_name(value: object) -> str:
    return type(value).__name__


def _number(lo: float, hi: float, allow_nan: bool = False) -> Checker:
    def check(value: Any, name: str) -> float:
        if type(value) is float:
            pass
        elif type(value) is int:
            value = float(value)
        else:
            raise DecodeError(name, f"expected a number, got {_type_name(value)}")
        if value != value:  # NaN
            if allow_nan:
                return value
            raise DecodeError(name, "expected a finite number, got NaN")
        if not lo <= value <= hi:
            if math.isinf(value):
                raise DecodeError(name, f"expected a finite number, got {value}")
            raise DecodeError(name, f"{value:g} is outside [{lo:g}, {hi:g}]")
        return value

    return check


def _integer(lo: int, hi: int) -> Checker:
    def check(value: Any, name: str) -> int:
        if type(value) is not int:
            raise DecodeError(name, f"expected an integer, got {_type_name(value)}")
        if not lo <= value <= hi:
            raise DecodeError(name, f"{value} is outside [{lo}, {hi}]")
        return value

    return check


def _boolean(value: Any, name: str) -> bool:
    if type(value) is not bool:
        raise DecodeError(name, f"expected true or false, got {_type_name(value)}")
    return value


def _text(max_len: int = MAX_TEXT, allow_empty: bool = True) -> Checker:
    def check(value: Any, name: str) -> str:
        if type(value) is not str:
            raise DecodeError(name, f"expected a string, got {_type_name(value)}")
        if len(value) > max_len:
            raise DecodeError(name, f"string longer than {max_len} characters")
        if not allow_empty and not value:
            raise DecodeError(name, "expected a non-empty string")
        return value

    return check


_VALID_IDENTS: set[str] = set()
"""Ids already found valid (a frame repeats the same ids 100 times a second); bounded."""


def _ident(value: Any, name: str) -> str:
    if type(value) is str and value in _VALID_IDENTS:
        return value
    try:
        value = validate_chunk(value, name)
    except KeyExprError as exc:
        raise DecodeError(name, str(exc)) from None
    if len(_VALID_IDENTS) < 10_000:
        _VALID_IDENTS.add(value)
    return value


def _choice(options: tuple[str, ...]) -> Checker:
    def check(value: Any, name: str) -> str:
        if type(value) is not str or value not in options:
            shown = repr(value) if type(value) is str else _type_name(value)
            raise DecodeError(name, f"expected one of {', '.join(options)}, got {shown[:40]}")
        return value

    return check


def _list_of(item: Checker, max_len: int = MAX_LIST) -> Checker:
    def check(value: Any, name: str) -> tuple:
        if type(value) not in (list, tuple):
            raise DecodeError(name, f"expected a list, got {_type_name(value)}")
        if len(value) > max_len:
            raise DecodeError(name, f"list longer than {max_len} items")
        return tuple(item(v, f"{name}[{i}]") for i, v in enumerate(value))

    return check


def _column(item: Checker, max_len: int, fast: Callable[[list], bool]) -> Checker:
    """A list checked as a whole by ``fast`` (vectorised: a frame's columns, 100 times a
    second), and item by item, naming the item, only when ``fast`` finds a fault."""
    slow = _list_of(item, max_len)

    def check(value: Any, name: str) -> tuple:
        if type(value) in (list, tuple) and len(value) <= max_len and fast(value):
            return tuple(value)
        return slow(value, name)

    return check


def _numbers_within(bound: float) -> Callable[[list], bool]:
    """Whether every item is a float or an int within ``[-bound, bound]``, or NaN."""

    def fast(value: list) -> bool:
        for v in value:  # NaN fails both bounds and passes v != v; inf fails all three
            if not ((type(v) is float or type(v) is int) and (-bound <= v <= bound or v != v)):
                return False
        return True

    return fast


def _all_booleans(value: list) -> bool:
    return set(map(type, value)) <= {bool}


def _position_column(bound: float) -> Checker:
    return _column(_number(-bound, bound, allow_nan=True), MAX_BODIES, _numbers_within(bound))


_coord = _number(-MAX_POSITION, MAX_POSITION)
_time = _number(0.0, MAX_TIME)


def _timed_point(value: Any, name: str) -> tuple[float, float, float]:
    if type(value) not in (list, tuple) or len(value) != 3:
        raise DecodeError(name, "expected [t, x, y]")
    return (
        _time(value[0], f"{name}.t"),
        _coord(value[1], f"{name}.x"),
        _coord(value[2], f"{name}.y"),
    )


def _event_value(value: Any, name: str, depth: int = 0) -> Any:
    if value is None or type(value) in (bool, int, str):
        if type(value) is str and len(value) > MAX_TEXT:
            raise DecodeError(name, f"string longer than {MAX_TEXT} characters")
        if type(value) is int and not -MAX_SEQ - 1 <= value <= MAX_SEQ:
            raise DecodeError(name, "integer out of range")
        return value
    if type(value) is float:
        if not math.isfinite(value):
            raise DecodeError(name, f"expected a finite number, got {value}")
        return value
    if type(value) in (list, tuple) and depth < 2:
        if len(value) > 1000:
            raise DecodeError(name, "list longer than 1000 items")
        return tuple(_event_value(v, f"{name}[{i}]", depth + 1) for i, v in enumerate(value))
    raise DecodeError(name, f"unsupported value of type {_type_name(value)}")


def _event_data(value: Any, name: str) -> dict[str, Any]:
    if type(value) is not dict:
        raise DecodeError(name, f"expected a map, got {_type_name(value)}")
    if len(value) > 64:
        raise DecodeError(name, "more than 64 entries")
    out = {}
    for k, v in value.items():
        if type(k) is not str or not k or len(k) > 64:
            raise DecodeError(name, f"keys must be short non-empty strings, got {str(k)[:20]!r}")
        out[k] = _event_value(v, f"{name}.{k}")
    return out


# -- message types ---------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Pose:
    """Pose of a tracked body in the world frame: ``x, y`` [m], ``yaw`` [rad].

    ``tracked`` is false when the mocap system lost the body; then ``x, y, yaw`` may be NaN.
    """

    KIND: ClassVar[str] = "pose"
    t: float
    body: str
    x: float
    y: float
    yaw: float
    tracked: bool = True


@dataclass(frozen=True, slots=True)
class MocapFrame:
    """Every tracked body at one instant ``t`` [s], as the mocap system measured them
    (Qualisys sends frames): one message per frame instead of one `Pose` per body, so a
    consumer's work per frame does not grow with a message per body. Columns of equal
    length: body ids, positions ``x, y`` [m] and ``yaw`` [rad] in the world frame, and
    ``tracked`` (false: the body was lost and its ``x, y, yaw`` may be NaN)."""

    KIND: ClassVar[str] = "mocap_frame"
    t: float
    bodies: tuple[str, ...]
    x: tuple[float, ...]
    y: tuple[float, ...]
    yaw: tuple[float, ...]
    tracked: tuple[bool, ...]

    @classmethod
    def of(cls, t: float, poses) -> MocapFrame:
        """The frame at ``t`` [s] of poses with ``body, x, y, yaw, tracked`` (a `Pose`, the
        simulator's body poses) in their order."""
        poses = list(poses)
        return cls(
            t,
            tuple(p.body for p in poses),
            tuple(p.x for p in poses),
            tuple(p.y for p in poses),
            tuple(p.yaw for p in poses),
            tuple(p.tracked for p in poses),
        )

    def poses(self) -> tuple[Pose, ...]:
        """The frame as one `Pose` per body."""
        return tuple(
            Pose(self.t, b, x, y, yaw, tr)
            for b, x, y, yaw, tr in zip(
                self.bodies, self.x, self.y, self.yaw, self.tracked, strict=True
            )
        )


@dataclass(frozen=True, slots=True)
class Twist:
    """Velocity command in the robot's body frame: ``vx, vy`` [m/s], ``w`` [rad/s]."""

    KIND: ClassVar[str] = "twist"
    t: float
    seq: int
    robot: str
    vx: float
    vy: float
    w: float
    source: str = "auto"


@dataclass(frozen=True, slots=True)
class RobotState:
    """An agent's broadcast: pose (world frame), region, mode, priority, its committed
    local trajectory as timed points ``(t [s], x [m], y [m])`` and its route ahead."""

    KIND: ClassVar[str] = "state"
    t: float
    seq: int
    robot: str
    x: float
    y: float
    yaw: float
    region: str
    mode: str
    priority: int
    trajectory: tuple[tuple[float, float, float], ...] = ()
    route: tuple[str, ...] = ()
    """the regions the robot is about to go to, the current step's first (a neighbour
    yielding to it keeps out of them)"""


@dataclass(frozen=True, slots=True)
class Plan:
    """An agent's prefix-suffix plan as region names, its current action (e.g. ``goto_R8``),
    the tracked Büchi states and how often it re-planned."""

    KIND: ClassVar[str] = "plan"
    t: float
    robot: str
    prefix: tuple[str, ...]
    suffix: tuple[str, ...]
    action: str
    buchi: tuple[int, ...]
    replans: int
    cost: float = 0.0


@dataclass(frozen=True, slots=True)
class Teleop:
    """Human velocity input (body frame, m/s and rad/s); ``deadman`` is the enable button."""

    KIND: ClassVar[str] = "teleop"
    t: float
    seq: int
    robot: str
    vx: float
    vy: float
    w: float
    deadman: bool


@dataclass(frozen=True, slots=True)
class Event:
    """Something worth recording: ``kind`` is one of `EVENT_KINDS`, ``data`` a flat map of
    scalars or short lists."""

    KIND: ClassVar[str] = "event"
    t: float
    source: str
    kind: str
    data: dict[str, Any]


@dataclass(frozen=True, slots=True)
class EStop:
    """Emergency stop: ``engaged`` true stops every robot, false releases."""

    KIND: ClassVar[str] = "estop"
    t: float
    engaged: bool
    source: str
    reason: str = ""


@dataclass(frozen=True, slots=True)
class Clock:
    """Simulated time ``t`` [s] and how many times faster than real time it runs."""

    KIND: ClassVar[str] = "clock"
    t: float
    speed: float = 1.0


@dataclass(frozen=True, slots=True)
class TeamStatus:
    """A robot's own verdict on its membership of the team (team tasks): ``available``
    false with ``reason`` ``driven`` or ``stuck``; ``subtasks`` it is doing now (Spot
    syntax). Published on change and once a second."""

    KIND: ClassVar[str] = "team"
    t: float
    robot: str
    available: bool
    reason: str = ""
    subtasks: tuple[str, ...] = ()


Message = (
    Pose | MocapFrame | Twist | RobotState | Plan | Teleop | Event | EStop | Clock | TeamStatus
)

_linear = _number(-MAX_LINEAR, MAX_LINEAR)
_angular = _number(-MAX_ANGULAR, MAX_ANGULAR)
_seq = _integer(0, MAX_SEQ)

_SPECS: dict[type, dict[str, Checker]] = {
    Pose: {
        "t": _time,
        "body": _ident,
        "x": _number(-MAX_POSITION, MAX_POSITION, allow_nan=True),
        "y": _number(-MAX_POSITION, MAX_POSITION, allow_nan=True),
        "yaw": _number(-MAX_ANGLE, MAX_ANGLE, allow_nan=True),
        "tracked": _boolean,
    },
    MocapFrame: {
        "t": _time,
        "bodies": _column(
            _ident, MAX_BODIES, lambda v: all(type(b) is str and b in _VALID_IDENTS for b in v)
        ),
        "x": _position_column(MAX_POSITION),
        "y": _position_column(MAX_POSITION),
        "yaw": _position_column(MAX_ANGLE),
        "tracked": _column(_boolean, MAX_BODIES, _all_booleans),
    },
    Twist: {
        "t": _time,
        "seq": _seq,
        "robot": _ident,
        "vx": _linear,
        "vy": _linear,
        "w": _angular,
        "source": _choice(TWIST_SOURCES),
    },
    RobotState: {
        "t": _time,
        "seq": _seq,
        "robot": _ident,
        "x": _coord,
        "y": _coord,
        "yaw": _number(-MAX_ANGLE, MAX_ANGLE),
        "region": _text(64),
        "mode": _choice(MODES),
        "priority": _integer(0, 1_000_000),
        "trajectory": _list_of(_timed_point, MAX_TRAJECTORY),
        "route": _list_of(_text(64, allow_empty=False), 16),
    },
    Plan: {
        "t": _time,
        "robot": _ident,
        "prefix": _list_of(_text(64, allow_empty=False)),
        "suffix": _list_of(_text(64, allow_empty=False)),
        "action": _text(128),
        "buchi": _list_of(_integer(0, 2**31)),
        "replans": _integer(0, MAX_SEQ),
        "cost": _number(0.0, 1e12),
    },
    Teleop: {
        "t": _time,
        "seq": _seq,
        "robot": _ident,
        "vx": _linear,
        "vy": _linear,
        "w": _angular,
        "deadman": _boolean,
    },
    Event: {
        "t": _time,
        "source": _ident,
        "kind": _choice(EVENT_KINDS),
        "data": _event_data,
    },
    EStop: {"t": _time, "engaged": _boolean, "source": _ident, "reason": _text(256)},
    Clock: {"t": _time, "speed": _number(1e-3, 1e3)},
    TeamStatus: {
        "t": _time,
        "robot": _ident,
        "available": _boolean,
        "reason": _choice(("", "driven", "stuck")),
        "subtasks": _list_of(_text(MAX_TEXT), 1000),
    },
}

MESSAGE_TYPES: dict[str, type] = {cls.KIND: cls for cls in _SPECS}
"""Message class by its ``kind`` tag."""

_FIELD_NAMES = {cls: tuple(f.name for f in fields(cls)) for cls in _SPECS}
_REQUIRED = {
    cls: frozenset(
        f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING
    )
    for cls in _SPECS
}


_PLAIN = (float, int, str, bool, type(None), bytes)


def _to_wire(value: Any) -> Any:
    """Plain msgpack values: tuples become lists, numpy scalars Python numbers."""
    if type(value) in _PLAIN:
        return value
    if isinstance(value, (tuple, list)):
        return [_to_wire(v) for v in value]
    if isinstance(value, dict):
        return {k: _to_wire(v) for k, v in value.items()}
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        return value.item()
    return value


_NAN_ONLY_UNTRACKED = "NaN is only allowed when tracked is false"


def _check_whole(cls: type, values: dict[str, Any]) -> None:
    """Rules across fields, after each field passed its own check."""
    if cls is Pose:
        if values.get("tracked", True):
            for name in ("x", "y", "yaw"):
                if values[name] != values[name]:
                    raise DecodeError(name, _NAN_ONLY_UNTRACKED)
    elif cls is MocapFrame:
        n = len(values["bodies"])
        for name in ("x", "y", "yaw", "tracked"):
            if len(values[name]) != n:
                raise DecodeError(
                    name, f"expected {n} items, one per body, got {len(values[name])}"
                )
        if len(set(values["bodies"])) != n:
            seen: set[str] = set()
            for i, b in enumerate(values["bodies"]):
                if b in seen:
                    raise DecodeError(f"bodies[{i}]", f"{b!r} appears twice in the frame")
                seen.add(b)
        x, y, yaw = values["x"], values["y"], values["yaw"]
        for i, tracked in enumerate(values["tracked"]):
            if tracked and (x[i] != x[i] or y[i] != y[i] or yaw[i] != yaw[i]):
                name = next(n for n in ("x", "y", "yaw") if values[n][i] != values[n][i])
                raise DecodeError(f"{name}[{i}]", _NAN_ONLY_UNTRACKED)


def encode(message: Message) -> bytes:
    """Serialise a message to its msgpack map (with its ``type`` and schema version ``v``).

    Values are validated as `decode` would, so a process cannot publish what others reject.
    """
    if type(message) is Pose:  # most of the bus: the same bytes, checked without the specs
        payload = _encode_plain_pose(message)
        if payload is not None:
            return payload
    return _encode_fields(message)


def _encode_plain_pose(p: Pose) -> bytes | None:
    """A tracked or untracked pose of plain floats within their bounds, as `_encode_fields`
    encodes it; None for anything else (NaN, ints, numpy scalars, an id not seen valid yet,
    a value out of range), which `_encode_fields` checks field by field and names."""
    t, x, y, yaw = p.t, p.x, p.y, p.yaw
    if (
        type(t) is float
        and type(x) is float
        and type(y) is float
        and type(yaw) is float
        and type(p.tracked) is bool
        and type(p.body) is str
        and p.body in _VALID_IDENTS
        and 0.0 <= t <= MAX_TIME
        and -MAX_POSITION <= x <= MAX_POSITION
        and -MAX_POSITION <= y <= MAX_POSITION
        and -MAX_ANGLE <= yaw <= MAX_ANGLE
    ):
        wire = {
            "type": Pose.KIND,
            "v": SCHEMA_VERSION,
            "t": t,
            "body": p.body,
            "x": x,
            "y": y,
            "yaw": yaw,
            "tracked": p.tracked,
        }
        return msgpack.packb(wire, use_bin_type=True)
    return None


def _encode_fields(message: Message) -> bytes:
    """`encode`, every field through its checker."""
    cls = type(message)
    spec = _SPECS.get(cls)
    if spec is None:
        raise TypeError(f"not a message type: {cls.__name__}")
    out: dict[str, Any] = {"type": cls.KIND, "v": SCHEMA_VERSION}
    checked: dict[str, Any] = {}
    for name in _FIELD_NAMES[cls]:
        value = _to_wire(getattr(message, name))
        checked[name] = spec[name](value, name)
        out[name] = value
    _check_whole(cls, checked)
    return msgpack.packb(out, use_bin_type=True)


def _unpack(payload: Any) -> dict:
    if isinstance(payload, (bytes, bytearray, memoryview)):
        data = bytes(payload)
    else:
        raise DecodeError("payload", f"expected bytes, got {_type_name(payload)}")
    if len(data) > 1_000_000:
        raise DecodeError("payload", "larger than 1 MB")
    try:
        obj = msgpack.unpackb(data, raw=False, strict_map_key=True, use_list=True)
    except Exception as exc:  # noqa: BLE001 - msgpack raises many types (ExtraData, ...)
        raise DecodeError("payload", f"not a msgpack document ({type(exc).__name__})") from None
    if type(obj) is not dict:
        raise DecodeError("payload", f"expected a map, got {_type_name(obj)}")
    return obj


def decode(payload: Any, expected: type | None = None) -> Message:
    """Decode and validate one payload; ``expected`` restricts the message type.

    Raises `DecodeError` (and only `DecodeError`) naming the first invalid field.
    """
    obj = _unpack(payload)
    kind = obj.get("type")
    cls = MESSAGE_TYPES.get(kind) if type(kind) is str else None
    if cls is None:
        shown = repr(kind)[:40] if type(kind) is str else _type_name(kind)
        raise DecodeError("type", f"expected one of {', '.join(MESSAGE_TYPES)}, got {shown}")
    if expected is not None and cls is not expected:
        raise DecodeError("type", f"expected {expected.KIND!r}, got {kind!r}")
    version = obj.get("v")
    if type(version) is not int or version != SCHEMA_VERSION:
        raise DecodeError("v", f"expected schema version {SCHEMA_VERSION}, got {version!r}"[:80])
    spec = _SPECS[cls]
    values: dict[str, Any] = {}
    for name, value in obj.items():
        if name in ("type", "v"):
            continue
        check = spec.get(name)
        if check is None:
            raise DecodeError(str(name)[:40], f"unknown field for {kind}")
        values[name] = check(value, name)
    missing = _REQUIRED[cls] - values.keys()
    if missing:
        raise DecodeError(sorted(missing)[0], "missing")
    _check_whole(cls, values)
    return cls(**values)
