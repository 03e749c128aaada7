"""The HEBI bridge on hebi-py's own imitation group: what reaches the wheels, the watchdog
and the e-stop per send tick, then over a real Zenoh router, calibration, and the CLI."""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import subprocess
import sys
import threading
import time
import uuid

import numpy as np
import pytest
import zenoh

from fleet import estop_command
from fleet.cli import main as cli_main
from hebi_bridge.calibration import SpinPlan
from hebi_bridge.node import BaseBridge, HebiConfig, run
from hebi_bridge.wheels import WHEEL_ANGLES
from protocol import keys
from protocol.bus import declare_publisher, publish
from protocol.clock import ManualClock
from protocol.messages import EStop, Pose, Twist
from tests.bridges.loopback_bus import client_config

with contextlib.redirect_stdout(io.StringIO()):  # hebi-py prints notes on import
    import hebi
    from hebi.util import create_imitation_group

r, R = 0.0762, 0.220
PERIOD = 0.01  # [s] at the default 100 Hz


def formula(vx: float, vy: float, w: float) -> np.ndarray:
    """omega_i = (sin(theta_i) vx - cos(theta_i) vy - R w) / r, theta = -60, +60, 180 deg."""
    return np.array([(math.sin(t) * vx - math.cos(t) * vy - R * w) / r for t in WHEEL_ANGLES])


def sent(group) -> np.ndarray:
    """The wheel velocities the imitation group was last commanded (its feedback mirrors them)."""
    group.send_feedback_request()
    fbk = group.get_next_feedback(timeout_ms=200)
    assert fbk is not None
    return np.array(fbk.velocity, dtype=float)


@pytest.fixture
def group():
    g = create_imitation_group(3)
    try:
        yield g
    finally:
        g.clear_feedback_handlers()


def make_bridge(group, **overrides) -> tuple[BaseBridge, ManualClock]:
    config = HebiConfig(namespace="t", robot="rosie0", v_max=1.0, w_max=2.0, **overrides)
    clock = ManualClock(100.0)
    return BaseBridge(config, group, clock), clock


def drive(bridge: BaseBridge, t: float, vx: float, vy: float, w: float, seq: int = 0) -> None:
    assert bridge.on_twist(Twist(t, seq, "rosie0", vx, vy, w), arrival=t) is None
    bridge.tick(t)


@pytest.mark.parametrize(
    "twist", [(0.3, 0.0, 0.0), (0.0, 0.25, 0.0), (0.0, 0.0, 0.35), (-0.1, 0.2, -0.3)]
)
def test_wheel_velocities_match_the_formula_and_invert(group, twist):
    bridge, _ = make_bridge(group)
    drive(bridge, 100.0, *twist)
    wheels = sent(group)
    assert wheels == pytest.approx(formula(*twist), abs=1e-5)  # float32 on the wire
    assert bridge.config.geometry.forward(wheels) == pytest.approx(twist, abs=1e-5)
    assert group.command_lifetime == 100  # [ms]: the base stops alone if we die


def test_saturation_scales_all_wheels_and_keeps_the_direction(group):
    bridge, _ = make_bridge(group, wheel_limit=3.0)
    drive(bridge, 100.0, 0.4, 0.3, 0.5)
    wheels = sent(group)
    assert np.max(np.abs(wheels)) == pytest.approx(3.0, abs=1e-5)
    executed = np.array(bridge.config.geometry.forward(wheels))
    commanded = np.array([0.4, 0.3, 0.5])
    scale = executed[0] / commanded[0]
    assert 0.0 < scale < 1.0
    assert executed == pytest.approx(commanded * scale, abs=1e-5)
    assert bridge.last.command.scale == pytest.approx(scale, abs=1e-5)


def test_twist_limits_of_the_scenario_apply(group):
    config = HebiConfig(namespace="t", robot="rosie0", v_max=0.1, w_max=0.35)
    bridge = BaseBridge(config, group, ManualClock(100.0))
    drive(bridge, 100.0, 0.3, 0.0, 0.0)
    assert config.geometry.forward(sent(group)) == pytest.approx((0.1, 0.0, 0.0), abs=1e-5)


def test_stale_command_gives_zero_within_one_period(group):
    bridge, _ = make_bridge(group)
    assert bridge.on_twist(Twist(100.0, 1, "rosie0", 0.2, 0.0, 0.0), arrival=100.0) is None
    first_zero = None
    for k in range(1, 50):
        t = 100.0 + k * PERIOD
        bridge.tick(t)
        if not np.any(sent(group)):
            first_zero = t
            break
        assert t - 100.0 <= 0.3 + 1e-9, "moving on a command older than 0.3 s"
    assert first_zero is not None
    assert first_zero - 100.0 <= 0.3 + PERIOD + 1e-9


def test_estop_gives_zero_at_once_and_resumes_only_after_release(group):
    bridge, _ = make_bridge(group)
    t = 100.0
    for k in range(10):
        drive(bridge, t + k * PERIOD, 0.2, 0.0, 0.0, seq=k)
    assert np.any(sent(group))
    assert bridge.on_estop(EStop(t + 0.095, True, "operator", "test"), arrival=t + 0.095)
    assert not np.any(sent(group)), "e-stop must zero the wheels before the next tick"
    for k in range(10, 20):  # commands keep coming while engaged
        drive(bridge, t + k * PERIOD, 0.2, 0.0, 0.0, seq=k)
        assert not np.any(sent(group))
    bridge.on_estop(EStop(t + 0.2, False, "operator"), arrival=t + 0.2)
    bridge.tick(t + 0.205)
    assert not np.any(sent(group)), "a release alone must not restart the base"
    drive(bridge, t + 0.21, 0.2, 0.0, 0.0, seq=21)
    assert sent(group) == pytest.approx(formula(0.2, 0.0, 0.0), abs=1e-5)


def test_closing_zeroes_the_wheels_and_feedback_arrives(group):
    bridge, _ = make_bridge(group)
    drive(bridge, 100.0, 0.2, 0.1, 0.0)
    deadline = time.monotonic() + 2.0
    while bridge.feedback() is None or not any(bridge.feedback().velocity):
        assert time.monotonic() < deadline, "no wheel feedback from the imitation group"
        time.sleep(0.01)
    assert bridge.feedback().velocity == pytest.approx(formula(0.2, 0.1, 0.0), abs=1e-5)
    bridge.close()
    assert not np.any(sent(group))


def test_wrong_robot_id_is_refused(group):
    bridge, _ = make_bridge(group)
    assert "robot 'rosie1'" in bridge.on_twist(Twist(100.0, 0, "rosie1", 0.2, 0, 0), 100.0)


# -- over the bus ----------------------------------------------------------------------------


def _wait(predicate, timeout: float, what: str, interval: float = 0.002):
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(interval)


class _Commander:
    """Publishes a twist at 50 Hz until paused, like an agent."""

    def __init__(self, publisher, robot: str, vx: float, w: float = 0.0) -> None:
        self.publisher, self.robot, self.vx, self.w = publisher, robot, vx, w
        self.sending = threading.Event()
        self.done = threading.Event()
        self.last_sent = 0.0
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        seq = 0
        while not self.done.is_set():
            if self.sending.is_set():
                now = time.time()
                publish(self.publisher, Twist(now, seq, self.robot, self.vx, 0.0, self.w))
                self.last_sent = now
                seq += 1
            self.done.wait(0.02)

    def pause(self) -> float:
        self.sending.clear()
        time.sleep(0.03)  # let an in-flight publish finish
        return self.last_sent

    def close(self) -> None:
        self.done.set()
        self.thread.join(2.0)


@pytest.mark.process
def test_bridge_over_the_bus_estop_stale_rejects_and_exit(shared_router, bus, collect):
    ns = f"hebibus{uuid.uuid4().hex[:8]}"
    config = HebiConfig(namespace=ns, robot="rosie0", feedback_rate=20.0, imitation=True)
    group = create_imitation_group(3)
    events = collect(keys.event(ns, "rosie0"))
    session = zenoh.open(client_config(shared_router))
    stop = threading.Event()
    result: list[int] = []
    thread = threading.Thread(
        target=lambda: result.append(run(config, session, stop, group=group)), daemon=True
    )
    thread.start()
    cmd_pub = declare_publisher(bus, keys.cmd_vel(ns, "rosie0"))
    estop_pub = declare_publisher(bus, keys.estop(ns))
    commander = _Commander(cmd_pub, "rosie0", 0.2)
    try:
        events.wait_for(lambda i: i.message.data.get("what") == "started", 10.0)
        moving = formula(0.2, 0.0, 0.0)
        commander.sending.set()
        _wait(lambda: np.allclose(sent(group), moving, atol=1e-4), 10.0, "wheels turning")

        # Malformed and foreign messages are counted, never a crash.
        cmd_pub.put(b"\xc1 not msgpack")
        publish(cmd_pub, Twist(time.time(), 0, "rosie1", 0.3, 0.0, 0.0))
        reject = events.wait_for(lambda i: i.message.kind == "reject", 5.0, "a reject report")
        assert reject.message.data["key"] == keys.cmd_vel(ns, "rosie0")

        # E-stop over the router: the fleet's bound (zero within 100 ms of the message). The
        # bridge's own part (zero at once on arrival) is pinned without the bus above; here
        # the router hop and this busy test process (five threads on the GIL) add to it.
        engaged_at = time.perf_counter()
        publish(estop_pub, EStop(time.time(), True, "test", "bus test"))
        _wait(lambda: not np.any(sent(group)), 1.0, "zero after e-stop")
        estop_latency = time.perf_counter() - engaged_at
        assert estop_latency < 0.1, f"e-stop took {estop_latency * 1000:.1f} ms"
        for _ in range(20):  # commands keep coming: the latch holds
            assert not np.any(sent(group))
            time.sleep(0.01)
        publish(estop_pub, EStop(time.time(), False, "test"))
        _wait(lambda: np.allclose(sent(group), moving, atol=1e-4), 5.0, "resume after release")

        # Stale: the agent goes silent; zero once its last command is 0.3 s old (+1 period).
        last = commander.pause()
        _wait(lambda: not np.any(sent(group)), 2.0, "zero on a stale command")
        silent = time.time() - last
        assert 0.3 - 0.02 <= silent <= 0.3 + PERIOD + 0.05, f"stopped after {silent:.3f} s"
        stale = events.wait_for(lambda i: i.message.kind == "fault", 5.0, "a stale report")
        assert stale.message.data["what"] == "cmd_vel_stale"

        # The last wheel report while driving (the first may predate the feedback).
        wheel = [
            i.message
            for i in events.snapshot()
            if i.message.kind == "wheel" and i.message.data["state"] == "drive"
        ][-1]
        assert wheel.data["wheel_vel"] == pytest.approx(tuple(moving), abs=1e-4)
        assert wheel.data["odom"] == pytest.approx((0.2, 0.0, 0.0), abs=1e-4)
        kinds = {i.message.kind for i in events.snapshot()}
        assert {"estop", "fault", "wheel", "reject", "info"} <= kinds

        commander.sending.set()  # driving again when told to stop: exit must zero the wheels
        _wait(lambda: np.any(sent(group)), 5.0, "moving before exit")
    finally:
        commander.close()
        stop.set()
        thread.join(5.0)
        session.close()
    assert result == [0]
    assert not np.any(sent(group)), "wheels must be zero after exit"
    events.wait_for(lambda i: i.message.data.get("what") == "stopped", 5.0)
    group.clear_feedback_handlers()


@pytest.mark.process
def test_calibration_fits_the_base_radius_from_mocap_yaw(shared_router, bus, capsys):
    """The imitation group turns the 'wheels'; a synthetic mocap integrates the yaw a base
    with radius_true would have and publishes it; the fit must find radius_true."""
    ns, radius_true = f"hebical{uuid.uuid4().hex[:8]}", 0.200
    plan = SpinPlan(rate=0.3, spin_time=1.6, settle=0.2, ramp=0.4)
    config = HebiConfig(namespace=ns, robot="rosie0", imitation=True, calibrate=plan)
    group = create_imitation_group(3)
    pose_pub = declare_publisher(bus, keys.mocap(ns, "rosie0"))
    done = threading.Event()
    feedback = hebi.GroupFeedback(3)

    def mocap() -> None:
        yaw, last = 0.4, time.time()
        while not done.is_set():
            now = time.time()
            group.send_feedback_request()
            fbk = group.get_next_feedback(timeout_ms=50, reuse_fbk=feedback)
            omega = float(np.mean(fbk.velocity)) if fbk is not None else 0.0
            yaw += -(r / radius_true) * (0.0 if math.isnan(omega) else omega) * (now - last)
            last = now
            wrapped = (yaw + math.pi) % (2 * math.pi) - math.pi
            publish(pose_pub, Pose(now, "rosie0", 0.5, -0.5, wrapped, True))
            done.wait(0.01)

    thread = threading.Thread(target=mocap, daemon=True)
    thread.start()
    session = zenoh.open(client_config(shared_router))
    try:
        assert run(config, session, threading.Event(), group=group) == 0
    finally:
        done.set()
        thread.join(2.0)
        session.close()
        group.clear_feedback_handlers()
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if "base radius R =" in x)
    fitted = float(line.split("R =")[1].split()[0])
    assert fitted == pytest.approx(radius_true, rel=0.03)
    assert "--base-radius" in out
    assert not np.any(sent(group))


# -- command line ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "extra, expected",
    [
        (["--robot", "rosie9"], "--robot rosie9: no robot 'rosie9' (robots: rosie0, rosie1)"),
        (["--robot", "rosie0", "--names", "W1,W2"], "--names 'W1,W2': expected three"),
        (["--robot", "rosie0", "--rate", "20"], "--rate 20: expected 50 to 1000"),
        (["--robot", "rosie0", "--lifetime", "0.01"], "--lifetime 0.01: expected at least two"),
        (["--robot", "rosie0", "--base-radius", "0"], "--base-radius 0: expected (0, 2]"),
        (
            ["--robot", "rosie0", "--calibrate", "--spin-rate", "1"],
            "--spin-rate 1 is above --w-max 0.35",
        ),
    ],
)
def test_bad_command_line_gives_one_clear_line(capsys, extra, expected):
    assert cli_main(["hebi-bridge", "--scenario", "exp1_local", *extra]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("ltl-fleet hebi-bridge: error: ")
    assert expected in err[0]


@pytest.mark.process
def test_cli_dry_run_drives_and_exits_cleanly_on_sigterm(
    shared_router, bus, collect, cli, scenario_copy
):
    path, ns = scenario_copy("exp1_local")
    events = collect(keys.event(ns, "rosie1"))
    bridge = cli(
        "hebi-bridge", "--scenario", path, "--robot", "rosie1", "--imitation",
        "--feedback-rate", "10", "--connect", shared_router,
    )  # fmt: skip
    events.wait_for(lambda i: i.message.data.get("what") == "started", 20.0, "the bridge")
    commander = _Commander(declare_publisher(bus, keys.cmd_vel(ns, "rosie1")), "rosie1", 0.0, 0.3)
    commander.sending.set()
    try:
        wheel = events.wait_for(
            lambda i: i.message.kind == "wheel" and i.message.data["state"] == "drive",
            10.0,
            "a wheel event while driving",
        ).message
    finally:
        commander.close()
    assert wheel.data["wheel_cmd"] == pytest.approx(tuple(formula(0.0, 0.0, 0.3)), abs=1e-9)

    # The operator's software e-stop reaches the bridge and latches it.
    for action, engaged in (("engage", True), ("release", False)):
        done = subprocess.run(
            [sys.executable, "-m", "fleet.cli", "estop", action, "--scenario", str(path),
             "--reason", "cli test", "--connect", shared_router],
            capture_output=True, text=True, timeout=30,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert f"e-stop {action} sent on {keys.estop(ns)}" in done.stdout
        events.wait_for(
            lambda i, e=engaged: i.message.kind == "estop" and i.message.data["engaged"] is e,
            5.0,
            f"the bridge to see {action}",
        )
    assert bridge.stop() == 0
    events.wait_for(lambda i: i.message.data.get("what") == "stopped", 5.0)
    assert "wheels zeroed, bridge stopped" in bridge.stderr()


@pytest.mark.process
def test_estop_command_says_when_nobody_listens(shared_router, scenario_copy, capsys):
    path, _ = scenario_copy("exp1_local")
    parser = argparse.ArgumentParser()
    estop_command.configure(parser)
    args = parser.parse_args(
        ["engage", "--scenario", str(path), "--wait", "0.2", "--connect", shared_router]
    )
    assert estop_command.main(args) == 1
    assert "no bridge or agent was listening" in capsys.readouterr().err
