"""The agent core in closed loop with the simulated world, and the observation rules."""

from __future__ import annotations

import dataclasses
import itertools
import math

import pytest
import yaml

from agents.core import AgentCore, Observation, Other
from agents.observer import STALE_POSE, ObservationBuilder, tick_messages
from protocol import keys
from protocol.clock import CLOCK_SKEW
from protocol.kinematics import body_to_world
from protocol.messages import Pose, RobotState, Teleop, decode, encode
from protocol.scenario import ScenarioError, load_scenario, parse_scenario
from sim.world import World


def closed_loop(scenario, seconds: float, hook=None):
    """World + one core per robot, observations from the true poses (no bus)."""
    world = World.from_scenario(scenario)
    cores = {r.id: AgentCore(scenario, r.id, timer=lambda: 0.0) for r in scenario.robots}
    outputs = {rid: [] for rid in cores}
    steps = round(scenario.sim.rate / scenario.control.rate)
    for _ in range(round(seconds * scenario.control.rate)):
        poses = {p.body: p for p in world.poses()}
        for rid, core in cores.items():
            p = poses[rid]
            others = tuple(Other(b, q.x, q.y) for b, q in poses.items() if b != rid)
            obs = Observation(world.t, (p.x, p.y, p.yaw), others)
            if hook is not None:
                obs = hook(world, rid, obs)
            out = core.step(obs)
            outputs[rid].append((world.t, out))
            world.set_command(rid, out.vx, out.vy, out.w, world.t)
        for _ in range(steps):
            assert not world.step(1.0 / scenario.sim.rate), "collision"
    return world, cores, outputs


def reached(outputs) -> list[str]:
    return [
        e.data["reached"]
        for _, o in outputs
        for e in o.events
        if e.kind == "task" and "reached" in e.data
    ]


def test_both_robots_walk_their_plans_and_respect_limits() -> None:
    scenario = load_scenario("exp1_local")
    _world, cores, outputs = closed_loop(scenario, 45.0)
    r0, r1 = reached(outputs["rosie0"]), reached(outputs["rosie1"])
    assert r0[:5] == ["R8", "R14", "R20", "R14", "R8"]
    assert r0.count("R20") >= 2 and r1.count("R17") >= 2 and r1.count("R21") >= 2
    assert cores["rosie0"].executive.suffix_cycles >= 2
    for rid, outs in outputs.items():
        p = scenario.robot(rid).params
        for _, o in outs:
            assert abs(o.vx) <= p.v_max + 1e-9 and abs(o.vy) <= p.v_max + 1e-9
            assert abs(o.w) <= p.w_max + 1e-9
        assert all(o.mode == "navigate" for _, o in outs)


def test_trajectory_is_the_predicted_horizon_with_times() -> None:
    scenario = load_scenario("exp1_local")
    _, _, outputs = closed_loop(scenario, 1.0)
    t, out = outputs["rosie0"][3]
    times = [p[0] for p in out.trajectory]
    assert times[0] == pytest.approx(t) and len(times) == scenario.control.horizon + 1
    assert all(b > a for a, b in itertools.pairwise(times))


def test_stale_pose_and_estop_give_a_controlled_stop() -> None:
    scenario = load_scenario("exp1_local")
    core = AgentCore(scenario, "rosie0")
    out = core.step(Observation(0.0, (-2.0, -1.0, 0.0)))
    assert out.source == "auto" and (out.vx, out.vy) != (0.0, 0.0)
    out = core.step(Observation(0.1, None))
    assert (out.vx, out.vy, out.w, out.source, out.mode) == (0.0, 0.0, 0.0, "stop", "stop")
    assert any(e.kind == "mode" and e.data["reason"] == "no fresh pose" for e in out.events)
    out = core.step(Observation(0.2, (-2.0, -1.0, 0.0), estop=True))
    assert (out.vx, out.vy, out.w, out.source) == (0.0, 0.0, 0.0, "stop")
    out = core.step(Observation(0.3, (-2.0, -1.0, 0.0)))
    assert out.source == "auto" and out.mode == "navigate"
    out = core.step(Observation(0.4, (10.0, 0.0, 0.0)))
    assert out.source == "stop" and out.mode == "fault"


def test_a_deviation_replans_from_the_tracked_belief() -> None:
    """Pushed into R13 (off the plan R7 -> R8), the robot re-plans from where it is."""
    scenario = load_scenario("exp1_local")
    core = AgentCore(scenario, "rosie0", timer=lambda: 0.0)
    core.step(Observation(0.0, (-2.0, -1.0, 0.0)))
    out = core.step(Observation(0.1, (-2.0, 0.0, 0.0)))
    assert out.plan_changed and out.region == "R13"
    assert [e.kind for e in out.events].count("replan") == 1
    assert core.executive.replans == 1
    assert core.executive.plan.start == "R13"
    assert core.executive.goal in ("R14", "R7")


def test_a_jump_anywhere_never_breaks_the_tick() -> None:
    """Carried (or mis-tracked) into any region, mid-step or mid-detour: the tick never
    raises; the robot drives on from there within its limits, or stops with a fault."""
    scenario = load_scenario("exp1_local")
    ws = scenario.workspace
    limits = scenario.robot("rosie0").params
    for region in ws.free_regions:
        core = AgentCore(scenario, "rosie0", timer=lambda: 0.0)
        core.step(Observation(0.0, (*ws.center("R7"), 0.0)))
        core.step(Observation(0.1, (ws.center("R7")[0] + 0.4, ws.center("R7")[1], 0.0)))
        out = core.step(Observation(0.2, (*ws.center(region), 0.0)))
        assert abs(out.vx) <= limits.v_max + 1e-9 and abs(out.vy) <= limits.v_max + 1e-9
        faults = [e for e in out.events if e.kind == "fault"]
        assert out.source != "stop" or faults, region
        out = core.step(Observation(0.3, (*ws.center(region), 0.0)))
        assert out.mode != "fault" or faults, region


def test_a_detour_that_shares_no_edge_is_replaced_by_a_replan(monkeypatch) -> None:
    """A coordination detour the robot cannot drive to directly (no shared edge, so no
    safe box) never reaches the MPC: the core re-plans from where the robot is."""
    from agents.coordination import Decision

    scenario = load_scenario("exp1_local")
    ws = scenario.workspace
    core = AgentCore(scenario, "rosie0", timer=lambda: 0.0)
    core.step(Observation(0.0, (*ws.center("R7"), 0.0)))
    monkeypatch.setattr(core.coord, "step", lambda obs, bodies: Decision(None, "yield", goal="R20"))
    out = core.step(Observation(0.1, (*ws.center("R7"), 0.0)))
    assert any(e.kind == "replan" for e in out.events)
    assert out.source == "auto" and math.hypot(out.vx, out.vy) > 0.05  # on with the plan
    assert not any(e.kind == "fault" for e in out.events)


def test_an_agent_refuses_plans_it_cannot_drive() -> None:
    """`planning.diagonal` plans 8-connected moves; the navigation MPC drives a step only
    between regions that share an edge (thesis 4.3.1). A robot given such a plan stood
    where it was, a fault every tick: the agent refuses the scenario, naming the field."""
    scenario = load_scenario("encounters/crossing_lanes")
    diagonal = dataclasses.replace(
        scenario, planning=dataclasses.replace(scenario.planning, diagonal=True)
    )
    with pytest.raises(ScenarioError, match=r"planning\.diagonal: expected false to run robots"):
        AgentCore(diagonal, "west")
    AgentCore(scenario, "west")  # 4-connected: driven


def test_entering_a_forbidden_region_is_a_fault_stop() -> None:
    scenario = load_scenario("exp2_local")
    core = AgentCore(scenario, "rosie1")  # [] !R20, starts in R13
    core.step(Observation(0.0, (-2.0, 0.0, 0.0)))
    core.step(Observation(0.1, (-2.0, 1.0, 0.0)))  # R19
    out = core.step(Observation(0.2, (-1.0, 1.0, 0.0)))  # R20: violated
    assert out.mode == "fault" and out.source == "stop"
    assert any(e.kind == "fault" for e in out.events)


def test_safety_filter_guards_every_command() -> None:
    scenario = load_scenario("exp1_local")
    core = AgentCore(scenario, "rosie0")
    # A robot standing right in front (R8 direction is +x) within the safe distance.
    out = core.step(Observation(0.0, (-2.0, -1.0, 0.0), (Other("rosie1", -1.45, -1.0),)))
    assert out.vx <= 1e-9  # never toward it


ACTIONS = """
name: pick-and-place
workspace: {rows: 3, cols: 3, origin: R5, labels: {R4: [r4]}}
actions:
  initial: unloaded
  actions:
    - {name: pick, region: R3, from: unloaded, to: loaded}
    - {name: drop, region: R7, from: loaded, to: unloaded}
robots:
  - {id: porter, start: R1, task: "[]<> loaded && []<> unloaded && [] !r4"}
"""


def test_action_dimension_picks_and_drops_in_closed_loop() -> None:
    """Thesis 4.1 task 1: loaded and unloaded infinitely often, never r4."""
    scenario = parse_scenario(yaml.safe_load(ACTIONS), "actions.yaml")
    _world, _cores, outputs = closed_loop(scenario, 80.0)
    actions = [
        e.data["action"]
        for _, o in outputs["porter"]
        for e in o.events
        if e.kind == "task" and "action" in e.data
    ]
    assert actions.count("pick") >= 2 and actions.count("drop") >= 2
    regions = {o.region for _, o in outputs["porter"]}
    assert "R4" not in regions


def test_observation_builder_staleness_rules() -> None:
    scenario = load_scenario("exp2_local")
    b = ObservationBuilder(scenario, "rosie1")
    b.on_pose(Pose(1.0, "rosie1", 0.0, 0.0, 0.5))
    b.on_pose(Pose(1.0, "rosie0", 1.0, 0.0, 0.0))
    b.on_pose(Pose(1.0, "intruder", 0.0, 1.0, 0.0))
    assert b.build(1.0 + STALE_POSE - 1e-6).pose == (0.0, 0.0, 0.5)
    assert b.build(1.0 + STALE_POSE + 1e-3).pose is None
    b.on_pose(Pose(1.1, "rosie1", math.nan, math.nan, math.nan, tracked=False))
    assert b.build(1.1).pose is None
    others = {o.id: o for o in b.build(1.1).others}
    assert not others["rosie0"].is_human and others["intruder"].is_human  # unknown = person
    b.on_state(RobotState(1.0, 1, "rosie0", 1.0, 0.0, 0.0, "R16", "navigate", 0))
    assert set(b.build(1.2).neighbours) == {"rosie0"}
    assert b.build(1.0 + scenario.replan.neighbour_timeout + 0.01).neighbours == {}
    b.on_alive("rosie0", False)
    assert b.build(1.2).neighbours == {}
    b.on_teleop(Teleop(2.0, 1, "rosie1", 0.2, 0.0, 0.0, deadman=True))
    assert b.build(2.1).teleop == (0.2, 0.0, 0.0)
    assert b.build(2.0 + scenario.hil.teleop_timeout + 0.01).teleop is None
    b.on_teleop(Teleop(2.2, 2, "rosie1", 0.2, 0.0, 0.0, deadman=False))
    assert b.build(2.25).teleop is None


def test_a_pose_slightly_ahead_of_the_agents_clock_is_fresh() -> None:
    """Issue 14: the agent's clock lags the stamps of poses it already holds (its sim clock
    extrapolates at most ``max_lead`` past the last clock message; on hardware the mocap
    host's clock may run ahead). Within `CLOCK_SKEW` the pose is the freshest there is;
    beyond it the stop says why."""
    scenario = load_scenario("exp1_local")
    b = ObservationBuilder(scenario, "rosie0")
    b.on_pose(Pose(5.01, "rosie0", -2.0, -1.0, 0.0))
    b.on_pose(Pose(5.01, "rosie1", 2.0, 1.0, 0.0))
    b.on_teleop(Teleop(5.01, 1, "rosie0", 0.2, 0.0, 0.0, deadman=True))
    obs = b.build(5.0)  # one simulator step behind the stamps
    assert obs.pose == (-2.0, -1.0, 0.0) and obs.pose_problem == ""
    assert obs.others[0].tracked and obs.teleop == (0.2, 0.0, 0.0)
    assert b.build(5.01 - CLOCK_SKEW + 1e-6).pose is not None
    ahead = b.build(5.01 - CLOCK_SKEW - 0.01)
    assert ahead.pose is None and "ahead" in ahead.pose_problem and ahead.teleop is None
    stale = b.build(5.01 + STALE_POSE + 0.01)
    assert stale.pose is None and "old" in stale.pose_problem
    out = AgentCore(scenario, "rosie0").step(ahead)
    assert out.source == "stop"
    (mode,) = [e for e in out.events if e.kind == "mode"]
    assert mode.data["reason"] == "no fresh pose" and "ahead" in mode.data["detail"]


def test_tick_messages_follow_the_contract() -> None:
    scenario = load_scenario("exp1_local")
    core = AgentCore(scenario, "rosie0")
    out = core.step(Observation(0.0, (-2.0, -1.0, 0.0)))
    msgs = tick_messages(scenario, "rosie0", 0, 0.0, 1, out, (-2.0, -1.0, 0.0), core.plan_summary())
    by_key = {k: m for k, m in msgs}
    assert set(by_key) >= {
        keys.cmd_vel("fleet", "rosie0"),
        keys.state("fleet", "rosie0"),
        keys.plan("fleet", "rosie0"),
    }
    for _key, message in msgs:
        assert decode(encode(message)).KIND == message.KIND  # every message is valid on the wire
    plan = by_key[keys.plan("fleet", "rosie0")]
    assert (
        plan.prefix == ("R8",) and plan.suffix == ("R14", "R20", "R14", "R8") and plan.cost == 41.0
    )


def test_snapshot_and_restore_resume_the_task() -> None:
    """A restarted core resumes from the saved belief and cycle count, not the start."""
    scenario = load_scenario("exp1_local")
    world, cores, _ = closed_loop(scenario, 25.0)
    a = cores["rosie0"]
    snap = a.snapshot(world.t)
    assert snap["suffix_cycles"] >= 1 and snap["belief"]["region"] == a.executive.belief.region
    b = AgentCore(scenario, "rosie0")
    fresh_goal = b.executive.goal
    # A fresh core starts over in R7; a's run has moved on (else restoring proves nothing).
    assert b.executive.belief.region == "R7" and b.executive.belief != a.executive.belief
    assert b.restore(snap)
    assert b.executive.belief == a.executive.belief
    assert b.executive.suffix_cycles == a.executive.suffix_cycles
    assert b.executive.plan.start == a.executive.belief.region
    # ... and drives on to where a was about to go, not to where a fresh start goes.
    goal = b.executive.goal
    assert goal in a.executive.upcoming(2) and goal != fresh_goal
    x, y, yaw = world.true_pose("rosie0")
    others = tuple(Other(r, *world.true_pose(r)[:2]) for r in cores if r != "rosie0")
    out = b.step(Observation(world.t, (x, y, yaw), others))
    gx, gy = scenario.workspace.center(goal)
    vx, vy = body_to_world(yaw, out.vx, out.vy)
    assert out.mode == "navigate" and vx * (gx - x) + vy * (gy - y) > 0.0
    # A snapshot of another robot or task is refused and changes nothing.
    assert not AgentCore(scenario, "rosie1").restore(snap)
    bad = dict(snap, belief={"region": "R8", "load": None, "states": [99]})
    c = AgentCore(scenario, "rosie0")
    assert not c.restore(bad) and c.executive.belief.region == "R7"


def test_state_store_is_atomic_and_tolerates_garbage(tmp_path) -> None:
    from agents.state_store import StateStore

    store = StateStore(tmp_path / "state", "exp1-local", "rosie0")
    assert store.load() is None
    store.save({"t": 1.0})
    assert store.load() == {"t": 1.0}
    assert [p.name for p in (tmp_path / "state").iterdir()] == [store.path.name]
    store.path.write_text("{not json")
    assert store.load() is None
