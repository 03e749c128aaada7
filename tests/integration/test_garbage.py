"""Bad input on the bus (issue 9): garbage on every key the system listens to, at 1 kHz per
key, while a scenario runs. No process crashes, no robot moves because of it, every
rejection is counted per key in the events, and the run stays collision- and violation-free.
"""

from __future__ import annotations

import itertools
import json
import math
import threading
import time
from collections import Counter
from pathlib import Path

import msgpack
import numpy as np
import pytest

from fleet.recording import read_recording
from fleet.report import summarize
from protocol import keys
from protocol.bus import declare_publisher, load_config, open_session, subscribe
from protocol.clock import SimClock
from protocol.messages import Clock, Event, Pose
from tests.harness import ProcessGroup, free_port, ltl_fleet_command, wait_until

pytestmark = [pytest.mark.process, pytest.mark.slow]

NS = "fleet"
ROBOTS = ("rosie0", "rosie1")
RATE = 1000.0  # [Hz] per key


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
            {"t": now + 1e5 * (1.0 + float(rng.random()))},  # forged, never a steady stream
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
        self._clock_sub.undeclare()
        for p in self._pubs.values():
            p.undeclare()
        self.session.close()


def test_garbage_flood_changes_nothing(procs: ProcessGroup, tmp_path: Path) -> None:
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
    procs.start(
        "sim", [*cli, "sim", "--scenario", "exp1_local", "--duration", "25", "--speed", "2", *bus]
    )
    targets = [(keys.mocap(NS, r), "pose") for r in ROBOTS]
    targets += [(keys.cmd_vel(NS, r), "twist") for r in ROBOTS]
    targets += [(keys.teleop(NS, r), "teleop") for r in ROBOTS]
    targets += [(keys.state(NS, r), "state") for r in ROBOTS]
    targets += [(keys.clock(NS), "clock"), (keys.estop(NS), "estop")]
    flood = Flood(endpoint, targets)
    try:
        assert wait_until(lambda: flood.now >= 2.0, 60), procs.describe()
        flood.start()
        # Stop the flood while everyone still listens (the sim runs to t = 25), so every
        # message sent had a listener to count it.
        assert wait_until(lambda: flood.now >= 22.0, 90), procs.describe()
    finally:
        flood.stop()
    assert wait_until(lambda: procs.procs["sim"].poll() is not None, 90), procs.describe()
    for name in ("router", "recorder", *ROBOTS):
        assert procs.procs[name].poll() is None, f"{name} crashed\n{procs.describe()}"
    assert procs.procs["sim"].returncode == 0, procs.describe()
    for r in ROBOTS:
        assert procs.stop(r) == 0
    assert procs.stop("recorder", timeout=60) == 0

    rec = read_recording(recording)
    summary = summarize(rec)
    assert summary["collisions"] == 0
    assert all(r["violations"] == 0 for r in summary["robots"].values())
    for rid, goals in (("rosie0", ("R8", "R20")), ("rosie1", ("R17", "R21"))):
        assert all(summary["robots"][rid]["visits"].get(g, 0) >= 1 for g in goals), summary

    # Every garbage key's rejections are counted in the reject events, by whoever listens.
    counted: Counter[str] = Counter()
    for s in rec.of_kind(Event):
        if s.message.kind == "reject":
            counted[s.message.data["key"]] += s.message.data["count"]
    report = {key: {"sent": flood.sent[key], "rejected": counted.get(key, 0)} for key, _ in targets}
    print("\ngarbage per key:", json.dumps(report, indent=1))
    for key, _ in targets:
        assert counted.get(key, 0) > 0, (key, report)
    # The simulator is the only listener of cmd_vel: it rejected (nearly) everything sent.
    for r in ROBOTS:
        key = keys.cmd_vel(NS, r)
        assert counted[key] >= 0.95 * flood.sent[key], report[key]
    # No robot moved because of it: poses only ever change as the robots' own commands
    # allow (never faster than the base can go), and no garbage command was applied.
    for r in ROBOTS:
        poses = [
            s.message for s in rec.of_kind(Pose)
            if s.key == keys.mocap(NS, r) and s.message.body == r and s.message.tracked
            and 0.0 < s.message.t <= 26.0  # the simulator's, not the flood's forged ones
        ]  # fmt: skip
        top = max(
            math.hypot(b.x - a.x, b.y - a.y) / (b.t - a.t)
            for a, b in itertools.pairwise(poses)
            if b.t > a.t
        )
        assert top <= 0.35 * math.sqrt(2) + 1e-6, (r, top)
