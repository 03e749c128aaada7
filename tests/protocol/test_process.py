"""Stopping children: a child that ignores SIGTERM leaves its stacks in its log before it is
killed (`fleet.processes.ChildProcesses.stop`, `protocol.process.stop_on_signals`)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fleet.processes import ChildProcesses

pytestmark = pytest.mark.process

HUNG = """
import threading, time
from protocol.process import stop_on_signals
stop = stop_on_signals()   # SIGTERM only sets this event, which nothing looks at


def stuck_in_a_handler():
    threading.Event().wait(60)


threading.Thread(target=stuck_in_a_handler, name="handler", daemon=True).start()
print("ready", flush=True)
time.sleep(60)
"""

POLITE = """
from protocol.process import stop_on_signals
stop = stop_on_signals()
print("ready", flush=True)
stop.wait(60)
"""


def test_a_child_that_does_not_stop_writes_its_stacks_before_it_is_killed(tmp_path: Path):
    children = ChildProcesses(tmp_path)
    try:
        children.start("hung", [sys.executable, "-c", HUNG])
        children.wait_ready("hung", "ready", 30)
        assert children.stop("hung", timeout=1.0) == -9  # killed: it did not stop
        log = children.children["hung"].log.read_text()
        assert "most recent call first" in log, log
        # Every thread: the main one in its sleep, the other in its wait.
        assert "stuck_in_a_handler" in log and "<module>" in log, log
    finally:
        children.stop_all()


def test_a_child_that_stops_is_not_asked_for_its_stacks(tmp_path: Path):
    children = ChildProcesses(tmp_path)
    try:
        children.start("polite", [sys.executable, "-c", POLITE])
        children.wait_ready("polite", "ready", 30)
        assert children.stop("polite", timeout=10.0) == 0
        assert "most recent call first" not in children.children["polite"].log.read_text()
    finally:
        children.stop_all()


SIGNAL_INSIDE_WAIT = """
import signal
from protocol.process import stop_on_signals
stop = stop_on_signals()
handler = signal.getsignal(signal.SIGTERM)
with stop._cond:  # the main thread holds the event's lock, as inside stop.wait()
    handler(signal.SIGTERM, None)  # the signal lands right there
print("stopped" if stop.wait(10) else "not stopped", flush=True)
"""


def test_a_signal_landing_inside_the_wait_for_it_still_stops_the_node() -> None:
    """A SIGTERM handled while the main thread is inside ``stop.wait()``, holding the event's
    lock, stops the node: an ``Event.set`` in the handler itself waited for that lock for
    ever (a simulator that did not stop under load)."""
    done = subprocess.run(
        [sys.executable, "-c", SIGNAL_INSIDE_WAIT], capture_output=True, text=True, timeout=60
    )
    assert done.stdout.strip() == "stopped", (done.stdout, done.stderr)
