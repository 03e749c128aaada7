"""The edge test's geometric checks decide as the array form of their definition
(`agents.replan.motion_check`, checks 2 and 3 and the escape rule): at the edge's
``substeps + 1`` instants, each constraint ``f = distance - clearance`` must stay at least
``min(margin, f at the edge's start)``. The checker evaluates this in plain floats; the
oracle here evaluates it in NumPy from the workspace, the belief's trap regions and the
obstacles' own samples, without the checker's boxes or timeline."""

from __future__ import annotations

import math

import numpy as np

from agents.planning.planner import RobotPlanner
from agents.planning.tracking import Belief
from agents.replan import MovingDisc, TimedTrajectory
from agents.replan.local_trajectory import LocalTrajectory
from agents.replan.motion_check import REJECT_OBSTACLE, REJECT_STATIC, MotionChecker
from agents.replan.obstacles import Obstacle
from protocol.scenario import Scenario
from tests.replan.conftest import box_distance


def _holds(f: np.ndarray, margin: np.ndarray | float) -> bool:
    """``f``: instants x constraints; the escape rule of the module under test."""
    return bool(np.all(f >= np.minimum(margin, f[0])))


def _oracle(
    sc: Scenario,
    planner: RobotPlanner,
    chk: MotionChecker,
    belief: Belief,
    obstacles: list[Obstacle],
    t: float,
    edge: tuple[float, float, float, float],
    depth: int,
) -> int:
    """The verdict for an edge inside one cell (the belief does not change along it):
    `REJECT_STATIC`, `REJECT_OBSTACLE` or 0 (kept)."""
    x0, y0, x1, y1 = edge
    s = np.linspace(0.0, 1.0, chk.substeps + 1)
    px, py = x0 + s * (x1 - x0), y0 + s * (y1 - y0)
    ws = sc.workspace
    wx0, wy0, wx1, wy1 = ws.bounds
    half = 0.5 * chk.robot.footprint
    static = [px - wx0, wx1 - px, py - wy0, wy1 - py]  # the centre's distance to each wall
    static = [d - half for d in static]
    static += [box_distance(ws.box(r), px, py) - half for r in sorted(ws.blocked)]
    if chk.replan.trap_margin > 0.0:
        static += [
            box_distance(ws.box(r), px, py) - chk.replan.trap_margin
            for r in sorted(planner.trap_regions(belief))
        ]
    static_margin = 0.5 * chk.speed * chk.h + chk.sagitta
    if not _holds(np.column_stack(static), static_margin):
        return REJECT_STATIC
    times = t + chk.h * (depth * chk.substeps + np.arange(chk.substeps + 1))
    for ob in obstacles:
        c, r = ob.sample(times)
        f = np.hypot(px - c[:, 0], py - c[:, 1]) - r
        if not _holds(f[:, None], (chk.speed + ob.speed) * 0.5 * chk.h + chk.sagitta):
            return REJECT_OBSTACLE
    return 0


def _obstacles(rng: np.random.Generator, x: float, y: float, t: float) -> list[Obstacle]:
    """0-3 bodies within 1.2 m of ``(x, y)``: standing, walking, or a timed trajectory."""
    out: list[Obstacle] = []
    for j in range(int(rng.integers(0, 4))):
        a, d = rng.uniform(0, 2 * math.pi), rng.uniform(0.3, 1.2)
        ox, oy = x + d * math.cos(a), y + d * math.sin(a)
        kind = rng.integers(0, 3)
        if kind == 0:
            out.append(MovingDisc(ox, oy, 0.6))
        elif kind == 1:
            v = rng.uniform(-0.5, 0.5, 2)
            out.append(MovingDisc(ox, oy, 0.6, vx=v[0], vy=v[1], growth=0.2, horizon=3.0, t=t))
        else:
            pts = tuple((t + 0.1 * i, ox - 0.03 * i, oy + 0.02 * i) for i in range(31))
            out.append(TimedTrajectory(pts, 0.6, id=f"t{j}"))
    return out


def test_the_edge_checks_decide_as_their_array_form(cases) -> None:
    """Seeded property over every robot of the thesis scenarios and of a scenario with
    blocked regions: random live beliefs, edges anywhere in the belief's cell (near walls,
    blocked regions and trap regions, roots inside the margins too), 0-3 obstacles of each
    kind. The checker's verdict is the oracle's on every edge, and every verdict occurs."""
    rng = np.random.default_rng(17)
    verdicts = {0: 0, REJECT_STATIC: 0, REJECT_OBSTACLE: 0}
    for trial in range(240):
        sc, planner, local = cases[trial % len(cases)]
        assert isinstance(local, LocalTrajectory)
        chk = local.checker
        belief = planner.random_live_walk(rng, int(rng.integers(0, 10)))
        bx0, by0, bx1, by1 = sc.workspace.box(belief.region)
        x, y = rng.uniform(bx0 + 1e-3, bx1 - 1e-3), rng.uniform(by0 + 1e-3, by1 - 1e-3)
        t = float(rng.uniform(0.0, 30.0))
        obstacles = _obstacles(rng, x, y, t)
        root = chk.begin((x, y, 0.0), belief, obstacles, t, local.reach)
        for _ in range(25):
            x0 = float(np.clip(x + rng.uniform(-0.3, 0.3), bx0 + 1e-3, bx1 - 1e-3))
            y0 = float(np.clip(y + rng.uniform(-0.3, 0.3), by0 + 1e-3, by1 - 1e-3))
            x1 = float(np.clip(x0 + rng.uniform(-0.3, 0.3), bx0 + 1e-3, bx1 - 1e-3))
            y1 = float(np.clip(y0 + rng.uniform(-0.3, 0.3), by0 + 1e-3, by1 - 1e-3))
            depth = int(rng.integers(0, chk.max_depth))
            got = chk.edge(x0, y0, x1, y1, depth, root)
            want = _oracle(sc, planner, chk, belief, obstacles, t, (x0, y0, x1, y1), depth)
            assert (got if got < 0 else 0) == want, (planner.robot_id, belief, (x0, y0, x1, y1))
            verdicts[want] += 1
    assert min(verdicts.values()) >= 200, verdicts  # every verdict exercised
