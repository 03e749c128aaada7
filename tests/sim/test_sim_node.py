"""The simulator's node on a real Zenoh router: its clock comes at ``sim.clock_rate`` next
to a frame every step, and an agent's clock follows the frames in between."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest

from agents.core import AgentCore
from agents.node import AgentNode
from protocol import keys
from protocol.bus import load_config, open_session, subscribe
from protocol.clock import MAX_LEAD, SimClock
from protocol.messages import Clock, MocapFrame
from protocol.scenario import load_scenario
from sim.node import SimNode
from sim.world import World
from tests.harness import wait_until

pytestmark = pytest.mark.process  # a real router

SCENARIO = "exp1_local"


@pytest.fixture
def sessions(router: str) -> Iterator[list]:
    """``sessions.append``-able list of client sessions on the router, closed afterwards."""
    opened: list = []
    try:
        yield opened
    finally:
        for session in opened:
            session.close()


def _session(router: str, identity: str, opened: list):
    session = open_session(load_config(connect=[router], identity=identity))
    opened.append(session)
    return session


class Heard:
    """The stamps of the clock messages and frames one session receives."""

    def __init__(self, session, ns: str) -> None:
        self.clock: list[float] = []
        self.frames: list[float] = []
        self._subs = [
            subscribe(session, keys.clock(ns), lambda k, m: self.clock.append(m.t), Clock),
            subscribe(
                session, keys.mocap_frame(ns), lambda k, m: self.frames.append(m.t), MocapFrame
            ),
        ]

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


def _sim(router: str, opened: list, frames: bool = True) -> SimNode:
    scenario = load_scenario(SCENARIO)
    world = World.from_scenario(scenario, seed=0)
    return SimNode(scenario, world, _session(router, "sim", opened), 1.0, frames=frames)


def _heard_from(sim: SimNode, heard: Heard) -> None:
    """Publish the world at t = 0 until the listener hears it (its subscription has reached
    the simulator's session). Messages of t = 0 may still be on their way afterwards."""
    framed = sim.clock_every > 1  # frames come (`SimNode`)

    def heard_both() -> bool:
        sim.publish_world()
        return bool(heard.clock and (heard.frames or not framed))

    assert wait_until(heard_both, 20.0, interval=0.05)


@pytest.mark.parametrize("frames", [True, False], ids=["frames", "no-frames"])
def test_the_clock_comes_at_its_rate_and_ends_where_the_world_does(
    router: str, sessions: list, frames: bool
) -> None:
    sim = _sim(router, sessions, frames)
    heard = Heard(_session(router, "operator", sessions), sim.ns)
    try:
        _heard_from(sim, heard)
        rate, clock_rate = sim.scenario.sim.rate, sim.scenario.sim.clock_rate
        assert (rate, clock_rate) == (100.0, 20.0)  # the defaults this test counts with
        sim.run(threading.Event(), duration=0.33)
        every = 5 if frames else 1
        expected = [round(0.01 * k, 2) for k in range(every, 34, every)]
        if expected[-1] != 0.33:
            expected.append(0.33)  # the last step's clock, between two regular ones

        # The clock is reliable: every message arrives, in order.
        def stepped() -> list[float]:
            return [round(t, 2) for t in heard.clock if t > 0.0]

        assert wait_until(lambda: len(stepped()) >= len(expected), 10.0), heard.clock
        assert stepped() == expected
        if frames:
            assert wait_until(lambda: heard.frames and heard.frames[-1] >= 0.33 - 1e-9, 10.0)
    finally:
        heard.close()
        sim.close()


def test_an_agent_s_clock_follows_the_frames_between_clock_messages(
    router: str, sessions: list
) -> None:
    """One clock message at t = 0, then frames only: the agent's clock keeps up with the
    frames, far past what it would extrapolate from the clock message alone."""
    sim = _sim(router, sessions)
    scenario = sim.scenario
    robot = scenario.robots[0].id
    clock = SimClock()
    node = AgentNode(scenario, AgentCore(scenario, robot), _session(router, robot, sessions), clock)
    try:
        assert wait_until(lambda: sim.publish_world() or clock.started, 20.0, interval=0.05)
        for _ in range(30):  # 0.3 s of simulated time, no clock message
            sim.world.step(sim.dt)
            sim.publish_world(clock=False)
            t = sim.world.t
            # A frame may be skipped (the agent keeps the latest), not the last one.
            assert wait_until(lambda t=t: clock.now() >= t - 1e-9, 10.0), (clock.now(), t)
        assert sim.world.t > 0.3 - 1e-9 > 5 * MAX_LEAD
        assert clock.now() <= sim.world.t + MAX_LEAD
        assert node.rejected == {}
    finally:
        node.close()
        sim.close()
