"""The encounter suite (`scenarios/encounters/`, issue 14), short versions in lockstep: safe
and live among robots and people who do not stop for robots.

Every scenario, deterministic: no collision, no task violation, no stop for want of a fresh
pose, no robot held (waiting, retrying, yielding, stopped) for more than 3 s while nothing
is within its reach, and every robot served a goal. Specific behaviours: a robot whose goal
a person stands in serves its other goals meanwhile and comes back; a robot gives way into
the bay of a corridor and the yield ends once the other is gone; a person walking straight
at a robot is evaded. `benchmarks/bench_coordination.py` runs the full versions, distributed
too, with the efficiency against each robot alone.
"""

from __future__ import annotations

import dataclasses

import pytest

from agents.coordination import REFUGE_TIMEOUT
from fleet.lockstep import Jitter, LockstepRun
from fleet.metrics import RunMetrics
from fleet.report import task_monitor_factory
from protocol.messages import Event
from protocol.scenario import load_scenario, shipped_scenarios

SUITE = shipped_scenarios("encounters")
STALL = 3.0
"""[s] the longest a robot may be held with nothing in reach (issue 14)"""
SHORT = {"encounters/swap8": 90.0, "encounters/swap8_commfree": 90.0}
"""[s] of sim time where 60 s is not enough for every robot to reach a goal: the eight-robot
swap's makespan is 42.9 s (priority) and 74.3 s (communication-free) at the shipped seed;
over seeds 0-15 it spread from 43 to 97 s and from 56 to 92 s (lockstep, 2026-12-24)"""


def run(
    name: str, seconds: float, seed: int | None = None, jitter: Jitter | None = None, **replan
) -> tuple[dict, list[tuple[str, Event]]]:
    """The scenario ``name`` for ``seconds`` of sim time in lockstep, with ``sim.seed``
    (the people's walks and the robots' random streams) and ``replan`` fields replaced,
    jittered if ``jitter`` is given; its summary and every event with its key."""
    scenario = load_scenario(name)
    if seed is not None:
        scenario = dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, seed=seed))
    if replan:
        scenario = dataclasses.replace(
            scenario, replan=dataclasses.replace(scenario.replan, **replan)
        )
    lock = LockstepRun(scenario, jitter=jitter)
    metrics = RunMetrics(scenario, task_monitor_factory())
    events: list[tuple[str, Event]] = []

    def sink(key, message):
        metrics.feed(key, message, lock.world.t)
        if isinstance(message, Event):
            events.append((key, message))

    while lock.world.t < seconds - 1e-9:
        lock.step(sink)
    return metrics.summary(), events


def test_the_suite_is_all_there() -> None:
    names = {n.split("/")[1] for n in SUITE}
    assert {
        "corridor_swap", "swap4", "swap6", "swap8", "crossing", "crossing_lanes", "doorway",
        "crowd", "standing_goal", "walker_at_robot",
    } <= names  # fmt: skip
    assert {n for n in names if n.endswith("_commfree")} >= {
        "corridor_swap_commfree", "swap4_commfree", "swap8_commfree", "crossing_commfree",
        "crossing_lanes_commfree", "doorway_commfree", "crowd_commfree",
    }  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("name", SUITE)
def test_safe_and_live(name: str) -> None:
    summary, _ = run(name, SHORT.get(name, 60.0))
    assert summary["collisions"] == 0, summary
    for rid, r in summary["robots"].items():
        assert r["violations"] == 0, (rid, r)
        assert not any(k.startswith("stop: no fresh pose") for k in r["stops"]), (rid, r)
        assert r["longest_stall_s"] <= STALL, (rid, r)
        assert r["goal_entries"] >= 1, (rid, r)


def test_a_person_standing_in_a_goal_is_served_around() -> None:
    """The person stands in R20 from 8 s to 38 s: meanwhile the robot blocks it, visits R23
    and R8, and enters R20 again after the person has left."""
    summary, events = run("encounters/standing_goal", 60.0)
    held = [e for _, e in events if e.kind == "task" and e.data.get("held") == "R20"]
    assert held and held[0].data["action"] == "around" and held[0].data["by"] == "person"
    entered = [
        (e.t, e.data["entered"]) for _, e in events if e.kind == "task" and "entered" in e.data
    ]
    t_held = held[0].t
    assert {"R23", "R8"} <= {r for t, r in entered if t_held < t < 38.0}
    assert not any(r == "R20" for t, r in entered if t_held < t < 38.0)
    assert any(r == "R20" for t, r in entered if t > 38.0)
    assert summary["robots"]["rosie0"]["longest_stall_s"] <= STALL


def test_a_yield_into_the_corridor_bay_ends_when_the_other_is_gone() -> None:
    """A trip from one end of the corridor to the other takes 23 s alone (four goal entries
    in 90 s); with an encounter on every trip, each robot still makes two. Every yield (the
    drive into the bay and the wait there) ends well before `REFUGE_TIMEOUT`: once the other
    has gone past, or out of sight."""
    summary, events = run("encounters/corridor_swap", 90.0)
    yields = [e for _, e in events if e.kind == "deadlock" and e.data.get("action") == "yield"]
    assert len(yields) >= 3 and {y.data["refuge"] for y in yields} <= {"R7", "R21"}  # the bays
    began: dict[str, float] = {}
    spans = []
    for key, e in events:
        if e.kind == "mode" and e.data["to"] == "yield":
            began[key] = e.t
        elif e.kind == "mode" and e.data["from"] == "yield":
            spans.append(e.t - began.pop(key))
    assert len(spans) >= 3 and max(spans) < 0.6 * REFUGE_TIMEOUT, spans
    for r in summary["robots"].values():
        assert r["goal_entries"] >= 2, r


def test_a_person_walking_straight_at_a_robot_is_evaded() -> None:
    summary, events = run("encounters/walker_at_robot", 30.0)
    assert summary["collisions"] == 0
    assert summary["min_distance"]["robot_human"] >= 0.275 + 0.25
    evaded = [
        e for _, e in events
        if (e.kind == "replan" and e.data.get("reason") == "conflict")
        or (e.kind == "mode" and "person" in str(e.data.get("reason", "")))
    ]  # fmt: skip
    assert evaded, "the robot should have got out of the person's way"


@pytest.mark.slow
@pytest.mark.parametrize(
    "name", ["encounters/crossing_lanes", "encounters/crossing_lanes_commfree"]
)
def test_with_right_hand_traffic_the_robots_of_a_street_never_meet(name: str) -> None:
    """``planning.keep_right``: each robot drives its street's right lane, so the two of a
    street pass each other two cells apart and nobody comes into anybody's sensing radius
    -- not one conflict in a minute of the distributed timing, where the lane-free crossing
    had 30 conflict events in its first minute (lockstep, shipped seed, 2026-12-25) -- and
    each robot serves two goals."""
    summary, events = run(name, 60.0, jitter=Jitter(3))
    assert summary["collisions"] == 0
    assert [e for _, e in events if e.kind == "conflict"] == []
    assert {r["goal_entries"] for r in summary["robots"].values()} == {2}


def test_a_person_catching_a_robot_up_from_behind_does_not_push_it_beside_another() -> None:
    """The crowd at seed 45, jittered without the staggered start: p1 catches r3 up from
    behind at 15 s with r0 driving by on r3's near way out. Stepped that way, r3 was turned
    along the walk beside r0 and touched (centres 0.43 m apart, 2026-12-25 at 916572e);
    an evasion rolled out through the filter goes the other way
    (`test_a_person_catching_up_from_behind_is_evaded_away_from_the_robot_beside_us`)."""
    summary, _ = run("encounters/crowd", 20.0, seed=45, jitter=Jitter(1045, start_spread=0.0))
    assert summary["collisions"] == 0
    assert summary["min_distance"]["robot_human"] >= 0.275 + 0.25


@pytest.mark.slow
def test_communication_free_the_robot_with_the_right_of_way_keeps_its_course() -> None:
    """The crossing without messages: all four robots reach the junction together at 7 s.
    West, first by priority (and no robot has the shorter way out), keeps its course while
    the others plan around it; when every robot re-plans around every other at once (5.2 as
    written, ``right_of_way: false``), West spends half the run on local paths (29 to 32 s
    of 60 at four seeds; 0 to 4.5 s with the right of way)."""
    summary, _ = run("encounters/crossing_commfree", 60.0)
    without, _ = run("encounters/crossing_commfree", 60.0, right_of_way=False)
    for s in (summary, without):
        assert s["collisions"] == 0, s
        assert all(r["violations"] == 0 for r in s["robots"].values()), s
    first, thesis = summary["robots"]["west"], without["robots"]["west"]
    assert first["modes_s"].get("local", 0.0) < 10.0, first
    assert thesis["modes_s"].get("local", 0.0) > 20.0, thesis
    served = sum(r["goal_entries"] for r in summary["robots"].values())
    assert served > sum(r["goal_entries"] for r in without["robots"].values()), (summary, without)


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "seconds"), [(9, 45.0), (17, 35.0)])
def test_a_robot_that_gives_way_still_gets_out_of_a_walking_persons_way(
    seed: int, seconds: float
) -> None:
    """The communication-free crowd at two seeds of its walks where a person used to walk
    into a robot, at 38.9 s and at 30.4 s: the robot, giving way into a refuge (to a robot,
    to another person), kept to its refuge route and fled along the walk of a faster
    person. Getting out of the person's way comes first."""
    summary, events = run("encounters/crowd_commfree", seconds, seed=seed)
    assert summary["collisions"] == 0, summary
    assert summary["min_distance"]["robot_human"] > 0.275 + 0.25
    dropped = [
        e
        for _, e in events
        if e.kind == "replan" and e.data.get("reason") == "a person walks at us"
    ]
    assert dropped, "a yield should have given way to an evasion"
