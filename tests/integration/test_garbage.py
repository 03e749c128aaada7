"""Bad input on the bus (issues 9 and 13): garbage on every key the system listens to, at
1 kHz per key, for 10 s of a running scenario, from a process of its own. No process
crashes, no robot moves because of it, every rejection is counted per key in the events,
the run stays collision- and violation-free, and the summary of the recording holds only
the run's own figures.

What is asserted is what the bus promises, not what an idle machine delivers: on keys whose
QoS is reliable and blocking (clock, e-stop) every garbage sample reaches every listener
whose link holds, so each such listener's rejections equal what a listener of the test's own
received (Zenoh's reliability is per link: a link closed because its lease ran out, which a
2-core machine with two busy processes besides the flood does to some, loses what was in
flight; every process then sees the listener's tokens go, and the test says which); on keys whose
QoS drops under congestion (poses, commands, teleop, states) an overloaded machine loses
samples anywhere on the way, so there every listener rejected some and nothing that arrived
moved anything. The robots may be starved during the flood (they then stop: safely); after
it they must visit their goals within a deadline derived from their plans.
"""

from __future__ import annotations

import itertools
import json
import math
import multiprocessing
import threading
import time
from collections import Counter
from pathlib import Path

import msgpack
import numpy as np
import pytest
import zenoh

from fleet.provenance import Provenance
from fleet.recording import read_recording
from fleet.report import summarize
from protocol import keys
from protocol.bus import (
    SampleQueue,
    declare_publisher,
    load_config,
    open_session,
    subscribe,
    watch_liveliness,
)
from protocol.clock import SimClock
from protocol.messages import Clock, DecodeError, Event, Pose, decode
from protocol.scenario import load_scenario
from tests.harness import (
    ProcessGroup,
    RegionWatch,
    free_port,
    goal_deadline,
    ltl_fleet_command,
    wait_until,
)

pytestmark = [pytest.mark.process, pytest.mark.slow]

NS = "fleet"
ROBOTS = ("rosie0", "rosie1")
RATE = 1000.0  # [Hz] per key
FLOOD = (2.0, 12.0)  # [s of sim time] the flood's window


def _garbage(kind: str, key: str, k: int, rng: np.random.Generator, now: float) -> bytes:
    """One bad payload for ``key``; ``k`` cycles through the flavours."""
    flavour = k % 6
    parsed = keys.parse(key)
    if flavour == 0:
        return rng.bytes(int(rng.integers(0, 64)))  # random bytes
    if flavour == 1:  # wrong types
        return msgpack.packb({"type": kind, "v": 1, "t": "now", "x": [1], "vx": {}, "robot": 7})
    other = "rosie1" if parsed.ident == "rosie0" else "rosie0"
    if kind == "twist":
        base = {"type": "twist", "v": 1, "t": now, "seq": k, "robot": parsed.ident,
                "vx": 0.3, "vy": 0.0, "w": 0.0, "source": "auto"}  # fmt: skip
        variants = [
            {"vx": float("nan")},  # NaN velocity
            {"vx": 250.0},  # absurd magnitude
            {"t": max(now - 50.0, 0.0)},  # stale
            {"t": now + 500.0},  # future
            {"robot": other},  # another robot's id
        ]
    elif kind == "pose":
        base = {"type": "pose", "v": 1, "t": now, "body": parsed.ident,
                "x": 1.0, "y": 1.0, "yaw": 0.0, "tracked": True}  # fmt: skip
        variants = [
            {"x": float("nan")},
            {"x": 1e9},
            {"t": now + 500.0},
            {"body": other},
            {"yaw": float("inf")},
        ]
    elif kind == "mocap_frame":
        base = {"type": "mocap_frame", "v": 1, "t": now, "bodies": list(ROBOTS),
                "x": [1.0, 2.0], "y": [1.0, 1.0], "yaw": [0.0, 0.0],
                "tracked": [True, True]}  # fmt: skip
        variants = [
            {"x": [float("nan"), 2.0]},  # NaN of a tracked body
            {"y": [1.0]},  # a column one short
            {"t": now + 500.0},  # future
            {"bodies": ["rosie0", "rosie0"]},  # one body twice
            {"yaw": [float("inf"), 0.0]},
        ]
    elif kind == "teleop":
        base = {"type": "teleop", "v": 1, "t": now, "seq": k, "robot": parsed.ident,
                "vx": 0.4, "vy": 0.0, "w": 0.0, "deadman": True}  # fmt: skip
        variants = [
            {"vx": float("nan")},
            {"w": 99.0},
            {"robot": other},
            {"deadman": "yes"},
            {"t": -1.0},
        ]
    elif kind == "state":
        base = {"type": "state", "v": 1, "t": now, "seq": k, "robot": parsed.ident, "x": 0.0,
                "y": 0.0, "yaw": 0.0, "region": "R15", "mode": "navigate",
                "priority": 0}  # fmt: skip
        variants = [
            {"x": float("nan")},
            {"robot": other},
            {"mode": "dance"},
            {"priority": -3},
            {"trajectory": [[1]]},
        ]
    elif kind == "clock":
        base = {"type": "clock", "v": 1, "t": now, "speed": 1.0}
        variants = [
            # Forged jumps, each 100 s past the previous one: never a continuation, which a
            # clock believes only when the message after a jump confirms it (SimClock.feed).
            {"t": now + 1e5 + 100.0 * k},
            {"speed": 0.0},
            {"t": float("nan")},
            {"speed": 1e9},
            {"t": -5.0},
        ]
    else:  # estop: never a well-formed engage or release (those are operator commands)
        base = {"type": "estop", "v": 1, "t": now, "engaged": True, "source": "operator"}
        variants = [
            {"engaged": "maybe"},
            {"source": "a/b"},
            {"t": float("nan")},
            {"reason": 5},
            {"engaged": None},
        ]
    return msgpack.packb({**base, **variants[(k // 6 + flavour) % len(variants)]})


class Flood:
    """Publishes garbage on every key at `RATE` per key from one thread."""

    def __init__(self, endpoint: str, targets: list[tuple[str, str]]) -> None:
        self.session = open_session(load_config(connect=[endpoint], identity="operator"))
        self.targets = targets
        self.sent: Counter[str] = Counter()
        self.now = 0.0
        self._pubs = {key: declare_publisher(self.session, key) for key, _ in targets}
        self._clock = SimClock()
        self._clock_sub = subscribe(self.session, keys.clock(NS), self._on_clock, Clock)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _on_clock(self, key: str, msg: Clock) -> None:
        # Follow the simulator's clock, not the flood's own forged ones.
        if self._clock.feed(msg.t, msg.speed):
            self.now = msg.t

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        rng = np.random.default_rng(7)
        k = 0
        period = 1.0 / RATE
        next_t = time.perf_counter()
        while not self._stop.is_set():
            for key, kind in self.targets:
                self._pubs[key].put(_garbage(kind, key, k, rng, self.now))
                self.sent[key] += 1
            k += 1
            next_t += period
            time_now = time.perf_counter()
            if next_t > time_now:
                self._stop.wait(next_t - time_now)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)

    def close(self) -> None:
        self._clock_sub.undeclare()
        for p in self._pubs.values():
            p.undeclare()
        self.session.close()


def _flood_process(endpoint: str, targets: list[tuple[str, str]], result) -> None:
    """The flood, in a process of its own (so the test's listeners do not share its
    interpreter): waits for sim time `FLOOD`[0], floods until `FLOOD`[1], then puts
    ``(sent per key, sim time at the end)`` on ``result``; ``None`` if the clock never got
    there."""
    flood = Flood(endpoint, targets)
    try:
        if not wait_until(lambda: flood.now >= FLOOD[0], 60):
            result.put(None)
            return
        flood.start()
        reached = wait_until(lambda: flood.now >= FLOOD[1], 120)
        flood.stop()
        result.put((dict(flood.sent), flood.now) if reached else None)
    finally:
        flood.close()  # what its session still queued is lost: for everyone alike


class GarbageCount:
    """The test's own listener of the reliable keys, in a session of its own: counts the
    garbage that reached it, judged as the agents judge it (an e-stop that does not decode;
    a clock that does not decode or is no continuation of the simulator's)."""

    def __init__(self, endpoint: str) -> None:
        self.session = open_session(load_config(connect=[endpoint], identity="operator"))
        self.garbage: Counter[str] = Counter()
        self.clock = SimClock()
        self._lock = threading.Lock()
        self.reported: Counter[tuple[str, str]] = Counter()
        """(listener's event key, garbage key) -> rejections it has reported so far"""
        self.links_lost: set[str] = set()
        """listeners (event keys) whose link to the router dropped while we watched, and
        "test" if ours did: a dropped link loses what was in flight, reliable or not (an
        overloaded process that reads its link too late for the lease is cut off)"""
        self._alive = watch_liveliness(self.session, NS, self._on_alive)
        self._links = self.session.info.declare_transport_events_listener(self._on_transport)
        self._subs = [
            SampleQueue(self.session, keys.estop(NS), self._on_estop),
            SampleQueue(self.session, keys.clock(NS), self._on_clock),
            SampleQueue(self.session, f"{NS}/robot/*/event", self._on_event),
            SampleQueue(self.session, keys.node_event(NS, "sim", "sim"), self._on_event),
        ]

    def _on_event(self, sample) -> None:
        try:
            msg = decode(sample.payload.to_bytes(), Event)
        except DecodeError:
            return  # the flood's own garbage on event keys
        if msg.kind == "reject" and isinstance(msg.data.get("key"), str):
            with self._lock:
                self.reported[(str(sample.key_expr), msg.data["key"])] += msg.data["count"]

    def _on_alive(self, role: str, ident: str, alive: bool) -> None:
        if not alive:  # the router dropped the process's tokens: its link is gone
            key = keys.event(NS, ident) if role == "agent" else keys.node_event(NS, role, ident)
            with self._lock:
                self.links_lost.add(key)

    def _on_transport(self, event) -> None:
        if event.kind == zenoh.SampleKind.DELETE:
            with self._lock:
                self.links_lost.add("test")

    def held(self, listener: str) -> bool:
        """Whether the listener's link and ours both held all along."""
        with self._lock:
            return not {listener, "test"} & self.links_lost

    def caught_up(self, listeners: list[str], key: str) -> bool:
        """Whether every listener whose link held has reported as many rejections on ``key``
        as reached us (they report once a second: the last report comes after the flood)."""
        held = [lst for lst in listeners if self.held(lst)]
        with self._lock:
            return all(self.reported[(lst, key)] >= self.garbage[key] for lst in held)

    def _on_estop(self, sample) -> None:
        with self._lock:
            self.garbage[str(sample.key_expr)] += 1  # no genuine e-stop in this run

    def _on_clock(self, sample) -> None:
        try:
            msg = decode(sample.payload.to_bytes(), Clock)
            genuine = self.clock.feed(msg.t, msg.speed)
        except DecodeError:
            genuine = False
        if not genuine:
            with self._lock:
                self.garbage[str(sample.key_expr)] += 1

    def close(self) -> None:
        for sub in (*self._subs, self._alive, self._links):
            sub.undeclare()
        self.session.close()


def _listener_rejections(rec) -> dict[str, Counter[str]]:
    """Rejections per listener (an event key: an agent's, or a node's) per garbage key."""
    out: dict[str, Counter[str]] = {}
    for s in rec.of_kind(Event):
        if s.message.kind == "reject":
            out.setdefault(s.key, Counter())[s.message.data["key"]] += s.message.data["count"]
    return out


def test_garbage_flood_changes_nothing(procs: ProcessGroup, tmp_path: Path) -> None:
    scenario = load_scenario("exp1_local")
    goals = {"rosie0": ("R8", "R20"), "rosie1": ("R17", "R21")}
    # After the flood: every goal within its plan's deadline (simulated time, derived from
    # the scenario); the simulator is stopped as soon as they are visited.
    deadline = max(goal_deadline(scenario, r) for r in ROBOTS)
    duration = FLOOD[1] + deadline
    cli = ltl_fleet_command()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    bus = ["--connect", endpoint]
    recording = tmp_path / "run.mcap"
    procs.start("router", [*cli, "router", "--listen", endpoint])
    assert procs.wait_for_output("router", "router listening", 30), procs.describe()
    procs.start(
        "recorder", [*cli, "record", "--scenario", "exp1_local", "-o", str(recording), *bus]
    )
    assert procs.wait_for_output("recorder", "recording", 30), procs.describe()
    for r in ROBOTS:
        procs.start(r, [*cli, "agent", "--scenario", "exp1_local", "--robot", r, *bus])
    sim = ["sim", "--scenario", "exp1_local", "--duration", str(duration), "--speed", "2"]
    procs.start("sim", [*cli, *sim, *bus])
    targets = [(keys.mocap(NS, r), "pose") for r in ROBOTS]
    targets += [(keys.mocap_frame(NS), "mocap_frame")]
    targets += [(keys.cmd_vel(NS, r), "twist") for r in ROBOTS]
    targets += [(keys.teleop(NS, r), "teleop") for r in ROBOTS]
    targets += [(keys.state(NS, r), "state") for r in ROBOTS]
    reliable = [(keys.clock(NS), "clock"), (keys.estop(NS), "estop")]
    targets += reliable
    count = GarbageCount(endpoint)
    watch = RegionWatch(endpoint, scenario)
    context = multiprocessing.get_context("spawn")
    result = context.Queue()
    flood = context.Process(target=_flood_process, args=(endpoint, targets, result), daemon=True)
    flood.start()
    try:
        outcome = result.get(timeout=240)
        assert outcome is not None, (
            f"the simulator's clock never passed the flood\n{procs.describe()}"
        )
        sent, after = outcome
        flood.join(30)

        def served() -> bool:
            return all(watch.visited(r, g, since=after) for r, g in goals.items())

        assert wait_until(served, 300), (watch.entries, procs.describe())
        assert procs.procs["sim"].poll() is None, f"sim ended first\n{procs.describe()}"
        # Before the simulator stops: every listener's last report of the reliable keys is
        # out (on a busy machine a listener works through its queue after the flood ends).
        sim_key, agent_keys = keys.node_event(NS, "sim", "sim"), [keys.event(NS, r) for r in ROBOTS]
        # A listener that lost reliable samples never catches up.
        estop_key, clock_key = keys.estop(NS), keys.clock(NS)
        caught_up = wait_until(lambda: count.caught_up([*agent_keys, sim_key], estop_key), 60)
        assert caught_up, (count.garbage, count.reported)
        caught_up = wait_until(lambda: count.caught_up(agent_keys, clock_key), 60)
        assert caught_up, (count.garbage, count.reported)
    finally:
        if flood.is_alive():
            flood.terminate()
        flood.join(10)
        count.close()
        watch.close()
    for name in ("router", "recorder", *ROBOTS):
        assert procs.procs[name].poll() is None, f"{name} crashed\n{procs.describe()}"
    assert procs.stop("sim") == 0, procs.describe()
    for r in ROBOTS:
        assert procs.stop(r) == 0
    assert procs.stop("recorder", timeout=60) == 0

    rec = read_recording(recording)
    summary = summarize(rec)
    assert summary["collisions"] == 0
    assert all(r["violations"] == 0 for r in summary["robots"].values())
    # The summary is the run's own: its duration is the simulator's clock (not the forged
    # clocks 10^5 s ahead), its distances are between the real robots.
    sim_clock = max(s.message.t for s in rec.of_kind(Clock) if s.message.t < 1e4)
    assert summary["duration"] == pytest.approx(sim_clock, abs=0.1), summary
    assert summary["min_distance"]["robot_robot"] > 2 * scenario.robots[0].params.radius

    listeners = _listener_rejections(rec)
    sim_key = keys.node_event(NS, "sim", "sim")
    agent_keys = [keys.event(NS, r) for r in ROBOTS]
    report = {
        key: {"sent": sent.get(key, 0), "reached the test": count.garbage.get(key)}
        | {listener: counts.get(key, 0) for listener, counts in listeners.items()}
        for key, _ in targets
    }
    print("\ngarbage per key:", json.dumps(report, indent=1))
    # Reliable, blocking keys: every listener whose link held rejected exactly the garbage
    # that reached the test's own listener (none is lost on the way, and every one is
    # refused), as it reported live; one whose link dropped (every process saw its tokens
    # go) lost what was in flight and rejected what reached it.
    print("links lost:", sorted(count.links_lost))
    assert count.garbage[clock_key] > 0 and count.garbage[estop_key] > 0, report
    for key, of in ((estop_key, [*agent_keys, sim_key]), (clock_key, agent_keys)):
        for listener in of:
            live = count.reported[(listener, key)]
            if count.held(listener):
                assert live == count.garbage[key], (listener, key, count.reported, report)
            else:
                assert 0 < live <= count.garbage[key] or "test" in count.links_lost, report
            if "test" not in count.links_lost:  # the recording holds no report we missed
                assert listeners[listener][key] <= live, (listener, key, report)
    # Keys that drop under congestion: some garbage reached and was rejected by every
    # listener (how much depends on the machine; the agents read the poses from the frames,
    # the per-body poses only until the first frame) ...
    frame_key = keys.mocap_frame(NS)
    assert all(listeners[a][frame_key] > 0 for a in agent_keys), (frame_key, report)
    for r in ROBOTS:
        for key in (keys.state(NS, r),):
            assert all(listeners[a][key] > 0 for a in agent_keys), (key, report)
        assert listeners[keys.event(NS, r)][keys.teleop(NS, r)] > 0, report
        assert listeners[sim_key][keys.cmd_vel(NS, r)] > 0, report
    # ... and none of what arrived moved anything: no e-stop was obeyed, no teleop taken,
    # no robot went faster than its base can, and every pose the summary believed was the
    # simulator's.
    assert not [e for e in rec.of_kind(Event) if e.message.kind in ("estop", "hil")]
    believe = Provenance(scenario)
    for r in ROBOTS:
        poses = [
            s.message for s in rec.samples
            if isinstance(s.message, Pose) and s.message.body == r and s.message.tracked
            and believe.believe(s.key, s.message, s.t)
        ]  # fmt: skip
        top = max(
            math.hypot(b.x - a.x, b.y - a.y) / (b.t - a.t)
            for a, b in itertools.pairwise(poses)
            if b.t > a.t
        )
        assert top <= 0.35 * math.sqrt(2) + 1e-6, (r, top)
