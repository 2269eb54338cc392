"""The planning side of one agent: solve, keep the last good plan, fall back honestly.

Independent of transport and clock: the one-process loop and the agent process both
call `replan` with the current state and whatever peer plans they hold.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from cloverleaf.agents.planner import Planner, PlanResult
from cloverleaf.kernel.config import PlannerConfig
from cloverleaf.kernel.models import V, rk4_step
from cloverleaf.kernel.plan import Plan, TargetTrack
from cloverleaf.kernel.stats import SolveStats

log = logging.getLogger(__name__)


class PlanningAgent:
    def __init__(self, vehicle_id: str, cfg: PlannerConfig, replan_s: float) -> None:
        self.vehicle_id = vehicle_id
        self.cfg = cfg
        self.replan_s = replan_s
        self.planner = Planner(cfg)
        self.last_good: Plan | None = None
        self.last_result: PlanResult | None = None
        self.stats = SolveStats()
        self.consecutive_failures = 0
        self.loitering = False

    def replan(
        self,
        x0: np.ndarray,
        t0_s: float,
        tracks: Sequence[TargetTrack],
        wind_ne: np.ndarray,
        peer_plans: Sequence[Plan] = (),
        pull: Sequence[float] | None = None,
    ) -> Plan:
        """A plan to fly from t0_s: the new solution, or the last good one if the solve failed.
        `pull`: the distance pull per target (several targets: towards the assigned one)."""
        # after a failed solve, start cold: a warm start from an ever older plan keeps failing
        warm = self.last_good if self.consecutive_failures == 0 else None
        res = self.planner.solve(x0, t0_s, tracks, wind_ne, peer_plans, warm=warm, pull=pull)
        self.last_result = res
        self.stats.replans += 1
        self.stats.solve_times_s.append(res.solve_time_s)
        self.stats.iterations.append(res.iterations)
        if res.success:
            self.last_good = res.plan
            self.consecutive_failures = 0
            self.loitering = False
            return res.plan
        self.stats.failed_solves += 1
        self.consecutive_failures += 1
        if self.last_good is not None and self.last_good.end_s >= t0_s + self.replan_s:
            self.stats.fallbacks += 1
            log.warning("%s t=%.1fs solve failed (%s); flying last good plan from t=%.1fs",
                        self.vehicle_id, t0_s, res.status, self.last_good.start_s)
            return self.last_good
        if self.consecutive_failures >= SAFE_LOITER_AFTER or not np.isfinite(res.max_defect) or res.max_defect > 1e-2:
            self.stats.safe_loiters += 1
            self.loitering = True
            log.warning("%s t=%.1fs %d failed solves in a row and no good plan left: safe loiter",
                        self.vehicle_id, t0_s, self.consecutive_failures)
            return loiter_plan(np.nan_to_num(x0), t0_s, res.plan.t_s - res.plan.t_s[0], wind_ne, self.cfg)
        self.stats.unconverged += 1
        log.warning("%s t=%.1fs solve failed (%s) and no good plan covers the next %.1fs; "
                    "flying the unconverged iterate (max defect %.3g)",
                    self.vehicle_id, t0_s, res.status, self.replan_s, res.max_defect)
        return res.plan


SAFE_LOITER_AFTER = 3  # consecutive failed solves before giving up on the optimiser


def loiter_plan(x0: np.ndarray, t0_s: float, offsets_s: np.ndarray, wind_ne: np.ndarray, cfg: PlannerConfig,
                bank_rad: float = 0.35) -> Plan:
    """A steady turn at the slowest speed from the current state: flyable by any autopilot,
    never leaves the area. (Through MAVLink the bridge also stops its roll stream, so the
    autopilot loiters over the guided point above the target.)"""
    speed = max(cfg.limits.speed_min_m_s * 1.1, min(float(x0[V]), cfg.limits.speed_max_m_s))
    x = np.array([x0[0], x0[1], speed, x0[3]], dtype=float)
    u = np.array([0.0, min(bank_rad, cfg.limits.bank_max_rad)])
    states, t = [x.copy()], 0.0
    for target in offsets_s[1:]:
        while t < target - 1e-9:
            dt = min(0.1, target - t)
            x = rk4_step(x, lambda _t: u, t, dt, np.asarray(wind_ne, dtype=float))
            t += dt
        states.append(x.copy())
    return Plan(t0_s + np.asarray(offsets_s), np.array(states), np.tile(u, (len(offsets_s), 1)),
                (float(wind_ne[0]), float(wind_ne[1])), cfg.alt_m, cfg.camera)
