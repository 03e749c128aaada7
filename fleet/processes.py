"""Child processes of the launcher: start, wait for readiness, stop, and never leak.

Each child runs in its own process group, so stopping it reaches whatever it started too,
and nothing the launcher did not start is ever signalled. Each child also dies with the
launcher however the launcher dies, SIGKILL included (`protocol.process.die_with_parent`,
and the child's own watch of its parent as the fallback). Output goes to a log file per
child in the run directory (the launcher's terminal stays readable).
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from protocol.errors import FleetError
from protocol.process import PARENT_ENV, die_with_parent

__all__ = [
    "PACKAGES_ROOT",
    "Child",
    "ChildError",
    "ChildProcesses",
    "free_port",
    "ltl_fleet_argv",
]

log = logging.getLogger(__name__)

STACK_DUMP_WAIT = 1.0
"""[s] a child that did not stop is given to write its stacks before it is killed."""


class ChildError(FleetError, RuntimeError):
    """A child process failed to start or died; the message names it and its log."""


def cpu_seconds(pid: int) -> float | None:
    """User plus system CPU time [s] the process ``pid`` has used so far (Linux
    ``/proc/<pid>/stat``), or None when it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


PACKAGES_ROOT = Path(__file__).resolve().parents[1]
"""The directory this process imported ``fleet`` (and its sibling packages) from: a source
tree, or ``site-packages`` for an installed copy."""


def ltl_fleet_argv() -> list[str]:
    """How to start ``ltl-fleet`` running the same copy of the packages as this process:
    this interpreter, with `PACKAGES_ROOT` first on the module path.

    Not the console script next to the interpreter: that imports whichever copy pip
    installed last, so in a source tree over a non-editable install (what the README's test
    command leaves) a launcher, a benchmark or a test started there drove a stale copy of
    the agents (a benchmark's distributed runs measured an earlier commit's agents while
    its lockstep runs measured the tree's)."""
    boot = (
        f"import sys; sys.path.insert(0, {str(PACKAGES_ROOT)!r}); "
        "from fleet.cli import main; sys.exit(main())"
    )
    return [sys.executable, "-c", boot]


@dataclass
class Child:
    """A started process, its command line and its log file."""

    name: str
    argv: list[str]
    log: Path
    proc: subprocess.Popen = field(repr=False)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self, last: int = 20) -> str:
        try:
            return "\n".join(self.log.read_text(errors="replace").splitlines()[-last:])
        except OSError:
            return ""


class ChildProcesses:
    """The launcher's children, stopped in reverse start order by `stop_all`."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.children: dict[str, Child] = {}

    def start(self, name: str, argv: list[str], env: dict[str, str] | None = None) -> Child:
        log = self.log_dir / f"{name}.log"
        full_env = {
            **os.environ,
            "PYTHONUNBUFFERED": "1",
            PARENT_ENV: str(os.getpid()),
            **(env or {}),
        }
        with open(log, "wb") as out:
            proc = subprocess.Popen(
                argv,
                stdout=out,
                stderr=subprocess.STDOUT,
                env=full_env,
                start_new_session=True,
                preexec_fn=functools.partial(die_with_parent, os.getpid()),
            )
        child = Child(name, argv, log, proc)
        self.children[name] = child
        return child

    def wait_ready(self, name: str, text: str, timeout: float) -> None:
        """Wait until the child prints ``text``; `ChildError` if it dies or times out."""
        child = self.children[name]
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in child.output(200):
                return
            if not child.alive():
                raise ChildError(
                    f"{name} exited with status {child.proc.returncode} before it was ready "
                    f"(log {child.log}):\n{child.output()}"
                )
            time.sleep(0.05)
        raise ChildError(f"{name} was not ready within {timeout:g} s (log {child.log})")

    def stop(self, name: str, timeout: float = 10.0, sig: int = signal.SIGTERM) -> int | None:
        """Send ``sig`` (SIGTERM) to the child's group, wait up to ``timeout`` [s], then
        SIGKILL it, after asking it for its threads' stacks (SIGUSR1, see
        `protocol.process.stop_on_signals`) so its log says where it hung. Returns its exit
        status."""
        child = self.children.get(name)
        if child is None:
            return None
        proc = child.proc
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, sig)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                log.warning(
                    "%s did not stop within %g s: dumping its stacks, killing it", name, timeout
                )
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.pid, signal.SIGUSR1)
                with contextlib.suppress(subprocess.TimeoutExpired):
                    proc.wait(STACK_DUMP_WAIT)
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)
        return proc.returncode

    def stop_all(self, timeout: float = 10.0) -> dict[str, int | None]:
        return {name: self.stop(name, timeout) for name in reversed(list(self.children))}

    def dead(self) -> list[Child]:
        """Children that exited on their own."""
        return [c for c in self.children.values() if not c.alive()]
