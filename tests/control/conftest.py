"""Fixtures of the control-core tests: the thesis scenarios and a zero-order-hold simulator
that integrates `protocol.kinematics.step_exact` at 0.01 s under commands held for one
10 Hz control period, as the simulator does."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from protocol.kinematics import step_exact
from protocol.scenario import Scenario, load_scenario

SUBSTEP = 0.01  # [s] integration step of the test simulator

Hold = Callable[[tuple[float, float, float], tuple[float, float, float], float], np.ndarray]


@pytest.fixture(scope="session")
def exp1() -> Scenario:
    """Thesis experiment 1 (5 x 6 grid of 1 m regions, origin at R15's centre)."""
    return load_scenario("exp1_local")


@pytest.fixture(scope="session")
def exp2() -> Scenario:
    """Thesis experiment 2.2, communication-free, R20 a trap region."""
    return load_scenario("exp2_commfree")


def _hold(
    state: tuple[float, float, float], command: tuple[float, float, float], period: float
) -> np.ndarray:
    """States ``(n, 3)`` after each 0.01 s substep of holding the body twist ``command`` for
    ``period`` [s] from ``state``; the last row is the state at the end of the period."""
    n = round(period / SUBSTEP)
    out = np.empty((n, 3))
    x, y, theta = state
    vx, vy, w = command
    for i in range(n):
        x, y, theta = step_exact(x, y, theta, vx, vy, w, SUBSTEP)
        out[i] = (x, y, theta)
    return out


@pytest.fixture(scope="session")
def hold() -> Hold:
    """``hold(state, command, period) -> (n, 3)`` substep states (see `_hold`)."""
    return _hold
