"""Process plumbing shared by every node: a stop event set by SIGINT or SIGTERM."""

from __future__ import annotations

import signal
import threading

__all__ = ["stop_on_signals"]


def stop_on_signals() -> threading.Event:
    """An event that SIGINT and SIGTERM set (instead of raising), so a node's loop can end
    cleanly: send its last zero command, undeclare, close the session."""
    stop = threading.Event()

    def handler(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop
