"""`cloverleaf run`: the whole team and the simulator in one process, lockstep.

Every replan period each agent re-plans (in the scheme's order), then the simulator flies
the first replan period of every plan. This is the reference the distributed launch is
compared with; it uses the same planner, scheme and simulator code.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from cloverleaf.agents.runtime import CentralAgent, PlanningAgent
from cloverleaf.coordinator import make_scheme
from cloverleaf.coordinator.assignment import pull_weights, team_assigner
from cloverleaf.kernel.plan import Plan, TargetTrack
from cloverleaf.kernel.scenario import Scenario
from cloverleaf.sim.reporting.record import Recorder, RunRecord
from cloverleaf.sim.truth.world import World, plan_setpoints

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
    scheme = make_scheme(ps.scheme, ps.consensus_rounds)
    central = CentralAgent({v.id: scenario.planner_config(v.id) for v in scenario.vehicles}, ps.replan_s) \
        if scheme.joint else None
    rec = Recorder(world)
    rec.sample()
    steps_per_cycle = round(ps.replan_s / scenario.step_s)
    n_steps = round(scenario.duration_s / scenario.step_s)
    plans: dict[str, Plan] = {}
    first_plans: dict[str, Plan] = {}
    n_targets = len(scenario.targets)
    assigner = team_assigner(scenario) if n_targets > 1 else None

    step = 0
    while step < n_steps:
        t0, tracks = world.t_s, world.tracks()
        # who watches which target this cycle, from the plans everyone holds (the last cycle's)
        assigned = assigner.update(t0, plans, tracks) if assigner is not None else {}
        pulls = {aid: pull_weights(assigned[aid], n_targets) for aid in assigned}

        def solve(aid: str, peers: Sequence[Plan], t0: float = t0, tracks: list[TargetTrack] = tracks,
                  pulls: dict[str, tuple[float, ...]] = pulls) -> Plan:
            return agents[aid].replan(world.state(aid), t0, tracks, world.wind_ne, peers, pulls.get(aid))

        if central is not None:
            plans = central.replan({aid: world.state(aid) for aid in order}, t0, tracks, world.wind_ne)
        else:
            plans = scheme.cycle(order, plans, solve)
        for aid, p in plans.items():
            first_plans.setdefault(aid, p)
        controls = {aid: p.control_at for aid, p in plans.items()}
        for _ in range(min(steps_per_cycle, n_steps - step)):
            setpoints = {aid: plan_setpoints(plans[aid], world.t_s, world.vehicles[aid].spec.alt_m)
                         for aid in world.flight_models() if aid in plans}
            world.step(controls, setpoints=setpoints)
            step += 1
            rec.sample(plans)
        if progress:
            progress(world.t_s)

    stats = {aid: (central.stats if central else a.stats) for aid, a in agents.items()}
    return rec.finish(first_plans, stats, time.perf_counter() - wall0)
