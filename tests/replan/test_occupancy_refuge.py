"""Regions held by standing bodies (`agents.replan.occupancy`) and refuges, with who gives
way (`agents.replan.refuge`): the region-level pieces of live coordination (issue 14)."""

from __future__ import annotations

from dataclasses import dataclass

from agents.replan.occupancy import RECHECK, STAND_TIME, Occupancy
from agents.replan.refuge import refuge_route, who_yields
from protocol.scenario import load_scenario


@dataclass(frozen=True)
class Body:
    id: str
    x: float
    y: float
    vx: float = 0.0
    vy: float = 0.0
    tracked: bool = True


def test_a_body_standing_in_a_wanted_region_blocks_it_until_seen_free() -> None:
    ws = load_scenario("exp1_local").workspace  # R15 at (0, 0), R16 at (1, 0)
    occ = Occupancy(ws, view=1.05)
    person = Body("p", 1.0, 0.0)
    assert not occ.update(0.0, (0.0, 0.0), [person], ["R16"]).changed
    assert not occ.update(STAND_TIME - 0.1, (0.0, 0.0), [person], ["R16"]).changed
    up = occ.update(STAND_TIME, (0.0, 0.0), [person], ["R16"])
    assert up.block == ("R16",) and up.holders == ("p",)
    # Regions not wanted, the robot's own, and a walking body are never blocked.
    walker = Body("w", 0.0, 1.0, vx=0.5)
    own = Body("o", 0.1, 0.0)
    for t in (2.0, 3.0, 4.0):
        up = occ.update(t, (0.0, 0.0), [person, walker, own], ["R16", "R21", "R15"])
        assert not up.block
    # Seen free: unblocked.
    up = occ.update(5.0, (0.0, 0.0), [], ["R16"])
    assert up.unblock == ("R16",) and not occ.blocked


def test_a_body_standing_in_a_wanted_region_is_judged_until_it_holds_it() -> None:
    ws = load_scenario("exp1_local").workspace
    occ = Occupancy(ws, view=1.05)
    person = Body("p", 1.0, 0.0)  # R16, wanted
    aside = Body("q", 0.0, 1.0)  # R21, not wanted
    own = Body("o", 0.1, 0.0)  # R15, the robot's own
    walker = Body("w", 1.0, 0.1, vx=0.5)
    occ.update(0.0, (0.0, 0.0), [person, aside, own, walker], ["R15", "R16"])
    assert occ.judging == {"p": "R16"}
    occ.update(STAND_TIME / 2, (0.0, 0.0), [person, aside, own, walker], ["R15", "R16"])
    assert occ.judging == {"p": "R16"}
    up = occ.update(STAND_TIME, (0.0, 0.0), [person, aside, own, walker], ["R15", "R16"])
    assert up.block == ("R16",) and occ.judging == {}  # judged: held
    occ = Occupancy(ws, view=1.05)
    occ.update(0.0, (0.0, 0.0), [person], ["R16"])
    occ.update(0.1, (0.0, 0.0), [Body("p", 1.0, 0.0, vx=0.3)], ["R16"])
    assert occ.judging == {}  # walks on
    occ.update(0.2, (0.0, 0.0), [person], ["R16"])
    occ.update(0.3, (0.0, 0.0), [], ["R16"])
    assert occ.judging == {"p": "R16"}  # out of sight: remembered standing there
    occ.update(0.4, (0.0, 0.0), [], ["R17"])
    assert occ.judging == {}  # no longer wanted


def test_an_unseen_hold_is_lifted_after_recheck() -> None:
    ws = load_scenario("exp1_local").workspace
    occ = Occupancy(ws, view=1.05)
    person = Body("p", 2.0, 0.0)  # R17, 2 m away: sensed (the caller decides), not seen
    occ.update(0.0, (0.0, 0.0), [person], ["R17"])
    assert occ.update(STAND_TIME, (0.0, 0.0), [person], ["R17"]).block == ("R17",)
    assert not occ.update(STAND_TIME + RECHECK - 0.1, (0.0, 0.0), [], ["R17"]).changed
    up = occ.update(STAND_TIME + RECHECK, (0.0, 0.0), [], ["R17"])
    assert up.unblock == ("R17",) and not occ.blocked


def test_plans_around_a_held_goal_serve_the_others_first() -> None:
    """`[]<> R8 && []<> R20 && []<> R23` with R20 held: blocking it would leave no plan,
    avoiding it for now serves R23 and R8 first and comes back; a held region on the way
    to a single goal is gone around."""
    from agents.planning.planner import RobotPlanner

    sc = load_scenario("encounters/standing_goal")
    planner = RobotPlanner.from_scenario(sc, "rosie0")
    belief = planner.initial_belief()  # in R14, below R20
    optimal = planner.plan(belief)
    assert planner.plan_around(belief, ()) is optimal
    # The counter waits for R8 first: the progress it can make around R20 is R8 ...
    around = planner.plan_around(belief, {"R20"})
    walk = [s.region for s in (*around.prefix, *around.suffix)]
    assert "R20" not in walk[: walk.index("R8")]
    assert around.cost.total >= optimal.cost.total
    # ... and from R8, where it waits for R20, it serves R23 meanwhile.
    at_r8 = planner.advance(belief, "R8")
    walk = [s.region for s in planner.plan_around(at_r8, {"R20"}).prefix]
    assert "R23" in walk and "R20" not in walk[: walk.index("R23")]
    assert planner.plan(at_r8).next_action == "goto_R14"  # unheld: on to R20
    floor = load_scenario("encounters/swap4")
    planner = RobotPlanner.from_scenario(floor, "r2")  # R22 -> R28 along the middle row
    straight = [s.region for s in planner.plan().prefix]
    assert "R25" in straight
    detour = [s.region for s in planner.plan_around(planner.initial_belief(), {"R25"}).prefix]
    assert "R25" not in detour and detour[-1] == "R28"


def test_refuges_are_off_the_blockers_line_and_the_cornered_robot_holds() -> None:
    """The corridor of `encounters/corridor_swap`: R10 .. R18 with bays R21 (above R12) and
    R7 (below R16). A robot in R11 facing one in R10 (the dead end) has the bay above R12
    two regions away; the one in the dead end has none: it is the other that gives way."""
    ws = load_scenario("encounters/corridor_swap").workspace
    r10, r11, r12 = ws.center("R10"), ws.center("R11"), ws.center("R12")
    assert refuge_route(ws, r11, r10) == ["R12", "R21"]
    assert refuge_route(ws, r10, r11) == []
    assert who_yields(ws, ("a", 0, r11), ("b", 1, r10))  # a (priority 0) still gives way
    assert not who_yields(ws, ("b", 1, r10), ("a", 0, r11))
    # Passing through the blocker's way to a bay is fine, stopping in it is not.
    assert refuge_route(ws, r11, r10, avoid={"R21"}) == []
    assert refuge_route(ws, r12, ws.center("R13"), taken={"R21"}) == []
    # Equal ways out: priority decides, and both sides agree.
    floor = load_scenario("exp1_local").workspace
    a, b = floor.center("R15"), floor.center("R16")
    assert who_yields(floor, ("r1", 1, a), ("r0", 0, b))
    assert not who_yields(floor, ("r0", 0, b), ("r1", 1, a))
    assert who_yields(floor, ("r0", 0, b), ("person", None, a))  # people never yield


def test_who_gives_way_does_not_depend_on_where_in_its_region_a_robot_stands() -> None:
    """`encounters/crossing` at 27.3 s: west (priority 0) at the junction's centre, east
    (priority 1) coming at it along the street, 0.39 m short of the centre of R24, with the side
    regions R17 and R31 right beside it; south stands in R32. Both have a side region next to
    their own: the priority decides, and east gives way (it did not: measured from east's
    exact position, R17 lay 0.39 m toward west, east passed for cornered, and west gave way
    for 12.5 s). Wherever in their regions they stand, the answer is the same."""
    ws = load_scenario("encounters/crossing").workspace
    taken = {"R32"}
    for wx, ex in ((-0.37, -1.39), (-0.05, -1.05), (-0.45, -0.55), (0.2, -1.45)):
        west, east = ("west", 0, (wx, 0.0)), ("east", 1, (ex, 0.02))
        assert not who_yields(ws, west, east, taken), (wx, ex)
        assert who_yields(ws, east, west, taken), (wx, ex)
