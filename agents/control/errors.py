"""Typed errors of the control core; each derives from `protocol.errors.FleetError` and the
matching built-in, so callers can catch either.

Solver trouble is not an error: every controller returns a result with a status and a safe
command (see `agents.control.mpc.SolveStatus`). These exceptions are for inputs the
controllers cannot act on at all.
"""

from __future__ import annotations

from protocol.errors import FleetError

__all__ = ["ControlError", "NoTaskError", "SettingsError", "StateError", "TaskGeometryError"]


class ControlError(FleetError):
    """Root of the control core's errors."""


class StateError(ControlError, ValueError):
    """A state or command that is not finite or has the wrong shape (e.g. an untracked mocap
    pose passed on as NaN): the caller must stop the robot instead of calling the controller."""


class TaskGeometryError(ControlError, ValueError):
    """A navigation task whose start and goal regions the navigation MPC cannot join without
    crossing a third region (they must be equal or share an edge, thesis 4.3.1)."""


class SettingsError(ControlError, ValueError):
    """Scenario settings that are valid one by one but not together for a controller (e.g. a
    barrier gain too large for the control rate)."""


class NoTaskError(ControlError, RuntimeError):
    """`NavigationMpc.solve` called before a task was set."""
