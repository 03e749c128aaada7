"""An agent fed one mocap frame per step observes what it observed fed every body's pose
one message at a time (`agents.observer.ObservationBuilder.on_frame`): same positions, same
velocity estimates, same tracking, while the tracker takes a fraction of the frames."""

from __future__ import annotations

import math

import numpy as np

from agents.observer import MocapIntake, ObservationBuilder
from protocol.messages import MocapFrame, Pose
from protocol.scenario import load_scenario

RATE = 100.0  # [Hz] mocap
TICK = 10.0  # [Hz] control


def _frames(rng: np.random.Generator, bodies: tuple[str, ...], seconds: float):
    """Bodies on random smooth walks; ``rosie1`` untracked during [0.83, 1.27] s."""
    n = len(bodies)
    pos = rng.uniform(-2, 2, (n, 2))
    vel = rng.uniform(-0.3, 0.3, (n, 2))
    for k in range(int(seconds * RATE)):
        t = k / RATE
        vel += rng.normal(0, 0.02, (n, 2))
        pos += vel / RATE
        lost = 0.83 <= t <= 1.27
        tracked = tuple(not (b == "rosie1" and lost) for b in bodies)
        x = tuple(float(p[0]) if ok else math.nan for p, ok in zip(pos, tracked, strict=True))
        y = tuple(float(p[1]) if ok else math.nan for p, ok in zip(pos, tracked, strict=True))
        yaw = tuple(0.1 * k if ok else math.nan for ok in tracked)
        yield MocapFrame(t, bodies, x, y, yaw, tracked)


def test_frames_observe_what_per_body_poses_observe() -> None:
    scenario = load_scenario("exp1_commfree_human")  # rosie0, rosie1, human0
    bodies = ("rosie0", "rosie1", "human0", "visitor")  # a body the scenario does not know
    by_pose = ObservationBuilder(scenario, "rosie0")
    by_frame = ObservationBuilder(scenario, "rosie0")
    taken = 0
    original = by_frame.mocap._take_frame

    def counting(frame):
        nonlocal taken
        taken += 1
        original(frame)

    by_frame.mocap._take_frame = counting
    compared = lost = 0
    frames = list(_frames(np.random.default_rng(3), bodies, 3.0))
    for k, frame in enumerate(frames):
        for pose in frame.poses():
            by_pose.on_pose(pose)
        by_frame.on_frame(frame)
        if k % int(RATE / TICK) == 3:  # a tick between two frames' anchors
            now = frame.t + 0.004
            a, b = by_pose.build(now), by_frame.build(now)
            assert a.pose == b.pose and a.pose_problem == b.pose_problem
            assert a.others == b.others, (frame.t, a.others, b.others)
            compared += 1
            lost += any(not o.tracked for o in a.others)
    assert compared == 30 and lost >= 4  # the dropout was seen, and its end
    assert taken <= 0.4 * len(frames), taken  # the anchors (every 50 ms), ticks, changes


def test_an_untracked_own_body_in_the_newest_frame_stops_the_robot() -> None:
    builder = ObservationBuilder(load_scenario("exp1_local"), "rosie0")
    builder.on_frame(MocapFrame(1.0, ("rosie0",), (0.0,), (0.0,), (0.0,), (True,)))
    builder.on_frame(MocapFrame(1.01, ("rosie0",), (math.nan,), (math.nan,), (math.nan,), (False,)))
    obs = builder.build(1.02)
    assert obs.pose is None and obs.pose_problem == "untracked"
    builder.on_pose(Pose(1.03, "rosie0", 0.1, 0.0, 0.0))
    assert builder.build(1.04).pose == (0.1, 0.0, 0.0)


def test_builders_sharing_one_intake_observe_what_their_own_would() -> None:
    """The lockstep runner feeds one `MocapIntake` for every agent: each robot's observation
    is the one its own intake gives, its own pose taken out of the others."""
    scenario = load_scenario("exp1_commfree_human")
    bodies = ("rosie0", "rosie1", "human0")
    shared = MocapIntake()
    together = {r: ObservationBuilder(scenario, r, shared) for r in ("rosie0", "rosie1")}
    alone = {r: ObservationBuilder(scenario, r) for r in ("rosie0", "rosie1")}
    for k, frame in enumerate(_frames(np.random.default_rng(7), bodies, 2.0)):
        shared.on_frame(frame)
        for b in alone.values():
            b.on_frame(frame)
        if k % 10 == 0:
            for r in together:
                a, b = together[r].build(frame.t), alone[r].build(frame.t)
                assert (a.pose, a.pose_problem, a.others) == (b.pose, b.pose_problem, b.others)
                assert [o.id for o in a.others] == [x for x in bodies if x != r]
    assert together["rosie0"].tracker is together["rosie1"].tracker
