"""The root of ltl-fleet's error hierarchy.

Every error a user can cause (a bad scenario, an unreachable router, an unsatisfiable task,
an unknown robot id) derives from `FleetError` as well as from the matching built-in
(``ValueError``, ``RuntimeError`` ...). The CLI prints a `FleetError` as one line and exits
non-zero; anything else is a bug and says so.
"""

from __future__ import annotations

__all__ = ["FleetError"]


class FleetError(Exception):
    """An error with a message meant for the user, naming what was wrong and what was expected."""
