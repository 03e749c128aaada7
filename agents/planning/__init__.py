"""LTL planning core: a robot's task as a Büchi automaton, its workspace as a weighted
transition system, their product, the optimal prefix-suffix plan, the potential function and
the trap states, and the execution-time queries an agent makes at 10 Hz (thesis 3.1-3.2,
4.1, 5). Pure code over numpy/scipy arrays: no Zenoh, no threads, no clock.

Modules, one algorithm each:

==========================  ===============================================================
`ltl`                       parse a task (thesis ``[] <> && || ! -> U X`` or Spot syntax),
                            check its propositions against the scenario
`translation`               LTL -> state-based Büchi automaton (Spot; or, for surveillance
                            tasks, `counter_automaton`, the (n+1)-state automaton built
                            directly); `buchi` holds the automaton (int states, cube guards,
                            guard results cached per (state, letter))
`transition_system`         wFTS of the workspace: free regions (x load states), 4/8-connected
                            moves, actions, stays; CSR adjacency, weights [m]
`product`                   forward-reachable product automaton, forward + reverse CSR
`potential`                 F* (accepting states on a cycle, by SCCs) and V (Def. 3.2.4, one
                            reverse multi-source Dijkstra from F*)
`incremental`               `PotentialField`: F*, V and the masked graphs under regions
                            blocked and freed at run time, repaired in place
`prefix_suffix`             the optimal lasso: min prefix + gamma * suffix, entering the cycle
                            at its cheapest state
`tie_break`                 of equally short routes, the one through the lowest-numbered
                            regions (the thesis' routes, Tables 6.1-6.2)
`plan`                      the lasso as the robot walks it (regions, actions), judged, in
                            thesis notation
`tracking`                  `Belief` and the Büchi-state tracker, ``Post``, Algorithm 2's sets
`liveness`                  V of a region (Def. 3.2.5), liveness, all trap regions at once
`planner`                   `RobotPlanner`, the facade below
`naive_planner`             the P_MAS_TG / ltl_automaton_core planner, for benchmarks only
==========================  ===============================================================

The API the agent uses (`agents.planning.planner.RobotPlanner`)::

    planner = RobotPlanner.from_scenario(scenario, "rosie0")    # NBA, wFTS, product, F*, V
    belief = planner.initial_belief()           # Belief(region, load, states=delta(S0, L(x0)))
    belief = planner.advance(belief, "R8")      # entering reads L(R8); staying adds no letter;
    belief.violated                             # an empty belief: the task is violated
    planner.potential("R8", belief.states)      # V_Tc(x, M), Def. 3.2.5 [m]
    planner.is_live("R9", belief)               # entering R9 next keeps the task satisfiable?
    planner.post(belief.states)                 # Büchi Post(B)
    planner.states_at("R9", belief.states)      # beta(x) ∩ (B ∪ Post(B)), Algorithm 2 line 6
    planner.trap_mask(belief)                   # (regions,) bool, all trap regions at once
    planner.trap_regions(belief)                # the same as names
    plan = planner.plan(belief)                 # optimal plan from the *tracked* belief
    plan.prefix, plan.suffix                    # PlanStep(action, region, load, cost)
    plan.prefix_regions, plan.suffix_regions    # thesis notation, e.g. (R8,), (R14, R20, R14, R8)
    plan.cost.prefix, plan.cost.suffix, plan.cost.total
    plan.next_action                            # "goto_R8", an action name ("pick"), "stay"
    plan.lasso.accepting                        # the accepting product state on the cycle
    planner.block("R14"); planner.unblock("R14")   # a person in a doorway: F*, V repaired
    plan = planner.repair(plan, belief)         # the same plan while still optimal, else new
    planner.field.prepare()                     # optional: pay the repairs' one-time list
                                                # conversion at start-up (~7 ms at 100 x 100)

Conventions. A run reads the label of every state it enters, the start state's first; the
Büchi state paired with a region is the one after reading it. Costs are centre distances
[m] (plus action costs); stays cost 0; ``gamma`` weighs the suffix (scenario
``planning.gamma``, thesis default 10). Plans are optimal over the product automaton (thesis
4.1.2); for surveillance tasks with three or more goals the automaton (Spot's or the
counter) visits the goals in a fixed order, so a tour in another order can be cheaper.
Errors: `errors.TaskError` (bad formula), `errors.UnsatisfiableError` (no accepting cycle
reachable, naming the robot and why), `errors.TrackingError` (a jump between non-adjacent
regions), `errors.PlanningError` (an unknown or static region in a query). Queries cost
microseconds (trap maps and plans are cached per belief and block revision); a replan costs
about 0.2 ms on the thesis' 5 x 6 grid and milliseconds at 100 x 100.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "RobotPlanner": "agents.planning.planner",
    "Belief": "agents.planning.tracking",
    "Plan": "agents.planning.plan",
    "PlanStep": "agents.planning.plan",
    "PlanCost": "agents.planning.plan",
    "Repair": "agents.planning.incremental",
    "TaskError": "agents.planning.errors",
    "UnsatisfiableError": "agents.planning.errors",
    "TrackingError": "agents.planning.errors",
    "PlanningError": "agents.planning.errors",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    """Lazy re-exports: ``from agents.planning import RobotPlanner`` without importing Spot
    until it is needed."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'agents.planning' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
