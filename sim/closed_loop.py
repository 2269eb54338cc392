"""`cloverleaf run`: the whole team and the simulator in one process, lockstep.

Every replan period each agent re-plans (in the scheme's order), then the simulator flies
the first replan period of every plan. This is the reference the distributed launch is
compared with; it uses the same planner, scheme and simulator code.
"""

from __future__ import annotations

import time
from typing import Callable

from agents.plan import Plan
from agents.runtime import PlanningAgent
from coordinator.schemes import consensus_cycle, sequential_cycle
from cloverleaf.scenario import Scenario
from sim.record import Recorder, RunRecord
from sim.summary import summarize, view_matrix  # noqa: F401  (re-exported for callers)
from sim.world import World

Progress = Callable[[float], None]


def run_closed_loop(
    scenario: Scenario,
    progress: Progress | None = None,
    agent_factory: Callable[..., PlanningAgent] = PlanningAgent,
) -> RunRecord:
    """Fly the scenario; `agent_factory(id, planner_config, replan_s)` makes each agent."""
    wall0 = time.perf_counter()
    world = World(scenario)
    ps = scenario.planner
    agents = {v.id: agent_factory(v.id, scenario.planner_config(v.id), ps.replan_s) for v in scenario.vehicles}
    order = [v.id for v in scenario.vehicles]
    rec = Recorder(world)
    rec.sample()
    steps_per_cycle = int(round(ps.replan_s / scenario.step_s))
    n_steps = int(round(scenario.duration_s / scenario.step_s))
    plans: dict[str, Plan] = {}
    first_plans: dict[str, Plan] = {}

    step = 0
    while step < n_steps:
        t0, tracks = world.t_s, world.tracks()

        def solve(aid: str, peers: list[Plan]) -> Plan:
            return agents[aid].replan(world.state(aid), t0, tracks, world.wind_ne, peers)

        if ps.scheme == "consensus":
            plans = consensus_cycle(order, plans, solve, ps.consensus_rounds)
        else:
            plans = sequential_cycle(order, plans, solve)
        for aid, p in plans.items():
            first_plans.setdefault(aid, p)
        controls = {aid: p.control_at for aid, p in plans.items()}
        for _ in range(min(steps_per_cycle, n_steps - step)):
            world.step(controls)
            step += 1
            rec.sample()
        if progress:
            progress(world.t_s)

    return rec.finish(first_plans, {aid: a.stats for aid, a in agents.items()}, time.perf_counter() - wall0)


