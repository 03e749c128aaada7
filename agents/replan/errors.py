"""Typed errors of the re-planning core; each derives from `protocol.errors.FleetError` and
the matching built-in.

Not finding a local path is not an error: `LocalTrajectory.solve` returns a result with a
status (`ReplanStatus`). These exceptions are for inputs the core cannot act on at all.
"""

from __future__ import annotations

from protocol.errors import FleetError

__all__ = ["ReplanError", "ReplanInputError"]


class ReplanError(FleetError):
    """Root of the re-planning core's errors."""


class ReplanInputError(ReplanError, ValueError):
    """An input the re-planning core cannot use: a non-finite pose, a pose outside the
    workspace or in another region than its belief, a timed trajectory whose times do not
    increase, a negative clearance or speed."""
