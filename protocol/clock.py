"""The one clock every process reads: wall time on hardware, simulated time in simulation.

`WallClock` reads the host's clock (UNIX time, s; on hardware the hosts are NTP-synced).
`SimClock` follows the simulator's ``<ns>/clock`` messages and extrapolates between them at
the announced speed, never running more than ``max_lead`` [s of sim time] ahead of the last
message (so a paused or dead simulator freezes time instead of letting it run away); it
refuses messages that go backwards or jump further ahead than the simulator could have run.
A reader that also takes the simulator's mocap frames follows their stamps too
(`SimClock.follow`): the simulator sends a frame every step but its clock only at
``sim.clock_rate`` (20 Hz), so each agent wakes for one message per step instead of two.
`ManualClock` is set by hand (tests, lockstep runner).

All three offer ``now()`` and ``sleep_until(t, stop)``; a node's loop is written once:

    while clock.sleep_until(next_tick, stop):
        ...
        next_tick += period

**Freshness, one rule for every clock.** A message stamped ``stamp`` is usable at the
reader's time ``now`` when its age ``now - stamp`` lies in ``[-CLOCK_SKEW, max_age]``
(`is_fresh`): a stamp may run ahead of the reader by up to `CLOCK_SKEW`, because two clocks
never agree exactly. On hardware the hosts' wall clocks differ by their NTP offset (below a
millisecond with chrony on a LAN) plus the transport's jitter; in simulation a reader's
`SimClock` extrapolates only ``max_lead`` past the last ``<ns>/clock`` message, so a pose the
simulator stamped at its newer step arrives "from the future" by up to one simulator step
plus the transport delay. A stamp further ahead than `FUTURE_LIMIT` cannot be of the same
clock at all (another clock, a forged or corrupted message): consumers reject it on arrival
(`is_foreign`) and count it.
"""

from __future__ import annotations

import argparse
import threading
import time
from typing import Protocol

__all__ = [
    "CLOCK_SKEW",
    "FUTURE_LIMIT",
    "MAX_LEAD",
    "Clock",
    "ClockContinuity",
    "ManualClock",
    "SimClock",
    "WallClock",
    "add_clock_argument",
    "clock_from_args",
    "is_foreign",
    "is_fresh",
]

CLOCK_SKEW = 0.1
"""[s] how far a stamp may be ahead of the reader's clock and still be fresh (module
docstring): ten simulator steps at 100 Hz, or a hundred times a synced LAN's NTP offset."""
FUTURE_LIMIT = 1.0
"""[s] a stamp further ahead of the reader's clock than this is not of the same clock."""
MAX_LEAD = 0.05
"""[s of sim time] how far a `SimClock` runs past its last message, by default."""


def is_fresh(now: float, stamp: float, max_age: float, skew: float = CLOCK_SKEW) -> bool:
    """Whether a message stamped ``stamp`` [s] is usable at the reader's time ``now`` [s]:
    at most ``max_age`` [s] old and at most ``skew`` [s] ahead (module docstring)."""
    return -skew <= now - stamp <= max_age


def is_foreign(now: float, stamp: float) -> bool:
    """Whether ``stamp`` [s] is further ahead of ``now`` [s] than any reading of the same
    clock could be (`FUTURE_LIMIT`): reject the message on arrival."""
    return stamp - now > FUTURE_LIMIT


class Clock(Protocol):
    """What a node needs of time. Times are in s of this clock."""

    def now(self) -> float:
        """Current time [s]."""
        ...

    def sleep_until(self, t: float, stop: threading.Event | None = None) -> bool:
        """Block until ``now() >= t``; False if ``stop`` was set first (then return at once)."""
        ...


class WallClock:
    """The host's clock, ``time.time()`` [s]."""

    speed = 1.0

    def now(self) -> float:
        return time.time()

    def sleep_until(self, t: float, stop: threading.Event | None = None) -> bool:
        stop = stop or threading.Event()
        while True:
            remaining = t - time.time()
            if remaining <= 0:
                return not stop.is_set()
            if stop.wait(min(remaining, 0.5)):
                return False


class ClockContinuity:
    """Which ``<ns>/clock`` messages continue the simulator's clock (pure: the caller passes
    its own monotonic time ``mono`` [s] with each message).

    A message is refused when it cannot be the simulator's: older than the last one (time
    never goes backwards), or further ahead than the simulator could have advanced since the
    last one (1.5 x the believed speed x the wall time elapsed, plus ``max_jump`` [s])
    unless the message after it confirms the new time (a frozen process catching up, a
    backlog delivered at once), which guards against a forged or corrupted clock message.
    The speed believed so far bounds the jump, not the one the message claims (a forged
    message claiming x1000 must not widen its own allowance).
    """

    def __init__(self, max_jump: float = 1.0) -> None:
        self.max_jump = max_jump
        self.t = 0.0
        """[s] the last accepted clock time"""
        self.speed = 1.0
        """the last accepted real-time factor"""
        self.mono = 0.0
        """[s] the caller's monotonic time of the last accepted message"""
        self.started = False
        self._candidate: tuple[float, float] | None = None

    def accept(self, t: float, speed: float, mono: float) -> bool:
        """Take a clock message (simulated time ``t`` [s] at ``speed``) that arrived at
        ``mono``; False (and ignored) when it is no continuation (class docstring)."""
        if t < self.t:
            return False
        if self.started:
            rate = self.speed * 1.5
            if t - self.t > rate * (mono - self.mono) + self.max_jump:
                cand = self._candidate
                self._candidate = (t, mono)
                if (
                    cand is None
                    or not 0.0 <= t - cand[0] <= rate * (mono - cand[1]) + self.max_jump
                ):
                    return False
        self._candidate = None
        self.t, self.speed, self.mono, self.started = t, speed, mono, True
        return True


class SimClock:
    """Simulated time fed by `feed` (``<ns>/clock`` messages) and `follow` (the stamps of
    the simulator's mocap frames)."""

    def __init__(self, max_lead: float = MAX_LEAD, max_jump: float = 1.0) -> None:
        self.max_lead = max_lead
        self._cond = threading.Condition()
        self._follow = ClockContinuity(max_jump)
        self._follow.mono = time.monotonic()
        self._fed = -float("inf")
        """[s] the time of the last clock message taken by `feed`"""

    @property
    def max_jump(self) -> float:
        return self._follow.max_jump

    @property
    def speed(self) -> float:
        """Announced real-time factor of the simulation."""
        return self._follow.speed

    @property
    def started(self) -> bool:
        """Whether any clock message arrived yet."""
        return self._follow.started

    def feed(self, t: float, speed: float) -> bool:
        """Take a clock message: simulated time ``t`` [s] running at ``speed`` x real time.
        Returns False (and ignores it) for a message that cannot be the simulator's
        (`ClockContinuity`). A message behind the time `follow` reached, but not behind the
        last clock message, is the simulator's and moves nothing (its step's frame came
        first)."""
        with self._cond:
            f = self._follow
            if f.started and self._fed <= t < f.t:
                # Behind a frame already followed, not behind the clock's own messages: the
                # clock message of a step whose frame came first (another channel). Taken,
                # and nothing to move.
                self._fed = t
                return True
            if not f.accept(t, speed, time.monotonic()):
                return False
            self._fed = t
            self._cond.notify_all()
            return True

    def follow(self, t: float, limit: float = CLOCK_SKEW) -> bool:
        """Advance to ``t`` [s], the stamp of a message the simulator sent at its time ``t``
        (a mocap frame), at the speed its last clock message announced. Only short steps:
        never before the first clock message (no speed yet), never backwards, at most
        ``limit`` [s] past `now` (a longer step is the clock messages' to make, under the
        continuity rules of `feed`). False when the stamp was not followed."""
        with self._cond:
            f = self._follow
            if not f.started or t < f.t or t - self._read(f) > limit:
                return False
            # Not through `ClockContinuity.accept`: a jump it doubts stays doubted until
            # the clock's own next message confirms it.
            f.t, f.mono = t, time.monotonic()
            self._cond.notify_all()
            return True

    def seconds_since_feed(self) -> float:
        """Wall-clock seconds since the last clock message (inf before the first)."""
        if not self._follow.started:
            return float("inf")
        return time.monotonic() - self._follow.mono

    def now(self) -> float:
        with self._cond:
            return self._read(self._follow)

    def _read(self, f: ClockContinuity) -> float:
        if not f.started:
            return f.t
        return f.t + min((time.monotonic() - f.mono) * f.speed, self.max_lead)

    def wait_started(self, timeout: float, stop: threading.Event | None = None) -> bool:
        """Wait up to ``timeout`` wall seconds for the first clock message."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not self._follow.started:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or (stop is not None and stop.is_set()):
                    return False
                self._cond.wait(min(remaining, 0.1))
        return True

    def sleep_until(self, t: float, stop: threading.Event | None = None) -> bool:
        while True:
            if stop is not None and stop.is_set():
                return False
            now = self.now()
            if now >= t:
                return True
            # Wake when the clock moves or when extrapolation would reach t; short cap so a
            # stop request is seen quickly.
            wall_wait = (t - now) / max(self._follow.speed, 1e-3)
            with self._cond:
                self._cond.wait(min(max(wall_wait, 1e-4), 0.05))


class ManualClock:
    """A clock set by hand; ``sleep_until`` advances it (nothing else runs meanwhile)."""

    speed = 1.0

    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def now(self) -> float:
        return self.t

    def set(self, t: float) -> None:
        self.t = t

    def sleep_until(self, t: float, stop: threading.Event | None = None) -> bool:
        if stop is not None and stop.is_set():
            return False
        self.t = max(self.t, t)
        return True


def add_clock_argument(parser: argparse.ArgumentParser) -> None:
    """The shared ``--clock sim|wall`` flag of every process that stamps or reads times."""
    parser.add_argument(
        "--clock",
        choices=("sim", "wall"),
        default="sim",
        help="time base: the simulator's <ns>/clock (default) or the wall clock (lab)",
    )


def clock_from_args(args: argparse.Namespace) -> SimClock | WallClock:
    """The clock ``--clock`` asked for (a `SimClock` still to be fed)."""
    return SimClock() if args.clock == "sim" else WallClock()
