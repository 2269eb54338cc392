"""`cloverleaf run`: the whole team and the simulator in one process, lockstep.

Every replan period each agent re-plans (in the scheme's order), then the simulator flies
the first replan period of every plan. This is the reference the distributed launch is
compared with; it uses the same planner, scheme and simulator code, and the same
stepping: the mission (`sim.mission`) with the direct fleet under the lockstep clock
(`sim.clock`), which here waits for agents in this process instead of on the mesh.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from cloverleaf.agents.runtime import CentralAgent, PlanningAgent
from cloverleaf.coordinator import make_scheme
from cloverleaf.coordinator.assignment import pull_weights, team_assigner
from cloverleaf.kernel.plan import Plan
from cloverleaf.kernel.scenario import Scenario
from cloverleaf.kernel.stats import SolveStats
from cloverleaf.sim.clock import Lockstep
from cloverleaf.sim.fleet import DirectFleet, FleetOptions
from cloverleaf.sim.mission import Mission
from cloverleaf.sim.reporting.record import RunRecord

Progress = Callable[[float], None]


def run_closed_loop(
    scenario: Scenario,
    progress: Progress | None = None,
    agent_factory: Callable[..., PlanningAgent] = PlanningAgent,
) -> RunRecord:
    """Fly the scenario; `agent_factory(id, planner_config, replan_s)` makes each agent."""
    wall0 = time.perf_counter()
    mission = Mission(scenario, DirectFleet(scenario, FleetOptions()))
    team = InProcessTeam(scenario, mission, agent_factory)
    mission.start()
    Lockstep().fly(mission, team, progress)
    return mission.finish(team.stats(), time.perf_counter() - wall0)


class InProcessTeam:
    """The lockstep clock's driver (`sim.clock.Driver`) with every agent in this process:
    each cycle the team plans, in the scheme's order, from the truth at the cycle's start."""

    def __init__(self, scenario: Scenario, mission: Mission, agent_factory: Callable[..., PlanningAgent]) -> None:
        ps = scenario.planner
        self.mission = mission
        self.order = [v.id for v in scenario.vehicles]
        self.agents = {v.id: agent_factory(v.id, scenario.planner_config(v.id), ps.replan_s)
                       for v in scenario.vehicles}
        self.scheme = make_scheme(ps.scheme, ps.consensus_rounds)
        self.central = CentralAgent({v.id: scenario.planner_config(v.id) for v in scenario.vehicles}, ps.replan_s) \
            if self.scheme.joint else None
        self.n_targets = len(scenario.targets)
        self.assigner = team_assigner(scenario) if self.n_targets > 1 else None
        self.plans: dict[str, Plan] = {}

    def stopped(self) -> bool:
        return False

    def begin_cycle(self, cycle: int) -> None:
        world = self.mission.world
        t0, tracks = world.t_s, world.tracks()
        # who watches which target this cycle, from the plans everyone holds (the last cycle's)
        assigned = self.assigner.update(t0, self.plans, tracks) if self.assigner is not None else {}
        pulls = {aid: pull_weights(assigned[aid], self.n_targets) for aid in assigned}

        def solve(aid: str, peers: Sequence[Plan]) -> Plan:
            return self.agents[aid].replan(world.state(aid), t0, tracks, world.wind_ne, peers, pulls.get(aid))

        if self.central is not None:
            self.plans = self.central.replan({aid: world.state(aid) for aid in self.order}, t0, tracks, world.wind_ne)
        else:
            self.plans = self.scheme.cycle(self.order, self.plans, solve)
        self.mission.adopt(self.plans)

    def serve(self, timeout_s: float) -> None:
        pass  # nothing to serve: the agents answer in place

    def publish(self) -> None:
        pass  # nobody to tell: the agents read the truth

    def stats(self) -> dict[str, SolveStats]:
        return {aid: (self.central.stats if self.central else a.stats) for aid, a in self.agents.items()}
