"""The planning side of one agent: solve, keep the last good plan, fall back honestly.

Independent of transport and clock: the one-process loop and the agent process both
call `replan` with the current state and whatever peer plans they hold.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from agents.plan import Plan, TargetTrack
from agents.planner import Planner, PlannerConfig, PlanResult

log = logging.getLogger(__name__)


@dataclass
class SolveStats:
    solve_times_s: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    replans: int = 0
    failed_solves: int = 0
    fallbacks: int = 0


class PlanningAgent:
    def __init__(self, vehicle_id: str, cfg: PlannerConfig, replan_s: float) -> None:
        self.vehicle_id = vehicle_id
        self.cfg = cfg
        self.replan_s = replan_s
        self.planner = Planner(cfg)
        self.last_good: Plan | None = None
        self.last_result: PlanResult | None = None
        self.stats = SolveStats()

    def replan(
        self,
        x0: np.ndarray,
        t0_s: float,
        tracks: Sequence[TargetTrack],
        wind_ne: np.ndarray,
        peer_plans: Sequence[Plan] = (),
    ) -> Plan:
        """A plan to fly from t0_s: the new solution, or the last good one if the solve failed."""
        res = self.planner.solve(x0, t0_s, tracks, wind_ne, peer_plans, warm=self.last_good)
        self.last_result = res
        self.stats.replans += 1
        self.stats.solve_times_s.append(res.solve_time_s)
        self.stats.iterations.append(res.iterations)
        if res.success:
            self.last_good = res.plan
            return res.plan
        self.stats.failed_solves += 1
        if self.last_good is not None and self.last_good.end_s >= t0_s + self.replan_s:
            self.stats.fallbacks += 1
            log.warning("%s t=%.1fs solve failed (%s); flying last good plan from t=%.1fs",
                        self.vehicle_id, t0_s, res.status, self.last_good.start_s)
            return self.last_good
        log.warning("%s t=%.1fs solve failed (%s) and no good plan covers the next %.1fs; "
                    "flying the unconverged iterate (max defect %.3g)",
                    self.vehicle_id, t0_s, res.status, self.replan_s, res.max_defect)
        return res.plan
