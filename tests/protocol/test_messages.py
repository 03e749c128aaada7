"""Message codec: every kind round-trips; the decoders raise only DecodeError on anything."""

from __future__ import annotations

import contextlib
import math
from dataclasses import fields, replace

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol.messages import (
    MESSAGE_TYPES,
    SCHEMA_VERSION,
    Clock,
    DecodeError,
    EStop,
    Event,
    MocapFrame,
    Plan,
    Pose,
    RobotState,
    TeamStatus,
    Teleop,
    Twist,
    _encode_fields,
    decode,
    encode,
)

EXAMPLES = [
    Pose(t=12.5, body="rosie0", x=-1.25, y=0.5, yaw=math.pi / 2, tracked=True),
    Pose(t=3.0, body="human0", x=math.nan, y=math.nan, yaw=math.nan, tracked=False),
    Twist(t=1.0, seq=7, robot="rosie1", vx=0.35, vy=-0.1, w=0.2, source="mixed"),
    RobotState(
        t=2.0,
        seq=3,
        robot="rosie0",
        x=0.1,
        y=-0.2,
        yaw=0.0,
        region="R15",
        mode="navigate",
        priority=1,
        trajectory=((2.0, 0.1, -0.2), (2.1, 0.13, -0.2)),
    ),
    Plan(
        t=0.5,
        robot="rosie0",
        prefix=("R8", "R14", "R20", "R14"),
        suffix=("R8", "R14", "R20", "R14"),
        action="goto_R8",
        buchi=(0, 2),
        replans=1,
        cost=41.0,
    ),
    Teleop(t=4.0, seq=100, robot="rosie1", vx=0.5, vy=0.0, w=-0.8, deadman=True),
    Event(t=5.0, source="rosie0", kind="replan", data={"latency_ms": 3.5, "regions": ("R8", "R9")}),
    EStop(t=6.0, engaged=True, source="operator", reason="button"),
    Clock(t=7.25, speed=4.0),
    TeamStatus(t=8.0, robot="rosie2", available=False, reason="stuck", subtasks=("GFR3",)),
    MocapFrame(
        t=9.0,
        bodies=("rosie0", "rosie1", "human0"),
        x=(0.1, -1.0, 2.5),
        y=(0.2, 2.0, -0.5),
        yaw=(0.0, 1.0, -3.0),
        tracked=(True, True, False),
    ),
]
FRAME = EXAMPLES[-1]


def _same(a: object, b: object) -> bool:
    """Equality that treats NaN as equal to NaN (untracked poses)."""
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, float) and math.isnan(x):
            if not (isinstance(y, float) and math.isnan(y)):
                return False
        elif x != y:
            return False
    return type(a) is type(b)


@pytest.mark.parametrize("message", EXAMPLES, ids=lambda m: f"{type(m).__name__}")
def test_every_kind_round_trips(message: object) -> None:
    payload = encode(message)
    assert _same(decode(payload), message)
    assert _same(decode(payload, type(message)), message)
    raw = msgpack.unpackb(payload)
    assert raw["type"] == type(message).KIND and raw["v"] == SCHEMA_VERSION


def test_every_message_type_has_an_example() -> None:
    assert {type(m) for m in EXAMPLES} == set(MESSAGE_TYPES.values())


def test_wrong_expected_type_is_named() -> None:
    with pytest.raises(DecodeError) as err:
        decode(encode(EXAMPLES[0]), Twist)
    assert err.value.field == "type"


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda m: m.update(vx=float("nan")), "vx"),
        (lambda m: m.update(vx=float("inf")), "vx"),
        (lambda m: m.update(vx=40.0), "vx"),  # absurd magnitude
        (lambda m: m.update(w="fast"), "w"),
        (lambda m: m.update(seq=-1), "seq"),
        (lambda m: m.update(seq=True), "seq"),
        (lambda m: m.update(robot="rosie/1"), "robot"),
        (lambda m: m.update(robot="*"), "robot"),
        (lambda m: m.update(source="joystick"), "source"),
        (lambda m: m.update(extra=1), "extra"),
        (lambda m: m.pop("vy"), "vy"),
        (lambda m: m.update(v=SCHEMA_VERSION + 1), "v"),
        (lambda m: m.update(type="bogus"), "type"),
        (lambda m: m.update(t=-1.0), "t"),
    ],
)
def test_invalid_twist_fields_are_named(mutate, field: str) -> None:
    raw = msgpack.unpackb(encode(EXAMPLES[2]))
    mutate(raw)
    with pytest.raises(DecodeError) as err:
        decode(msgpack.packb(raw))
    assert err.value.field == field


def test_nan_pose_only_when_untracked() -> None:
    raw = msgpack.unpackb(encode(EXAMPLES[0]))
    raw["x"] = float("nan")
    with pytest.raises(DecodeError) as err:
        decode(msgpack.packb(raw))
    assert err.value.field == "x"
    raw["tracked"] = False
    assert math.isnan(decode(msgpack.packb(raw)).x)


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda m: m.update(x=[0.1, -1.0]), "x"),  # one short: names the column
        (lambda m: m.update(tracked=[True, True]), "tracked"),
        (lambda m: m.update(bodies=["rosie0", "rosie0", "human0"]), "bodies[1]"),
        (lambda m: m.update(bodies=["rosie0", "a/b", "human0"]), "bodies[1]"),
        (lambda m: m.update(bodies=["rosie0", 7, "human0"]), "bodies[1]"),
        (lambda m: m.update(y=[0.2, float("nan"), 1.0]), "y[1]"),  # NaN of a tracked body
        (lambda m: m.update(yaw=[0.0, float("inf"), 1.0]), "yaw[1]"),
        (lambda m: m.update(x=[0.1, 1e9, 1.0]), "x[1]"),
        (lambda m: m.update(x=[0.1, True, 1.0]), "x[1]"),
        (lambda m: m.update(x=[0.1, "1", 1.0]), "x[1]"),
        (lambda m: m.update(tracked=[True, 1, False]), "tracked[1]"),
        (lambda m: m.update(x="0.1"), "x"),
        (lambda m: m.update(bodies=[f"b{i}" for i in range(1001)]), "bodies"),
        (lambda m: m.pop("yaw"), "yaw"),
    ],
)
def test_invalid_frame_fields_are_named(mutate, field: str) -> None:
    raw = msgpack.unpackb(encode(FRAME))
    mutate(raw)
    with pytest.raises(DecodeError) as err:
        decode(msgpack.packb(raw))
    assert err.value.field == field, err.value


def test_frame_nan_only_for_untracked_bodies_and_its_poses() -> None:
    raw = msgpack.unpackb(encode(FRAME))
    raw["x"][2] = float("nan")  # human0 is untracked
    frame = decode(msgpack.packb(raw), MocapFrame)
    assert math.isnan(frame.x[2])
    poses = frame.poses()
    assert [p.body for p in poses] == ["rosie0", "rosie1", "human0"]
    assert poses[1] == Pose(9.0, "rosie1", -1.0, 2.0, 1.0, True)
    assert not poses[2].tracked
    with pytest.raises(DecodeError) as err:
        encode(replace(FRAME, tracked=(True, True, True), x=(0.1, -1.0, float("nan"))))
    assert err.value.field == "x[2]"


def test_encode_refuses_what_decode_would_reject() -> None:
    with pytest.raises(DecodeError):
        encode(replace(EXAMPLES[2], vx=float("nan")))


_pose_values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-2e4, max_value=2e4),
    st.integers(min_value=-(10**5), max_value=10**5),
    st.sampled_from([0.0, -0.0, 1e4, -1e4, 100.0, -100.0, 1e10, 1e10 + 1e-3, -1e-300]),
    st.none(),
)


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    t=_pose_values,
    x=_pose_values,
    y=_pose_values,
    yaw=_pose_values,
    tracked=st.one_of(st.booleans(), st.integers(0, 1)),
    body=st.sampled_from(["rosie0", "human0", "never_seen_before", "a/b", "", 7]),
)
def test_a_pose_encodes_as_field_by_field(t, x, y, yaw, tracked, body) -> None:
    """`encode`'s shortcut for plain poses gives the bytes of the checked path, and refuses
    what it refuses with the same error (`_encode_fields` names the field)."""
    pose = Pose(t=t, body=body, x=x, y=y, yaw=yaw, tracked=tracked)
    try:
        expected = _encode_fields(pose)
    except DecodeError as exc:
        with pytest.raises(DecodeError) as err:
            encode(pose)
        assert (err.value.field, str(err.value)) == (exc.field, str(exc))
        return
    assert encode(pose) == expected
    assert decode(expected) == pose or any(v != v for v in (x, y, yaw))


def test_a_frame_decodes_to_an_equal_frame() -> None:
    """The lockstep runner records a frame as it is, without decoding its own encoding."""
    poses = [EXAMPLES[0], replace(EXAMPLES[0], body="rosie1", x=3, tracked=False)]
    frame = MocapFrame.of(4.0, poses)
    assert decode(encode(frame)) == frame


# -- property tests: random bytes and random maps never raise anything but DecodeError ------

_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**64), max_value=2**64 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20),
    st.binary(max_size=20),
)
_values = st.recursive(
    _scalars,
    lambda children: st.one_of(
        st.lists(children, max_size=5), st.dictionaries(st.text(max_size=8), children, max_size=5)
    ),
    max_leaves=20,
)
_field_names = st.sampled_from(
    sorted({f.name for cls in MESSAGE_TYPES.values() for f in fields(cls)} | {"type", "v", "zzz"})
)


@st.composite
def _message_maps(draw: st.DrawFn) -> dict:
    """A map that looks like a message: a real kind and version most of the time, then a mix
    of real fields with good values, real fields with random values, missing and extra ones."""
    cls = draw(st.sampled_from(list(MESSAGE_TYPES.values())))
    example = next(m for m in EXAMPLES if type(m) is cls)
    base = msgpack.unpackb(encode(example))
    for name in draw(st.lists(_field_names, max_size=6)):
        if draw(st.booleans()):
            base[name] = draw(_values)
        else:
            base.pop(name, None)
    return base


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=256))
def test_random_bytes_raise_only_decode_error(payload: bytes) -> None:
    with contextlib.suppress(DecodeError):
        decode(payload)


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_message_maps(), st.sampled_from([None, *MESSAGE_TYPES.values()]))
def test_random_maps_raise_only_decode_error(document: dict, expected: type | None) -> None:
    try:
        payload = msgpack.packb(document, use_bin_type=True)
    except (OverflowError, ValueError, TypeError):
        return  # not representable in msgpack at all
    try:
        message = decode(payload, expected)
    except DecodeError as exc:
        assert exc.field  # always names what was wrong
        return
    # Whatever decodes is a valid message: it encodes again and round-trips.
    assert _same(decode(encode(message)), message)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.text(max_size=10), _values, max_size=8))
def test_arbitrary_maps_raise_only_decode_error(document: dict) -> None:
    try:
        payload = msgpack.packb(document, use_bin_type=True)
    except (OverflowError, ValueError, TypeError):
        return
    with contextlib.suppress(DecodeError):
        decode(payload)


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"\xc1",
        b"\x92\x01\x02",
        b"\xdd\xff\xff\xff\xff",
        msgpack.packb({1: 2}),
        b"x" * 2_000_000,
    ],
)
def test_pathological_payloads(payload: bytes) -> None:
    with pytest.raises(DecodeError) as err:
        decode(payload)
    assert err.value.field in ("payload", "type")


def test_non_bytes_payload() -> None:
    with pytest.raises(DecodeError):
        decode("not bytes")  # type: ignore[arg-type]
