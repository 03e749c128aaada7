"""Process plumbing shared by every node: a stop event set by SIGINT or SIGTERM, and the
parent watch that ends a launcher's child when the launcher is gone.

A launcher (``ltl-fleet run``, the benchmarks, the test harness) starts each child with
`die_with_parent` as its ``preexec_fn`` (Linux ``PR_SET_PDEATHSIG``: the kernel sends the
child SIGTERM when the launcher dies, SIGKILL included) and ``LTL_FLEET_PARENT`` set to its
own pid; the child's `watch_parent` is the fallback where the signal cannot be had (another
kernel, a launcher thread that died): it polls its parent id and stops the process, then
ends it outright after `PARENT_GRACE`. Either way no child outlives its launcher by more
than a few seconds, and a child that goes cleanly (SIGTERM) still stops its robot and
finishes its recording.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import faulthandler
import logging
import os
import queue
import signal
import threading

__all__ = [
    "PARENT_ENV",
    "PARENT_GRACE",
    "die_with_parent",
    "stop_on_signals",
    "watch_parent",
]

log = logging.getLogger(__name__)

PARENT_ENV = "LTL_FLEET_PARENT"
"""Environment variable: the pid of the launcher whose death ends this process."""
PARENT_GRACE = 3.0
"""[s] a child whose launcher died has this long to stop cleanly before it is ended."""
PARENT_POLL = 0.5
"""[s] between two looks at the parent id (the fallback watch)."""
_PR_SET_PDEATHSIG = 1


def _load_prctl():
    """libc's ``prctl``, looked up in the launcher before any fork (the child then only
    calls it); None where there is none (not Linux)."""
    with contextlib.suppress(OSError, AttributeError):
        return ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True).prctl
    return None


_PRCTL = _load_prctl()


def die_with_parent(parent: int) -> None:
    """``preexec_fn`` of a launcher's child, ``functools.partial(die_with_parent,
    os.getpid())`` (runs in the child between fork and exec, forked from the launcher's
    main thread: the signal follows the thread that forked): have the kernel send SIGTERM
    when the parent dies, and die at once if it already has."""
    if _PRCTL is not None:
        _PRCTL(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != parent:  # the launcher died before the prctl took hold
        os._exit(1)


def watch_parent(stop: threading.Event | None = None) -> threading.Thread | None:
    """If ``LTL_FLEET_PARENT`` names this process's launcher: a daemon thread that, once
    the launcher is gone, sends this process SIGTERM (its node stops cleanly) and ends it
    `PARENT_GRACE` [s] later if it is still there. None when no launcher is named."""
    # Read once and removed: what this process starts itself has a parent of its own.
    try:
        parent = int(os.environ.pop(PARENT_ENV, "0") or 0)
    except ValueError:
        return None
    if parent <= 0:
        return None

    stop = stop or threading.Event()

    def watch() -> None:
        while os.getppid() == parent:
            if stop.wait(PARENT_POLL):
                return
        log.warning("the launcher (pid %d) is gone: stopping", parent)
        os.kill(os.getpid(), signal.SIGTERM)
        threading.Event().wait(PARENT_GRACE)
        log.error("still running %.0f s after the launcher died: exiting", PARENT_GRACE)
        faulthandler.dump_traceback(all_threads=True)  # what held it, into its log
        os._exit(1)

    thread = threading.Thread(target=watch, name="parent-watch", daemon=True)
    thread.start()
    return thread


def stop_on_signals() -> threading.Event:
    """An event that SIGINT and SIGTERM set (instead of raising), so a node's loop can end
    cleanly: send its last zero command, undeclare, close the session. SIGUSR1 writes every
    thread's stack to stderr (the node's log) without stopping it: what a launcher asks for
    before it kills a node that did not stop, so a hang can be read afterwards."""
    stop = threading.Event()
    if hasattr(signal, "SIGUSR1"):
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    # The handler runs in the main thread between two bytecodes, possibly while that thread
    # holds the event's own lock (inside ``stop.wait()``, right after taking it back): an
    # ``Event.set`` there waits for itself for ever (seen once under load: a simulator that
    # did not stop on SIGTERM). So the handler only puts the signal into a queue whose put
    # is reentrant, and a thread of its own sets the event.
    received: queue.SimpleQueue[int] = queue.SimpleQueue()

    def relay() -> None:
        while True:
            received.get()
            stop.set()

    threading.Thread(target=relay, name="signals", daemon=True).start()

    def handler(signum: int, frame: object) -> None:
        received.put(signum)

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop
