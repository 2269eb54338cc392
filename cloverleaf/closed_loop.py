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
from cloverleaf.agents.targets import TargetBook
from cloverleaf.coordinator import make_scheme
from cloverleaf.coordinator.assignment import pull_weights, team_assigner
from cloverleaf.kernel.eventlog import EventLog
from cloverleaf.kernel.plan import Plan, TargetTrack
from cloverleaf.kernel.scenario import Scenario
from cloverleaf.kernel.search import SearchSettings, camera_filter, target_starts, team_search
from cloverleaf.kernel.stats import SolveStats
from cloverleaf.sim.clock import Lockstep
from cloverleaf.sim.fleet import DirectFleet, FleetOptions
from cloverleaf.sim.mission import Mission
from cloverleaf.sim.reporting.record import RunRecord
from cloverleaf.sim.truth.cameras import Cameras

Progress = Callable[[float], None]


def run_closed_loop(
    scenario: Scenario,
    progress: Progress | None = None,
    agent_factory: Callable[..., PlanningAgent] = PlanningAgent,
    target_fixes: str = "truth",
    search: SearchSettings | None = None,
) -> RunRecord:
    """Fly the scenario; `agent_factory(id, planner_config, replan_s)` makes each agent.
    `target_fixes`: "truth" (the agents plan on the truth) or "camera" (only on what the
    aircraft's simulated detectors find, `sim.truth.cameras`), searching as `search` says."""
    wall0 = time.perf_counter()
    cameras = Cameras(scenario) if target_fixes == "camera" else None
    mission = Mission(scenario, DirectFleet(scenario, FleetOptions()), cameras=cameras)
    team = InProcessTeam(scenario, mission, agent_factory, cameras, search)
    mission.start()
    Lockstep().fly(mission, team, progress)
    return mission.finish(team.stats(), time.perf_counter() - wall0)


class InProcessTeam:
    """The lockstep clock's driver (`sim.clock.Driver`) with every agent in this process:
    each cycle the team plans, in the scheme's order, from the truth at the cycle's start."""

    def __init__(self, scenario: Scenario, mission: Mission, agent_factory: Callable[..., PlanningAgent],
                 cameras: Cameras | None = None, search: SearchSettings | None = None) -> None:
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
        # camera detections only: every agent fuses every aircraft's detections, so one book
        # is every agent's (over the mesh each agent keeps its own, fed the same detections)
        self.cameras = cameras
        self.book = TargetBook("team", [t.id for t in scenario.targets], camera_filter(scenario.filter),
                               EventLog(None, "team"), target_starts(scenario),
                               team_search(search or SearchSettings(), scenario)) \
            if cameras is not None else None

    def _tracks(self, t0: float) -> tuple[list[TargetTrack], dict[str, list[TargetTrack]]]:
        """The tracks to assign on, and each agent's to plan on: the truth, or the book's."""
        if self.book is None or self.cameras is None:
            truth = self.mission.world.tracks()
            return truth, dict.fromkeys(self.order, truth)
        for d in self.cameras.take():
            self.book.add(d.target, d.fix, t0)
        self.book.check(t0)
        n = len(self.order)
        world = self.mission.world
        return self.book.tracks(t0), {aid: self.book.plan_tracks(t0, i, n, tuple(world.state(aid)[:2]))
                                      for i, aid in enumerate(self.order)}

    def stopped(self) -> bool:
        return False

    def begin_cycle(self, cycle: int) -> None:
        world = self.mission.world
        t0 = world.t_s
        tracks, own = self._tracks(t0)
        # who watches which target this cycle, from the plans everyone holds (the last cycle's)
        assigned = self.assigner.update(t0, self.plans, tracks) if self.assigner is not None else {}
        pulls = {aid: pull_weights(assigned[aid], self.n_targets) for aid in assigned}

        # a search just handed over to tracking: the last plans were for the search aims
        fresh = {"fresh": True} if self.book is not None and self.book.handed_over(t0) else {}

        def solve(aid: str, peers: Sequence[Plan]) -> Plan:
            return self.agents[aid].replan(world.state(aid), t0, own[aid], world.wind_ne, peers, pulls.get(aid),
                                           **fresh)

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
