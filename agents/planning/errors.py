"""Errors of the planning core, each a `FleetError` and the matching built-in.

The CLI prints any of them as one line; the agent catches them by type.
"""

from __future__ import annotations

from protocol.errors import FleetError

__all__ = ["PlanningError", "TaskError", "TrackingError", "UnsatisfiableError"]


class TaskError(FleetError, ValueError):
    """A task formula that cannot be used: a syntax error (with its column and token), an
    operator outside LTL, or an atomic proposition the scenario does not declare."""


class UnsatisfiableError(FleetError, RuntimeError):
    """No run of the robot's transition system satisfies its task (from the given states):
    the formula itself is unsatisfiable, or the workspace (blocked regions, walls) leaves
    no reachable accepting cycle. ``reason`` is the explanation without the robot prefix."""

    def __init__(self, reason: str, robot: str = "") -> None:
        self.reason = reason
        self.robot = robot
        super().__init__(f"robot {robot}: {reason}" if robot else reason)


class TrackingError(FleetError, ValueError):
    """An observation the Büchi-state tracker cannot interpret: a move between regions that
    are not adjacent in the transition system (a jump), or a load change no action allows."""


class PlanningError(FleetError, ValueError):
    """A query with an argument outside the planner's model: an unknown or statically
    blocked region, an unknown load state, a plan from another planner."""
