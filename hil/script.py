"""Scripted operators: timed teleop scripts for demos, tests and the experiment scenarios.

A script is a text file, one entry per line, ``#`` starts a comment (anywhere on a line)::

    # t [s]  vx [m/s]  vy [m/s]  w [rad/s]     body frame: vx forward, vy left, w ccw
    10.0     0.4       0.0       0.0           from t = 10 s: hold (0.4, 0, 0), deadman held
    14.0     release                           from t = 14 s: deadman released
    60.0     0.0       0.0       0.8           spin
    64.0     end                               released; the script is over

* ``t vx vy w``: from ``t`` until the next entry, the deadman is held and the twist is sent.
* ``t release``: from ``t`` the deadman is released (nothing is published).
* ``t end``: released, and the script is finished (the joystick node exits); optional, it
  must be the last entry. The last entry must be ``release`` or ``end``, so a script never
  drives a robot for ever.

Times are relative to the script's start on the node's clock (``--script-start``: by
default 0 on the simulated clock, i.e. scenario time, or the moment the node starts on the
wall clock). They must be >= 0 and strictly increase. Before the first entry the deadman is
released. Velocities must be within the human limits (``hil.v_max``, ``hil.w_max``).
Errors are `ScriptError`: ``file:line: ...`` naming the token.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass
from pathlib import Path

from hil.errors import ScriptError
from hil.teleop import RELEASED, InputSample

__all__ = ["ScriptEntry", "TeleopScript", "load_script", "parse_script"]

_KEYWORDS = ("release", "end")
_FIELDS = ("t", "vx", "vy", "w")


@dataclass(frozen=True, slots=True)
class ScriptEntry:
    """One line: from ``t`` [s] hold ``command`` (body frame) with the deadman, or release it
    (``command`` None); ``line`` is the 1-based line number in the file."""

    t: float
    command: tuple[float, float, float] | None
    line: int


@dataclass(frozen=True, slots=True)
class TeleopScript:
    """A parsed script (module docstring); ``source`` names the file in messages."""

    source: str
    entries: tuple[ScriptEntry, ...]

    @property
    def end_time(self) -> float:
        """[s] script time of the last entry (a release); the script is over after it."""
        return self.entries[-1].t

    def finished(self, t: float) -> bool:
        """Whether script time ``t`` [s] is at or past the last entry."""
        return t >= self.end_time

    def sample(self, t: float) -> InputSample:
        """The operator's input at script time ``t`` [s]."""
        times = [e.t for e in self.entries]
        i = bisect.bisect_right(times, t) - 1
        if i < 0:
            return RELEASED
        command = self.entries[i].command
        if command is None:
            return RELEASED
        return InputSample(*command, True)

    def active_intervals(self) -> list[tuple[float, float, tuple[float, float, float]]]:
        """``(start, end, command)`` of every stretch with the deadman held [s]."""
        out = []
        for a, b in itertools.pairwise(self.entries):
            if a.command is not None:
                out.append((a.t, b.t, a.command))
        return out


def _number(token: str, what: str, where: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise ScriptError(f"{where}: {what} {token!r} is not a number") from None
    if not math.isfinite(value):
        raise ScriptError(f"{where}: {what} {token!r} is not a finite number")
    return value


def parse_script(
    text: str, source: str = "<script>", v_max: float = 0.5, w_max: float = 0.8
) -> TeleopScript:
    """Parse a script's text; ``v_max`` [m/s] and ``w_max`` [rad/s] are the human limits
    each velocity must respect. Raises `ScriptError` naming ``source:line`` and the token."""
    entries: list[ScriptEntry] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        tokens = raw.split("#", 1)[0].split()
        if not tokens:
            continue
        where = f"{source}:{number}"
        t = _number(tokens[0], "time", where)
        if t < 0:
            raise ScriptError(f"{where}: time {tokens[0]!r} is negative")
        if entries and t <= entries[-1].t:
            raise ScriptError(
                f"{where}: time {tokens[0]!r} is not after the previous entry's "
                f"{entries[-1].t:g} s (line {entries[-1].line})"
            )
        if len(tokens) == 2 and tokens[1].lower() in _KEYWORDS:
            entries.append(ScriptEntry(t, None, number))
            if tokens[1].lower() == "end":
                _check_nothing_after(text, number, source)
                break
            continue
        if len(tokens) == 2:
            raise ScriptError(
                f"{where}: {tokens[1]!r} is not 'release' or 'end' (expected 't vx vy w', "
                "'t release' or 't end')"
            )
        if len(tokens) != 4:
            extra = f"; unexpected {tokens[4]!r}" if len(tokens) > 4 else ""
            raise ScriptError(
                f"{where}: expected 't vx vy w', 't release' or 't end', got {len(tokens)} "
                f"tokens{extra}"
            )
        values = []
        for name, token, limit, unit in zip(
            _FIELDS[1:], tokens[1:], (v_max, v_max, w_max), ("m/s", "m/s", "rad/s"), strict=True
        ):
            value = _number(token, name, where)
            if abs(value) > limit + 1e-12:
                raise ScriptError(
                    f"{where}: {name} {token!r} exceeds the human limit {limit:g} {unit}"
                )
            values.append(value)
        entries.append(ScriptEntry(t, (values[0], values[1], values[2]), number))
    if not entries:
        raise ScriptError(f"{source}: no entries (expected lines of 't vx vy w')")
    if entries[-1].command is not None:
        raise ScriptError(
            f"{source}:{entries[-1].line}: the last entry must be 't release' or 't end', or "
            "the robot would be driven for ever"
        )
    return TeleopScript(source, tuple(entries))


def _check_nothing_after(text: str, end_line: int, source: str) -> None:
    for number, raw in enumerate(text.splitlines(), start=1):
        if number <= end_line:
            continue
        tokens = raw.split("#", 1)[0].split()
        if tokens:
            raise ScriptError(
                f"{source}:{number}: {tokens[0]!r} after 'end' (line {end_line}); 'end' must be "
                "the last entry"
            )


def load_script(path: str | Path, v_max: float = 0.5, w_max: float = 0.8) -> TeleopScript:
    """Read and parse a script file (the one file access of this module)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScriptError(f"{p}: cannot read the teleop script: {exc}") from None
    return parse_script(text, str(p), v_max, w_max)
