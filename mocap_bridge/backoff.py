"""Reconnection delays: exponential backoff with a ceiling (pure, no I/O).

When QTM goes away (restarted, PC asleep, network cable), the bridge retries after
``initial`` s, then doubles the delay up to ``maximum`` s; a successful connection resets it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Backoff"]


@dataclass
class Backoff:
    """Delays [s] between connection attempts: ``initial * factor**k`` capped at ``maximum``."""

    initial: float = 0.5
    factor: float = 2.0
    maximum: float = 10.0
    _next: float = field(default=0.0, init=False, repr=False)

    def __post_init__(self) -> None:
        if not (self.initial > 0 and self.factor >= 1 and self.maximum >= self.initial):
            raise ValueError(
                f"backoff needs initial > 0, factor >= 1, maximum >= initial; got {self}"
            )
        self._next = self.initial

    def next_delay(self) -> float:
        """The delay before the next attempt [s]; grows for the one after."""
        delay = self._next
        self._next = min(self._next * self.factor, self.maximum)
        return delay

    def reset(self) -> None:
        """Back to ``initial`` (after a successful connection)."""
        self._next = self.initial
