"""Fixtures and independent oracles for the re-planning tests.

`verify_path` checks a returned local path without the code under test: the region trace the
robot's centre really passes through (dense samples, `Workspace.region_at`) replayed through
the planner's tracker, the clearances at dense times, and the kinematics of every edge.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest

from agents.planning.planner import RobotPlanner
from agents.planning.tracking import Belief
from agents.replan.local_trajectory import LocalPath, LocalTrajectory
from agents.replan.obstacles import Obstacle
from protocol.kinematics import step_exact
from protocol.scenario import Scenario, load_scenario, parse_scenario

DENSE = 100  # dense samples per edge in the oracles


def blocked_scenario() -> Scenario:
    """5 x 6 grid with static obstacles R16 and R9 and a trap region R20 (``[] !R20``)."""
    doc = {
        "name": "replan-blocked",
        "workspace": {"rows": 5, "cols": 6, "cell": 1.0, "origin": "R15", "blocked": ["R16", "R9"]},
        "robots": [
            {"id": "r0", "start": "R13", "task": "[]<> R8 && []<> R29 && [] !R20", "priority": 0}
        ],
    }
    return parse_scenario(doc, "replan-blocked")


@pytest.fixture(scope="session")
def exp1() -> Scenario:
    return load_scenario("exp1_local")


@pytest.fixture(scope="session")
def exp2() -> Scenario:
    return load_scenario("exp2_local")


@pytest.fixture(scope="session")
def cases(exp1: Scenario, exp2: Scenario) -> list[tuple[Scenario, RobotPlanner, LocalTrajectory]]:
    """Every robot of the thesis scenarios and of `blocked_scenario`, with its solver."""
    out = []
    for sc in (exp1, exp2, blocked_scenario()):
        for spec in sc.robots:
            planner = RobotPlanner.from_scenario(sc, spec.id)
            out.append((sc, planner, LocalTrajectory.from_scenario(sc, spec.id, planner)))
    return out


def box_distance(box: Sequence[float], x: np.ndarray, y: np.ndarray) -> np.ndarray:
    dx = np.maximum(np.maximum(box[0] - x, x - box[2]), 0.0)
    dy = np.maximum(np.maximum(box[1] - y, y - box[3]), 0.0)
    return np.hypot(dx, dy)


def wall_distance(sc: Scenario, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    x0, y0, x1, y1 = sc.workspace.bounds
    return np.minimum.reduce([x - x0, x1 - x, y - y0, y1 - y])


def verify_path(
    sc: Scenario,
    planner: RobotPlanner,
    local: LocalTrajectory,
    path: LocalPath,
    belief: Belief,
    obstacles: Sequence[Obstacle],
) -> None:
    """Every property a returned path must have (module docstring). The root must satisfy
    every clearance by more than the checker's margins (the test builds it so)."""
    ws = sc.workspace
    p = sc.robot(planner.robot_id).params
    tau = sc.replan.tau_s
    n = path.size
    assert path.beliefs[0] == belief
    assert np.allclose(path.times, tau * np.arange(n))
    # Region trace as the code reports it, through the tracker.
    b = belief
    for k, entered in enumerate(path.entered):
        for r in entered:
            b = planner.advance(b, r)
            assert b.states, f"belief emptied entering {r}"
            assert planner.potential(r, b.states) < math.inf, f"trap entering {r}"
        assert b == path.beliefs[k + 1]
    assert b == path.end_belief
    # Region trace the centre really passes through (dense), through the tracker.
    b = belief
    for k in range(n - 1):
        s = np.linspace(0.0, 1.0, DENSE + 1)
        xs = path.states[k, 0] + s * (path.states[k + 1, 0] - path.states[k, 0])
        ys = path.states[k, 1] + s * (path.states[k + 1, 1] - path.states[k, 1])
        for x, y in zip(xs, ys, strict=True):
            r = ws.region_at(float(x), float(y))
            assert r is not None and r not in ws.blocked
            if r != b.region:
                b = planner.advance(b, r)
                assert b.states and planner.potential(r, b.states) < math.inf, (
                    f"dense trace enters {r} with no live state"
                )
        # Footprint off walls and blocked regions, trap margin to the ends' trap regions.
        assert np.all(wall_distance(sc, xs, ys) >= 0.5 * p.footprint - 1e-9)
        for r in ws.blocked:
            assert np.all(box_distance(ws.box(r), xs, ys) >= 0.5 * p.footprint - 1e-9)
        traps = planner.trap_regions(path.beliefs[k]) | planner.trap_regions(path.beliefs[k + 1])
        for r in traps:
            assert np.all(box_distance(ws.box(r), xs, ys) >= local.params.trap_margin - 1e-9), r
        # Kinematics: one edge of at most tau_s, inside the input bounds, exact landing.
        d = path.states[k + 1] - path.states[k]
        assert math.hypot(d[0], d[1]) <= local.step + 1e-12
        assert abs(d[2]) <= local.turn + 1e-12
        vx, vy, w = path.body_inputs[k]
        assert abs(vx) <= p.v_max + 1e-9 and abs(vy) <= p.v_max + 1e-9
        assert abs(w) <= p.w_max + 1e-9
        end = step_exact(*path.states[k], vx, vy, w, tau)
        assert np.allclose(end, path.states[k + 1], atol=1e-9)
    # Clearance to every obstacle at dense times (matching times for trajectories).
    ts = path.t0 + np.linspace(0.0, path.duration, max(2, DENSE * (n - 1) + 1))
    poses = np.array([path.pose_at(float(t))[:2] for t in ts])
    for ob in obstacles:
        c, r = ob.sample(ts)
        f = np.hypot(poses[:, 0] - c[:, 0], poses[:, 1] - c[:, 1]) - r
        assert f.min() >= -1e-9, f"too close to {ob.id}: {f.min():.4f} m"
