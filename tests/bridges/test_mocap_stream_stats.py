"""Frame rate, stalls and dropouts of the mocap stream; reconnection backoff."""

from __future__ import annotations

import math

import pytest

from mocap_bridge.backoff import Backoff
from mocap_bridge.stream_stats import StreamStats, TrackingChange
from protocol.messages import Event, decode, encode


def test_rate_tracking_and_dropouts_over_a_window():
    stats = StreamStats(["rosie0", "rosie1"], t0=0.0, nominal_rate=100.0)
    changes = []
    for k in range(1, 201):  # 2 s at 100 Hz; rosie1 lost for frames 50-59 and 120-129
        t = k / 100.0
        lost = 50 <= k < 60 or 120 <= k < 130
        changes += stats.on_frame(t, [True, not lost], qtm_drop_rate=3 if k == 7 else 0)
    report = stats.report(2.0)
    assert report.frames == 200
    assert report.rate_hz == pytest.approx(100.0)
    assert report.stalls == 0
    assert report.qtm_drop_rate == 3
    assert report.tracked_fraction == (1.0, pytest.approx(0.9))
    assert report.dropouts == (0, 2)
    assert [(c.body, c.tracked) for c in changes] == [
        ("rosie0", True),
        ("rosie1", True),
        ("rosie1", False),
        ("rosie1", True),
        ("rosie1", False),
        ("rosie1", True),
    ]
    assert math.isinf(changes[0].after)
    assert changes[3] == TrackingChange("rosie1", True, 0.6, pytest.approx(0.1))
    decode(encode(Event(2.0, "qualisys", "mocap", report.as_event_data())))  # bus-valid
    assert "rosie1 90.0% tracked, 2 dropouts" in report.summary()


def test_next_window_starts_fresh():
    stats = StreamStats(["a"], t0=0.0, nominal_rate=100.0)
    for k in range(1, 51):
        stats.on_frame(k / 100.0, [True])
    stats.report(0.5)
    assert stats.report(1.5).frames == 0
    assert stats.report(1.5).rate_hz == 0.0


def test_stalls_are_gaps_of_several_periods():
    stats = StreamStats(["a"], t0=0.0, nominal_rate=100.0)
    for t in (0.01, 0.02, 0.03, 0.30, 0.31):  # one 270 ms gap
        stats.on_frame(t, [True])
    report = stats.report(0.4)
    assert report.stalls == 1
    assert report.longest_gap == pytest.approx(0.27)
    assert stats.seconds_since_frame(0.5) == pytest.approx(0.19)


def test_first_frame_untracked_is_reported():
    stats = StreamStats(["a"], t0=0.0)
    assert stats.tracked("a") is None
    (change,) = stats.on_frame(0.1, [False])
    assert change.tracked is False and math.isinf(change.after)
    assert stats.tracked("a") is False
    assert stats.report(1.0).dropouts == (0,)  # never tracked: not a dropout
    with pytest.raises(ValueError):
        stats.on_frame(0.2, [True, True])


def test_backoff_doubles_to_a_ceiling_and_resets():
    backoff = Backoff(0.5, 2.0, 3.0)
    assert [backoff.next_delay() for _ in range(5)] == [0.5, 1.0, 2.0, 3.0, 3.0]
    backoff.reset()
    assert backoff.next_delay() == 0.5
    with pytest.raises(ValueError):
        Backoff(0.0)
