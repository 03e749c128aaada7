"""Test harness for tests that start real processes: free loopback ports, a process group
that waits for readiness lines with deadlines and always stops what it started."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

__all__ = ["ProcessGroup", "free_port", "ltl_fleet_command", "wait_until"]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ltl_fleet_command() -> list[str]:
    """How to run the `ltl-fleet` console script of the interpreter running the tests."""
    script = Path(sys.executable).with_name("ltl-fleet")
    if script.is_file():
        return [str(script)]
    found = shutil.which("ltl-fleet")
    return [found] if found else [sys.executable, "-m", "fleet.cli"]


def wait_until(predicate: Callable[[], object], timeout: float, interval: float = 0.02) -> bool:
    """Poll ``predicate`` until it is truthy or ``timeout`` [s] passes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())


class ProcessGroup:
    """Processes started for one test; `stop_all` (also on exit of the ``with``) sends
    SIGTERM, waits, then SIGKILLs whatever is left. Output goes to log files kept for
    failure messages."""

    def __init__(self) -> None:
        self._dir = Path(tempfile.mkdtemp(prefix="ltl-fleet-test-"))
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()

    def start(
        self, name: str, argv: Sequence[str], env: dict[str, str] | None = None
    ) -> subprocess.Popen:
        log = self._dir / f"{name}.log"
        full_env = dict(os.environ)
        full_env["PYTHONUNBUFFERED"] = "1"
        if env:
            full_env.update(env)
        with open(log, "wb") as out:
            proc = subprocess.Popen(
                list(argv),
                stdout=out,
                stderr=subprocess.STDOUT,
                env=full_env,
                start_new_session=True,
            )
        self.procs[name] = proc
        self.logs[name] = log
        return proc

    def output(self, name: str) -> str:
        try:
            return self.logs[name].read_text(errors="replace")
        except OSError:
            return ""

    def wait_for_output(self, name: str, text: str, timeout: float) -> bool:
        proc = self.procs[name]
        return wait_until(
            lambda: text in self.output(name) or proc.poll() is not None, timeout
        ) and (text in self.output(name))

    def stop(self, name: str, timeout: float = 10.0, sig: int = signal.SIGTERM) -> int | None:
        proc = self.procs.get(name)
        if proc is None:
            return None
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, sig)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)
        return proc.returncode

    def stop_all(self) -> None:
        for name in reversed(list(self.procs)):
            self.stop(name)

    def describe(self) -> str:
        """Every process's exit code and the tail of its log, for assertion messages."""
        parts = []
        for name, proc in self.procs.items():
            tail = "\n".join(self.output(name).splitlines()[-25:])
            parts.append(f"--- {name} (exit {proc.poll()}) ---\n{tail}")
        return "\n".join(parts)
