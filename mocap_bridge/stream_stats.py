"""Frame rate, stalls and per-body tracking dropouts of a mocap stream (pure, no I/O).

The node feeds every frame it receives (`StreamStats.on_frame`) with the time it arrived and
which published bodies were tracked; it gets back the tracking changes to report at once,
and calls `StreamStats.report` at its report interval for a summary of the window since the
last report. Times are in s of the bridge's clock (wall clock).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["StatsReport", "StreamStats", "TrackingChange"]


@dataclass(frozen=True, slots=True)
class TrackingChange:
    """A body became tracked or untracked at ``t`` [s]; ``after`` [s] is how long it had
    been in the previous state (inf for the first frame that mentions it)."""

    body: str
    tracked: bool
    t: float
    after: float


@dataclass(frozen=True, slots=True)
class StatsReport:
    """One report window ``[t - window, t]`` [s].

    ``rate_hz`` is frames received per second; ``stalls`` counts gaps between frames longer
    than ``stall_factor`` nominal periods and ``longest_gap`` [s] is the longest gap.
    ``qtm_drop_rate`` and ``qtm_out_of_sync`` are the worst values QTM reported (2D frames per
    thousand lost or out of sync between QTM and its cameras). Per body, in ``bodies`` order:
    ``tracked_fraction`` of frames and ``dropouts`` (tracked -> untracked transitions).
    """

    t: float
    window: float
    frames: int
    rate_hz: float
    stalls: int
    longest_gap: float
    qtm_drop_rate: int
    qtm_out_of_sync: int
    bodies: tuple[str, ...]
    tracked_fraction: tuple[float, ...]
    dropouts: tuple[int, ...]

    def as_event_data(self) -> dict[str, object]:
        """The report as the flat map of a ``mocap`` bus event."""
        return {
            "window_s": round(self.window, 3),
            "frames": self.frames,
            "rate_hz": round(self.rate_hz, 2),
            "stalls": self.stalls,
            "longest_gap_ms": round(1000.0 * self.longest_gap, 1),
            "qtm_drop_rate": self.qtm_drop_rate,
            "qtm_out_of_sync": self.qtm_out_of_sync,
            "bodies": list(self.bodies),
            "tracked_fraction": [round(f, 4) for f in self.tracked_fraction],
            "dropouts": list(self.dropouts),
        }

    def summary(self) -> str:
        """One log line."""
        parts = [f"{self.rate_hz:.1f} Hz ({self.frames} frames in {self.window:.1f} s)"]
        if self.stalls:
            parts.append(f"{self.stalls} stalls (longest {1000 * self.longest_gap:.0f} ms)")
        if self.qtm_drop_rate or self.qtm_out_of_sync:
            parts.append(
                f"QTM 2D drop {self.qtm_drop_rate}/1000, out of sync {self.qtm_out_of_sync}/1000"
            )
        for body, frac, drops in zip(
            self.bodies, self.tracked_fraction, self.dropouts, strict=True
        ):
            parts.append(f"{body} {100 * frac:.1f}% tracked, {drops} dropouts")
        return "; ".join(parts)


class StreamStats:
    """Accumulates one report window. ``nominal_rate`` [Hz] defines a stall (a gap of more
    than ``stall_factor`` periods); without it, stalls are gaps over ``stall_gap`` [s]."""

    def __init__(
        self,
        bodies: Sequence[str],
        t0: float,
        nominal_rate: float | None = None,
        stall_factor: float = 3.0,
        stall_gap: float = 0.1,
    ) -> None:
        self.bodies = tuple(bodies)
        self.stall_gap = stall_factor / nominal_rate if nominal_rate else stall_gap
        self._state: dict[str, tuple[bool, float]] = {}  # body -> (tracked, since)
        self._last_frame: float | None = None
        self._reset(t0)

    def _reset(self, t: float) -> None:
        self._window_start = t
        self._frames = 0
        self._stalls = 0
        self._longest_gap = 0.0
        self._drop = 0
        self._sync = 0
        self._tracked = dict.fromkeys(self.bodies, 0)
        self._dropouts = dict.fromkeys(self.bodies, 0)

    def on_frame(
        self,
        t: float,
        tracked: Sequence[bool],
        qtm_drop_rate: int = 0,
        qtm_out_of_sync: int = 0,
    ) -> list[TrackingChange]:
        """Count one frame received at ``t`` [s]; ``tracked`` is per body in ``bodies`` order.
        Returns the bodies whose tracking changed with this frame."""
        if len(tracked) != len(self.bodies):
            raise ValueError(f"expected {len(self.bodies)} tracked flags, got {len(tracked)}")
        if self._last_frame is not None:
            gap = t - self._last_frame
            self._longest_gap = max(self._longest_gap, gap)
            if gap > self.stall_gap:
                self._stalls += 1
        self._last_frame = t
        self._frames += 1
        self._drop = max(self._drop, int(qtm_drop_rate))
        self._sync = max(self._sync, int(qtm_out_of_sync))
        changes = []
        for body, now_tracked in zip(self.bodies, tracked, strict=True):
            now_tracked = bool(now_tracked)
            if now_tracked:
                self._tracked[body] += 1
            previous = self._state.get(body)
            if previous is None or previous[0] != now_tracked:
                after = math.inf if previous is None else t - previous[1]
                if previous is not None and previous[0] and not now_tracked:
                    self._dropouts[body] += 1
                self._state[body] = (now_tracked, t)
                changes.append(TrackingChange(body, now_tracked, t, after))
        return changes

    def tracked(self, body: str) -> bool | None:
        """Whether ``body`` was tracked in the last frame (None before its first frame)."""
        state = self._state.get(body)
        return None if state is None else state[0]

    def seconds_since_frame(self, t: float) -> float:
        """Time [s] since the last frame (inf before the first)."""
        return math.inf if self._last_frame is None else t - self._last_frame

    def report(self, t: float) -> StatsReport:
        """The window ending at ``t`` [s]; starts the next window."""
        window = max(t - self._window_start, 1e-9)
        frames = self._frames
        out = StatsReport(
            t=t,
            window=window,
            frames=frames,
            rate_hz=frames / window,
            stalls=self._stalls,
            longest_gap=self._longest_gap,
            qtm_drop_rate=self._drop,
            qtm_out_of_sync=self._sync,
            bodies=self.bodies,
            tracked_fraction=tuple(
                self._tracked[b] / frames if frames else 0.0 for b in self.bodies
            ),
            dropouts=tuple(self._dropouts[b] for b in self.bodies),
        )
        self._reset(t)
        return out
