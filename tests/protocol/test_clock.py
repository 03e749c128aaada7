"""Clocks: the simulated clock follows its feed, extrapolates boundedly and wakes sleepers."""

from __future__ import annotations

import threading
import time

from protocol.clock import (
    CLOCK_SKEW,
    FUTURE_LIMIT,
    ManualClock,
    SimClock,
    WallClock,
    is_foreign,
    is_fresh,
)


def test_one_freshness_rule_with_a_stated_skew() -> None:
    assert is_fresh(10.0, 10.0, 0.25) and is_fresh(10.0, 9.75, 0.25)
    assert not is_fresh(10.0, 9.75 - 1e-9, 0.25)  # older than the bound
    assert is_fresh(10.0, 10.0 + CLOCK_SKEW, 0.3)  # a little ahead: clocks never agree
    assert not is_fresh(10.0, 10.0 + CLOCK_SKEW + 1e-9, 0.3)
    assert not is_foreign(10.0, 10.0 + FUTURE_LIMIT)
    assert is_foreign(10.0, 10.0 + FUTURE_LIMIT + 1e-9)


def test_wall_clock_sleeps_and_stops() -> None:
    clock = WallClock()
    t0 = clock.now()
    assert clock.sleep_until(t0 + 0.05)
    assert clock.now() >= t0 + 0.05
    stop = threading.Event()
    stop.set()
    assert not clock.sleep_until(clock.now() + 10.0, stop)


def test_sim_clock_follows_feed_and_never_runs_away() -> None:
    clock = SimClock(max_lead=0.05)
    assert not clock.started and clock.now() == 0.0
    clock.feed(10.0, speed=4.0)
    assert 10.0 <= clock.now() <= 10.05
    time.sleep(0.1)  # 0.4 s of sim time would pass at x4, but the lead is capped
    assert clock.now() <= 10.05 + 1e-9
    clock.feed(9.0, speed=4.0)  # older message: ignored, time never goes backwards
    assert clock.now() >= 10.0


def test_sim_clock_follows_frame_stamps_between_clock_messages() -> None:
    """`follow` moves the clock to a frame's stamp, only after a clock message gave the
    speed, never backwards and only by short steps (a long one is the clock's to make)."""
    clock = SimClock(max_lead=0.05)
    assert not clock.follow(0.01)  # no clock message yet: no speed to extrapolate at
    assert not clock.started and clock.now() == 0.0
    clock.feed(1.0, speed=0.5)
    for k in range(1, 31):  # 0.3 s of frames, far past what extrapolation reaches
        assert clock.follow(1.0 + 0.01 * k)
    assert 1.3 <= clock.now() <= 1.3 + 0.05
    assert clock.speed == 0.5  # the clock messages' speed, kept
    assert not clock.follow(1.2)  # backwards
    assert clock.now() >= 1.3
    assert not clock.follow(1.3 + CLOCK_SKEW + 0.06)  # further than a frame can be ahead
    assert clock.now() <= 1.35
    assert clock.feed(1.3 + CLOCK_SKEW + 0.06, speed=0.5)  # the clock message may
    assert clock.follow(1.5)
    # A clock message behind the frames followed but not behind the clock's own messages
    # (its step's frame came first, on another channel) is taken and moves nothing; one
    # behind the clock's last message is refused.
    assert clock.feed(1.48, speed=0.5) and clock.now() >= 1.5
    assert not clock.feed(1.47, speed=0.5) and clock.now() >= 1.5
    # A jump is doubted until the clock's next message confirms it, frames in between or not.
    assert not clock.feed(40.0, speed=0.5) and clock.now() < 2.0
    assert clock.follow(1.51) and not clock.follow(40.0)
    assert clock.feed(40.01, speed=0.5) and clock.now() >= 40.01


def test_sim_clock_sleep_wakes_on_feed() -> None:
    clock = SimClock(max_jump=10.0)
    clock.feed(1.0, speed=1.0)
    woke = threading.Event()

    def sleeper() -> None:
        clock.sleep_until(5.0)
        woke.set()

    thread = threading.Thread(target=sleeper)
    thread.start()
    time.sleep(0.05)
    assert not woke.is_set()
    clock.feed(5.0, speed=1.0)
    assert woke.wait(1.0)
    thread.join(1.0)


def test_sim_clock_sleep_honours_stop() -> None:
    """A sleep for a time that never comes (nobody feeds the clock) ends when stop is set."""
    clock = SimClock()
    stop = threading.Event()
    result: list[bool] = []
    sleeper = threading.Thread(target=lambda: result.append(clock.sleep_until(100.0, stop)))
    sleeper.start()
    stop.set()
    sleeper.join(30.0)  # a hang detector, not a latency bound
    assert result == [False]


def test_manual_clock() -> None:
    clock = ManualClock(2.0)
    assert clock.sleep_until(3.5) and clock.now() == 3.5
    clock.set(4.0)
    assert clock.now() == 4.0


def test_sim_clock_refuses_forged_jumps() -> None:
    clock = SimClock(max_jump=1.0)
    assert clock.feed(10.0, speed=1.0)
    assert not clock.feed(5000.0, speed=1.0)  # far beyond what the sim could have run
    assert clock.now() < 11.0
    assert not clock.feed(9.0, speed=1.0)  # backwards
    time.sleep(0.2)
    assert clock.feed(10.2, speed=1.0)  # what a real simulator does


def test_sim_clock_accepts_the_jump_after_a_freeze() -> None:
    """A process stopped (SIGSTOP) for a while sees the sim clock far ahead: legitimate."""
    clock = SimClock(max_jump=0.5)
    clock.feed(1.0, speed=4.0)
    time.sleep(0.5)  # 2 s of sim time at x4
    assert clock.feed(3.0, speed=4.0)


def test_sim_clock_believes_a_jump_confirmed_by_the_next_message() -> None:
    """A backlog after SIGCONT: an old message first, then the sim's current time, which
    keeps coming. The first far one is doubted, the next one confirms it."""
    clock = SimClock(max_jump=0.5)
    assert clock.feed(11.0, speed=2.0)
    assert clock.feed(11.1, speed=2.0)  # queued while stopped
    assert not clock.feed(18.0, speed=2.0)  # far ahead of what 0 s of wall time allows
    assert clock.feed(18.01, speed=2.0)  # ... but the next one continues from it
    assert clock.now() >= 18.0
    assert not clock.feed(9000.0, speed=2.0) and not clock.feed(18.02 + 5000, speed=2.0)
