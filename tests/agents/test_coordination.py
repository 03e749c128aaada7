"""Conflicts, priority waits and deadlock resolution, in closed loop (lockstep world)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from agents.coordination import AGREE_TIME
from agents.core import AgentCore, Observation, Other
from agents.replan.occupancy import STAND_TIME
from fleet.lockstep import Jitter, LockstepRun
from protocol.messages import Event, Pose, RobotState
from protocol.scenario import load_scenario, parse_scenario


def run(scenario, seconds: float):
    lock = LockstepRun(scenario)
    events: list[Event] = []
    poses: dict[str, Pose] = {}
    reached: dict[tuple[str, str], float] = {}

    def sink(key, msg):
        if isinstance(msg, Event):
            events.append(msg)
            if msg.kind == "task" and "entered" in msg.data:
                reached.setdefault((msg.source, msg.data["entered"]), msg.t)
        elif isinstance(msg, Pose):
            poses[msg.body] = msg

    collisions = 0
    while lock.world.t < seconds:
        lock.step(sink)
    collisions = lock.world.stats.collisions
    return lock, events, reached, collisions


@pytest.mark.parametrize("mode", ["priority", "comm_free"])
def test_head_on_swap_in_a_corridor_resolves_within_60_s(mode: str) -> None:
    scenario = dataclasses.replace(load_scenario("corridor_swap"), coordination=mode)
    lock, events, reached, collisions = run(scenario, 60.0)
    assert collisions == 0
    assert reached.get(("a", "R14"), 1e9) <= 60.0 and reached.get(("b", "R8"), 1e9) <= 60.0, reached
    kinds = [(e.source, e.kind, e.data.get("action")) for e in events]
    assert any(k[1] == "deadlock" for k in kinds)
    assert any(k[1] == "deadlock" and k[2] == "yield" for k in kinds)  # into the bay
    assert lock.world.stats.min_robot_robot >= scenario.robots[0].params.safe_distance


def test_conflicts_are_counted_once_per_onset() -> None:
    scenario = load_scenario("corridor_swap")
    core = AgentCore(scenario, "b")
    onsets = 0
    for i, x in enumerate([3.0, 2.0, 1.5, 1.4, 1.35, 3.0, 1.4]):
        out = core.step(
            Observation(0.1 * i, (2.2, 0.0, 0.0), (Other("a", 2.2 - (3.0 - x) - 0.5, 0.0),))
        )
        onsets += sum(e.kind == "conflict" for e in out.events)
    assert core.coord.conflicts.count == onsets == 2


def open_floor():
    """Robot a (priority 0, from R10 to R14) and b (priority 1, from R12 to R8) on a free
    3 x 7 grid: a way around the other robot exists (in a corridor only a give-way does)."""
    return parse_scenario(
        {
            "name": "open-floor",
            "duration": 30,
            "coordination": "priority",
            "workspace": {"rows": 3, "cols": 7, "cell": 1.0, "origin": "R11"},
            "robots": [
                {"id": "a", "start": "R10", "task": "<> R14", "priority": 0},
                {"id": "b", "start": "R12", "task": "<> R8", "priority": 1},
            ],
        },
        "open-floor",
    )


def test_lower_priority_robot_waits_for_the_broadcast_then_plans_around_it() -> None:
    scenario = open_floor()
    core = AgentCore(scenario, "b", timer=lambda: 0.0)
    a = Other("a", 0.2, 0.0)  # 0.8 m: in range, beyond where the filter acts
    out = core.step(Observation(0.0, (1.0, 0.0, 0.0), (a,)))
    assert out.mode == "wait" and (out.vx, out.vy) == (0.0, 0.0)  # a has not broadcast yet
    state = RobotState(
        0.1, 1, "a", 0.2, 0.0, 0.0, "R11", "navigate", 0, ((0.1, 0.2, 0.0), (1.0, 0.3, 0.0))
    )
    out = core.step(Observation(0.1, (1.0, 0.0, 0.0), (a,), {"a": state}))
    assert out.mode == "local" and out.trajectory  # planned around a's committed points
    assert any(e.kind == "replan" and e.data["reason"] == "conflict" for e in out.events)


def test_silent_neighbour_is_waited_for_at_most_wait_timeout() -> None:
    scenario = open_floor()
    core = AgentCore(scenario, "b", timer=lambda: 0.0)
    a = Other("a", 0.2, 0.0)
    t, mode = 0.0, "wait"
    while mode == "wait" and t < 10:
        mode = core.step(Observation(t, (1.0, 0.0, 0.0), (a,))).mode
        t += 0.1
    assert scenario.replan.wait_timeout <= t <= scenario.replan.wait_timeout + 0.3
    assert mode == "local"  # then around it, as around an uncooperative obstacle


def test_highest_priority_robot_moves_freely() -> None:
    scenario = open_floor()
    core = AgentCore(scenario, "a")
    b = Other("b", -0.25, 0.0)
    state = RobotState(0.0, 1, "b", -0.25, 0.0, 0.0, "R11", "navigate", 1)
    out = core.step(Observation(0.0, (-1.0, 0.0, 0.0), (b,), {"b": state}))
    assert out.mode == "navigate"  # b cooperates: it gives way
    assert not any(e.kind == "replan" for e in out.events)
    # A robot that stopped broadcasting is an uncooperative obstacle, even for the highest.
    core = AgentCore(scenario, "a")
    out = core.step(Observation(0.0, (-1.0, 0.0, 0.0), (b,)))
    assert out.mode == "local"


def test_a_robot_driven_off_its_refuge_route_replans_from_where_it_is() -> None:
    # Regression (exp3 run): a person drove a yielding robot away from its refuge route;
    # the refuge's next region then shared no edge with the robot's, and every tick failed.
    scenario = load_scenario("corridor_swap")
    lock = LockstepRun(scenario)
    yields: list[Event] = []

    def sink(key, msg):
        if isinstance(msg, Event) and msg.kind == "deadlock" and msg.data["action"] == "yield":
            yields.append(msg)

    while not yields and lock.world.t < 60.0:
        lock.step(sink)
    assert yields, "the corridor swap should make a robot yield"
    core = lock.cores[yields[0].source]
    assert core.id == "a" and core.coord._refuge == ["R4"] and core.region == "R11"  # the bay
    t = lock.world.t
    x, y, _ = lock.world.true_pose(core.id)
    events = []
    while x < 1.2:  # the human drives it east into R12, off the way to the bay below R11
        x, y, t = x + 0.03, y + 0.3 * (0.0 - y), t + 0.1
        out = core.step(Observation(t, (x, y, 0.0), teleop=(0.3, 0.0, 0.0)))
        events += out.events
    assert core.region == "R12"
    assert any(e.kind == "replan" and e.data["reason"] == "off the refuge route" for e in events)
    assert not core.coord._refuge
    out = core.step(Observation(t + 0.1, (x, y, 0.0)))  # the human lets go
    assert out.mode == "navigate" and out.vx > 0.05  # on to its goal R14, east
    assert not any(e.kind == "fault" for e in [*events, *out.events])


def test_a_local_path_from_before_a_takeover_is_dropped_when_the_human_lets_go() -> None:
    # A local path starts where the robot was; after a person drove it elsewhere, tracking
    # it would pull the robot straight back across whatever lies between.
    scenario = load_scenario("corridor_swap")
    lock = LockstepRun(scenario)
    core = lock.cores["b"]
    while core.coord.path is None and lock.world.t < 40.0:
        lock.step(lambda key, msg: None)
    assert core.coord.path is not None, "b should plan a local path around a"
    x, y, theta = lock.world.true_pose("b")
    t = lock.world.t
    for _ in range(10):  # 0.5 m east in 1 s, well within the path's duration
        x, t = x + 0.05, t + 0.1
        core.step(Observation(t, (x, y, theta), teleop=(0.5, 0.0, 0.0)))
    out = core.step(Observation(t + 0.1, (x, y, theta)))  # let go
    assert core.coord.path is None or core.coord.path.t0 > t  # none, or a new one from here
    assert any(e.kind == "replan" and e.data["reason"] == "requested" for e in out.events)


def test_a_person_walking_at_a_robot_is_evaded_to_its_other_side_when_ours_is_taken() -> None:
    """b stands 5 cm to the right of the line of a person walking at it (down, 0.5 m/s):
    across the walk to the right (west) is the short way out, unless a robot stands there
    (within the safe distance of the step): then across to the person's left (east)."""
    scenario = open_floor()
    core = AgentCore(scenario, "b")
    person = Other("p", 1.05, 0.95, 0.0, -0.5, 0.25, is_human=True)
    obs = Observation(0.0, (1.0, 0.0, 0.0), (person,))
    core.coord._bodies = core.bodies_in_range(obs.pose, obs.others)
    alone = core.coord._evade(obs, [person])
    assert alone is not None and alone.command.vx < -0.3 and abs(alone.command.vy) < 1e-6  # west
    beside = Other("a", 0.3, 0.0)  # 0.7 m west: a step west closes on it
    obs = Observation(0.0, (1.0, 0.0, 0.0), (person, beside))
    core.coord._bodies = core.bodies_in_range(obs.pose, obs.others)
    taken = core.coord._evade(obs, [person, beside])
    assert taken is not None and taken.command.vx > 0.3 and abs(taken.command.vy) < 1e-6  # east


def test_after_a_local_path_the_replan_keeps_out_of_the_way_of_the_robot_in_range() -> None:
    # The crossing's east robot ([]<> R22 && []<> R28) ends a sidestep in R21, below its
    # street's centre row, with west driving east along that row beside it. Of the equally
    # short routes to R22 the plain re-plan drives back up into west's way (R28, R27, ...);
    # the re-plan at the end of the path keeps to the row below.
    scenario = load_scenario("encounters/crossing")
    core = AgentCore(scenario, "east")
    core.executive.observe("R21")
    core.executive.replan()
    plain = core.executive.upcoming(7)
    assert plain[:2] == ("R28", "R27")
    west = Other("west", 2.3, -0.3, vx=0.35)  # in R27, driving to R28
    core.coord._finish_path(Observation(0.0, (3.0, -1.0, 0.0), (west,)))
    assert core.executive.upcoming(7) == ("R20", "R19", "R18", "R17", "R16", "R15", "R22")
    # nobody in range: the plain plan again
    core.coord._finish_path(Observation(0.1, (3.0, -1.0, 0.0), ()))
    assert core.executive.upcoming(7) == plain


def test_a_person_standing_in_our_next_region_is_judged_then_planned_around() -> None:
    """A person stands in R11, the next region of b's route: for `STAND_TIME` the occupancy
    judges whether they hold it, meanwhile no local path (one would only back b off to
    come back and find the region held); then b re-plans around the held region."""
    scenario = open_floor()
    core = AgentCore(scenario, "b", timer=lambda: 0.0)
    here = (1.0, 0.0, 0.0)
    person = Other("p", 0.15, 0.0, radius=0.25, is_human=True)  # 0.85 m ahead, in range
    t, events = 0.0, []
    while t < STAND_TIME - 1e-9:
        out = core.step(Observation(t, here, (person,)))
        assert out.mode == "navigate" and core.coord.path is None, (t, out.mode)
        events += out.events
        t += 0.1
    assert not any(e.kind == "replan" for e in events)
    out = core.step(Observation(t + 0.1, here, (person,)))
    assert any(e.kind == "task" and e.data.get("held") == "R11" for e in out.events)
    assert any(e.kind == "replan" and e.data["reason"] == "occupancy" for e in out.events)
    assert "R11" not in core.executive.upcoming(3)


def test_a_robot_crossing_our_way_ahead_is_waited_for_in_place_then_we_drive_on() -> None:
    # b (priority 1) drives west along the middle row; a (priority 0) drives north across it
    # 0.8 m ahead. Driving on, b would meet a where the two ways cross; standing still, a
    # passes 0.8 m in front of it (more than the safe distance). b holds, rather than a
    # sidestep out and back, and drives on as soon as a has crossed.
    scenario = open_floor()
    core = AgentCore(scenario, "b", timer=lambda: 0.0)
    here = (1.0, 0.0, 0.0)

    def a_at(t: float, y: float) -> tuple[Other, dict[str, RobotState]]:
        state = RobotState(t, 1, "a", 0.2, y, 1.57, "R11", "navigate", 0, ((t, 0.2, y),))
        return Other("a", 0.2, y, vy=0.35), {"a": state}

    a, states = a_at(0.0, -0.6)
    out = core.step(Observation(0.0, here, (a,), states))
    assert out.mode == "wait" and (out.vx, out.vy) == (0.0, 0.0)
    assert any(e.kind == "mode" and e.data.get("reason") == "crossing traffic" for e in out.events)
    assert core.coord.path is None  # no local path: nothing to come back from
    a, states = a_at(0.1, -0.4)  # still crossing
    assert core.step(Observation(0.1, here, (a,), states)).mode == "wait"
    a, states = a_at(0.2, 0.5)  # crossed, still in range
    out = core.step(Observation(0.2, here, (a,), states))
    assert out.mode == "navigate" and out.vx < -0.3  # west at full speed (heading 0)
    assert core.coord.path is None


def test_a_robot_that_comes_at_us_is_not_waited_for_in_place() -> None:
    scenario = open_floor()
    core = AgentCore(scenario, "b", timer=lambda: 0.0)
    state = RobotState(0.0, 1, "a", 0.2, 0.0, 0.0, "R11", "navigate", 0, ((0.0, 0.2, 0.0),))
    a = Other("a", 0.2, 0.0, vx=0.35)  # along the row at b: standing still is no escape
    out = core.step(Observation(0.0, (1.0, 0.0, 0.0), (a,), {"a": state}))
    assert out.mode == "local"


def comm_free_floor(drive_on: bool = True):
    """`open_floor` communication-free, every robot re-planning on a conflict (no right of
    way, so b's conflict with a is b's to resolve whatever their regions)."""
    scenario = open_floor()
    replan = dataclasses.replace(scenario.replan, right_of_way=False, drive_on=drive_on)
    return dataclasses.replace(scenario, coordination="comm_free", replan=replan)


@pytest.mark.parametrize("drive_on", [True, False])
def test_a_robot_whose_pass_is_clear_drives_on_and_judges_again_every_tick(
    drive_on: bool,
) -> None:
    """Communication-free: b drives west along the middle row; robot a comes east along the
    row above, 0.8 m beside b's way. Driving on passes it with the clearance (0.75 m), so b
    drives on instead of a local path out and back (the conflict is still counted). When a
    then turns down across b's way, b acts at once. Without `replan.drive_on`, every onset
    runs localTrajectory (5.2 as written)."""
    core = AgentCore(comm_free_floor(drive_on), "b", timer=lambda: 0.0)
    here = (1.0, 0.0, 0.0)

    def a_at(t: float, x: float, y: float, vx: float, vy: float) -> Observation:
        return Observation(t, here, (Other("a", x, y, vx=vx, vy=vy),))

    out = core.step(a_at(0.0, 0.4, 0.8, 0.35, 0.0))  # 1.0 m from b: in range
    assert any(e.kind == "conflict" for e in out.events)
    if not drive_on:
        assert out.mode == "local" and core.coord.path is not None
        return
    assert out.mode == "navigate" and core.coord.path is None
    assert out.vx < -0.2  # on west (heading 0)
    assert not [e for e in out.events if e.kind == "replan"]
    out = core.step(a_at(0.1, 0.435, 0.8, 0.35, 0.0))  # still passing clear
    assert out.mode == "navigate" and core.coord.path is None
    out = core.step(a_at(0.2, 0.47, 0.7, 0.0, -0.35))  # turns down across b's way
    assert core.coord.path is not None or out.mode != "navigate", out.mode


def test_a_person_passing_clear_is_not_driven_past() -> None:
    """The same pass by a person instead of robot a: people turn where they like and do
    not stop for robots, so b makes its local path as 5.2 does (driving on past them, the
    jittered crowd had a robot boxed in and walked into at 2 of 60 seeds)."""
    core = AgentCore(comm_free_floor(), "b", timer=lambda: 0.0)
    person = Other("p", 0.4, 0.8, vx=0.35, radius=0.25, is_human=True)
    out = core.step(Observation(0.0, (1.0, 0.0, 0.0), (person,)))
    assert any(e.kind == "conflict" for e in out.events)
    assert out.mode == "local" and core.coord.path is not None


def test_a_person_walking_at_a_robot_near_its_line_is_evaded_the_shortest_clear_way() -> None:
    """b stands 2 cm east of the line of a person walking at it: east and west are about as
    far out of the walk. With a robot east of b, straight east is taken and 30 degrees off
    it is the first clear heading east; west, the shortest clear way out, is taken. (Holding
    on to our side, a robot was boxed in by the robot beside it and caught: the crowd.)"""
    scenario = open_floor()
    core = AgentCore(scenario, "b")
    person = Other("p", 0.98, 0.95, 0.0, -0.5, 0.25, is_human=True)
    beside = Other("a", 1.6, 0.55)
    obs = Observation(0.0, (1.0, 0.0, 0.0), (person, beside))
    core.coord._bodies = core.bodies_in_range(obs.pose, obs.others)
    heading, _ = core.coord._evasions(obs, [person, beside])[0]
    assert abs(heading) < 1e-6  # our side: east
    out = core.coord._evade(obs, [person, beside])
    assert out is not None and out.command.vx < -0.3 and abs(out.command.vy) < 1e-6  # west


def test_a_person_catching_up_from_behind_is_evaded_away_from_the_robot_beside_us() -> None:
    """The crowd at seed 45, jittered without the staggered start: p1 turns at the east
    wall and walks west at 0.45 m/s, 0.75 m behind r3, which stands 4 cm south of its line;
    r0 drives west along y = -1. South is the shorter way out of the walk (0.71 m against
    0.79 m north), but rolled out through the filter the person pushes r3 west beside r0,
    still in the walk: r3 stepped south and was caught (centres 0.43 m apart at the least).
    North is taken."""
    core = AgentCore(load_scenario("encounters/crowd"), "r3")
    person = Other("p1", 2.73, 0.02, -0.45, 0.0, 0.25, is_human=True)
    beside = Other("r0", 1.84, -1.01, -0.35, 0.0)
    obs = Observation(0.0, (1.98, -0.02, 0.0), (person, beside))
    core.coord._bodies = core.bodies_in_range(obs.pose, obs.others)
    assert len(core.coord._bodies) == 2  # r0 is in range
    heading, need = core.coord._evasions(obs, [person, beside])[0]
    assert math.sin(heading) < -0.99 and need < 0.75  # south first
    out = core.coord._evade(obs, [person, beside])
    assert out is not None and out.command.vy > 0.3  # north


def test_a_robot_beside_the_near_way_out_of_a_faster_person_does_not_send_us_across() -> None:
    """A person walks west at 0.5 m/s, faster than b can flee, along a line 0.2 m north of
    b; robot a drives west 0.7 m south of b, a little behind it. Stepping south, b passes a
    at 0.67 m: too close for the evasion's usual margin (0.75 m), and it went north, 0.95 m
    across the walk, which the person reaches first. While the person is one b cannot
    outrun, b's filter takes a's row at closing speed 0 (`SafetyFilter.outrun`), so the
    near way out is clear to `OUTRUN_MARGIN`: b steps south."""
    scenario = open_floor()
    core = AgentCore(scenario, "b")
    person = Other("p", 2.0, 0.2, -0.5, 0.0, 0.25, is_human=True)
    beside = Other("a", 0.75, -0.7, -0.35, 0.0)
    obs = Observation(0.0, (1.0, 0.0, 0.0), (person, beside))
    core.coord._bodies = core.bodies_in_range(obs.pose, obs.others)
    assert core.shield.outrun(obs.pose, core.coord._bodies)
    out = core.coord._evade(obs, [person, beside])
    assert out is not None and out.command.vy < -0.3 and abs(out.command.vx) < 1e-6  # south


def test_a_higher_priority_robot_yielding_into_a_bay_off_our_route_is_not_planned_around() -> None:
    """The corridor swap: a (priority 0), next to the bay R7 below R16, has the shorter way
    out, so it gives way into it; b (priority 1) comes along the corridor. b keeps its
    course (the safety filter keeps the distance) instead of a local path around a robot
    that is getting out of its way: tracking one, b took 3.5 s for a cell, and a, in the
    bay and out of sight of the corridor, gave up waiting before b came past. Not so when a
    drives anywhere else, or yields into a refuge on b's route."""

    def b_meets(mode: str, route: tuple[str, ...]) -> AgentCore:
        core = AgentCore(load_scenario("encounters/corridor_swap"), "b", timer=lambda: 0.0)
        core.executive.observe("R17")
        core.executive.replan()
        assert core.executive.upcoming(3) == ("R16", "R15", "R14")
        state = RobotState(0.0, 1, "a", 1.9, -0.3, -1.57, "R16", mode, 0, (), route)
        a = Other("a", 1.9, -0.3, vy=-0.3)  # 0.95 m from b, in range
        core.step(Observation(0.0, (2.8, 0.0, 3.14), (a,), {"a": state}))
        return core

    core = b_meets("yield", ("R7",))
    assert core.coord.path is None and core.mode == "navigate"
    for mode, route in (("navigate", ("R16", "R15", "R14")), ("yield", ("R15",))):
        core = b_meets(mode, route)
        assert core.coord.path is not None or core.mode != "navigate", (mode, route)


@pytest.mark.parametrize("theirs", ["navigate", "yield"])
def test_a_robot_that_keeps_its_course_after_we_held_for_it_is_given_way_to(theirs: str) -> None:
    """b, in R14 near its edge, judges a (in R13) to have the shorter way out (the bay R21)
    and holds for it. a, judging from its own poses, may see both in R14 and keep its
    course: distributed, the two stood nose to nose for 6 s. After `AGREE_TIME` s of a's
    broadcast saying ``navigate``, b gives way itself (into R7); a's broadcast saying it
    yields, a few ticks after b's decision, keeps b on its course."""
    core = AgentCore(load_scenario("encounters/corridor_swap"), "b", timer=lambda: 0.0)
    for region in ("R17", "R16", "R15", "R14"):
        core.executive.observe(region)
    core.executive.replan()
    assert core.executive.upcoming(2) == ("R13", "R12")
    a = Other("a", -0.55, 0.0, vx=0.2)
    events, t = [], 0.0
    while t < AGREE_TIME + 0.5:
        mode = theirs if t > 0.25 else "navigate"  # a decides a few ticks after b
        route = ("R21",) if mode == "yield" else ("R13", "R14", "R15")
        state = RobotState(t, 1, "a", a.x, a.y, 0.0, "R13", mode, 0, (), route)
        events += core.step(Observation(t, (0.45, 0.0, 3.14), (a,), {"a": state})).events
        t += 0.1
    deadlocks = [e.data for e in events if e.kind == "deadlock"]
    assert deadlocks[0]["action"] == "hold", deadlocks
    if theirs == "navigate":
        assert deadlocks[1] == {
            "other": "a", "action": "yield", "refuge": "R7", "why": "it kept its course"
        }, deadlocks  # fmt: skip
        assert core.mode == "yield"
    else:
        assert len(deadlocks) == 1 and core.mode == "navigate", deadlocks


@pytest.mark.parametrize("stands", [True, False])
def test_a_robot_that_stands_in_our_way_after_we_kept_our_course_is_decided_for_again(
    stands: bool,
) -> None:
    """Communication-free, b (in R14) sees a in R13 coming at it: a has the shorter way out
    (the bay R21), so b keeps its course. a, judging from its own poses, saw both in R14
    and kept its course too (distributed: 6 s nose to nose, until the deadlock detector).
    Once a has stood in b's way, at (-0.2, 0) in R14, while b stood, for `AGREE_TIME` s,
    b decides again from those still poses, which a sees alike: both in R14, the tie goes
    by priority, and b gives way (into R7). A robot that moves on (here: aside, around b)
    agrees, and b keeps its course."""
    core = AgentCore(load_scenario("encounters/corridor_swap_commfree"), "b", timer=lambda: 0.0)
    for region in ("R17", "R16", "R15", "R14"):
        core.executive.observe(region)
    core.executive.replan()
    assert core.executive.upcoming(2) == ("R13", "R12")
    events, t = [], 0.0
    while t < AGREE_TIME + 1.0:
        if t < 0.5:
            a = Other("a", -0.55 + 0.35 * t / 0.5, 0.0, vx=0.35)
        elif stands:
            a = Other("a", -0.2, 0.0)
        else:
            a = Other("a", -0.2, 0.1 * (t - 0.5), vy=0.1)
        events += core.step(Observation(t, (0.45, 0.0, 3.14), (a,))).events
        t += 0.1
    deadlocks = [e.data for e in events if e.kind == "deadlock"]
    if stands:
        assert deadlocks == [
            {"other": "a", "action": "yield", "refuge": "R7", "why": "it stood in our way"}
        ], deadlocks
        assert core.mode == "yield"
    else:
        assert deadlocks == [] and core.mode == "navigate", deadlocks


@pytest.mark.parametrize("jitter", [0, 3, 7, 12])
def test_a_jittered_corridor_swap_gives_way_soon_after_the_encounter(jitter: int) -> None:
    """Communication-free, with the distributed timing (`Jitter`: the robots start apart, so
    they meet off the corridor's middle): one robot gives way within 2 s of the encounter's
    onset, the other does not. At jitter seeds 7 and 12 the two judge the encounter from
    their own poses differently and both keep their course; they decide again once they
    stand nose to nose (`AGREE_TIME`), not 6 s later when the deadlock detector fires."""
    scenario = load_scenario("encounters/corridor_swap_commfree")
    lock = LockstepRun(scenario, jitter=Jitter(jitter))
    events: list[Event] = []
    while lock.world.t < 16.0:
        lock.step(lambda key, msg: events.append(msg) if isinstance(msg, Event) else None)
    onset = min(e.t for e in events if e.kind == "conflict")
    yields = [e for e in events if e.kind == "deadlock" and e.data["action"] == "yield"]
    assert len(yields) == 1 and yields[0].t - onset <= 2.0, (onset, yields)
    assert lock.world.stats.collisions == 0
