"""Typed errors of the human-in-the-loop package; each derives from
`protocol.errors.FleetError` and the matching built-in, so callers can catch either, and the
CLI prints them as one line."""

from __future__ import annotations

from protocol.errors import FleetError

__all__ = [
    "GamepadError",
    "HilError",
    "KeyboardError",
    "MixingInputError",
    "MixingSettingsError",
    "ScriptError",
]


class HilError(FleetError):
    """Root of the human-in-the-loop errors."""


class MixingSettingsError(HilError, ValueError):
    """Mixed-initiative settings that are valid one by one but not together (e.g. a ``d_s``
    smaller than the clearance the safety filter keeps, so the human would still have
    authority where the filter must already act)."""


class MixingInputError(HilError, ValueError):
    """A call of the mixing law it cannot act on: a non-finite own pose or autonomous command,
    or a trap region that is not a region name or a box. The agent must stop the robot
    instead (as for `agents.control.errors.StateError`)."""


class ScriptError(HilError, ValueError):
    """A teleop script that cannot be used; the message starts with ``file:line:`` and names
    the offending token."""


class GamepadError(HilError, RuntimeError):
    """No usable gamepad: the message lists the input devices found, or says that none were
    found or that they cannot be read (permissions)."""


class KeyboardError(HilError, RuntimeError):
    """``--keyboard`` without a terminal on standard input."""
