"""The planning side of an agent: solve, keep the last good plan, fall back honestly.

`PlanningAgent` plans one aircraft; `CentralAgent` plans every aircraft in one joint
solve (the central scheme). Both follow one fallback rule (`after_failure`). They are
independent of transport and clock: the one-process loop and the agent process both
call `replan` with the current state and whatever peer plans they hold.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from cloverleaf.agents.central import CentralPlanner, JointResult
from cloverleaf.agents.planner import Planner, PlanResult
from cloverleaf.kernel.config import PlannerConfig
from cloverleaf.kernel.models import Limits, V, rk4_step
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
        self.limits: Limits | None = None  # the next solves' envelope when stricter than cfg's (an autopilot's)

    def replan(
        self,
        x0: np.ndarray,
        t0_s: float,
        tracks: Sequence[TargetTrack],
        wind_ne: np.ndarray,
        peer_plans: Sequence[Plan] = (),
        pull: Sequence[float] | None = None,
        fresh: bool = False,
    ) -> Plan:
        """A plan to fly from t0_s: the new solution, or the last good one if the solve failed.
        `pull`: the distance pull per target (several targets: towards the assigned one).
        `fresh`: what the plan is for changed (a search handed over to tracking): the last
        plan is a guess for the old aim, so a cold start is solved too and the cheaper kept.
        A gimballed camera's plan carries the aim its gimbal points at (`Plan.aimed`)."""
        return self._replan(x0, t0_s, tracks, wind_ne, peer_plans, pull, fresh).aimed(x0[:2], t0_s, tracks, pull)

    def _replan(self, x0: np.ndarray, t0_s: float, tracks: Sequence[TargetTrack], wind_ne: np.ndarray,
                peer_plans: Sequence[Plan], pull: Sequence[float] | None, fresh: bool) -> Plan:
        # after a failed solve, start cold: a warm start from an ever older plan keeps failing
        warm = self.last_good if self.consecutive_failures == 0 else None
        res = self.planner.solve(x0, t0_s, tracks, wind_ne, peer_plans, warm=warm, pull=pull, limits=self.limits)
        if fresh and warm is not None:
            cold = self.planner.solve(x0, t0_s, tracks, wind_ne, peer_plans, warm=None, pull=pull, limits=self.limits)
            took = res.solve_time_s + cold.solve_time_s
            if cold.success and (not res.success or cold.cost < res.cost):
                res = cold
            res = replace(res, solve_time_s=took)
        self.last_result = res
        self.stats.replans += 1
        self.stats.solve_times_s.append(res.solve_time_s)
        self.stats.iterations.append(res.iterations)
        if res.success:
            self.last_good = res.plan
            self.consecutive_failures = 0
            self.loitering = False
            return res.plan
        self.consecutive_failures += 1
        then = after_failure(self.stats, self.consecutive_failures, self.last_good is not None
                             and self.last_good.end_s >= t0_s + self.replan_s, res.max_defect)
        if then == LAST_GOOD:
            assert self.last_good is not None
            log.warning("%s t=%.1fs solve failed (%s); flying last good plan from t=%.1fs",
                        self.vehicle_id, t0_s, res.status, self.last_good.start_s)
            return self.last_good
        if then == LOITER:
            self.loitering = True
            log.warning("%s t=%.1fs %d failed solves in a row and no good plan left: safe loiter",
                        self.vehicle_id, t0_s, self.consecutive_failures)
            cfg = self.cfg if self.limits is None else replace(self.cfg, limits=self.limits)
            return loiter_plan(np.nan_to_num(x0), t0_s, res.plan.t_s - res.plan.t_s[0], wind_ne, cfg)
        log.warning("%s t=%.1fs solve failed (%s) and no good plan covers the next %.1fs; "
                    "flying the unconverged iterate (max defect %.3g)",
                    self.vehicle_id, t0_s, res.status, self.replan_s, res.max_defect)
        return res.plan

    def retry_alone(self, x0: np.ndarray, t0_s: float, tracks: Sequence[TargetTrack], wind_ne: np.ndarray,
                    pull: Sequence[float] | None = None) -> Plan | None:
        """After a solve with peers' plans failed: the same solve without them, cold. If it
        succeeds, a peer's plan made the solve fail (the caller stops fusing it) and its plan
        is flown instead of the fallback; the replan's solve time includes both solves."""
        res = self.planner.solve(x0, t0_s, tracks, wind_ne, (), warm=None, pull=pull, limits=self.limits)
        if self.stats.solve_times_s:
            self.stats.solve_times_s[-1] += res.solve_time_s
        if not res.success:
            return None
        self.last_result, self.last_good = res, res.plan
        self.consecutive_failures, self.loitering = 0, False
        return res.plan.aimed(x0[:2], t0_s, tracks, pull)


SAFE_LOITER_AFTER = 3  # consecutive failed solves before giving up on the optimiser
LAST_GOOD, LOITER, ITERATE = "last good", "loiter", "iterate"


def after_failure(stats: SolveStats, failures: int, last_good_covers: bool, max_defect: float) -> str:
    """What to fly after a failed solve (counted in `stats`): the last good plan while it
    covers the next replan period; else, after `SAFE_LOITER_AFTER` failures in a row or
    with an iterate far from flyable, a safe loiter; else the unconverged iterate."""
    stats.failed_solves += 1
    if last_good_covers:
        stats.fallbacks += 1
        return LAST_GOOD
    if failures >= SAFE_LOITER_AFTER or not np.isfinite(max_defect) or max_defect > 1e-2:
        stats.safe_loiters += 1
        return LOITER
    stats.unconverged += 1
    return ITERATE


class CentralAgent:
    """The joint solve of every aircraft (`cfgs`: each one's planner configuration), with
    the one agent's fallback rule: after a failed solve it starts cold, flies the last
    good plans while they all cover the next replan period, else loiters safely (every
    aircraft) or flies the unconverged iterate. More than four aircraft solve uncompiled
    (the joint NLP's C code would take long to build)."""

    def __init__(self, cfgs: dict[str, PlannerConfig], replan_s: float, planner: CentralPlanner | None = None) -> None:
        self.cfgs = cfgs
        self.replan_s = replan_s
        self.planner = planner if planner is not None else CentralPlanner(cfgs, compiled=len(cfgs) <= 4)
        self.last_good: dict[str, Plan] | None = None
        self.last_result: JointResult | None = None
        self.stats = SolveStats()
        self.consecutive_failures = 0
        self.loitering = False

    def replan(self, x0s: dict[str, np.ndarray], t0_s: float, tracks: Sequence[TargetTrack],
               wind_ne: np.ndarray) -> dict[str, Plan]:
        plans = self._replan(x0s, t0_s, tracks, wind_ne)
        if all(p.gimbal is None for p in plans.values()):
            return plans  # the very plans (the last good ones are handed back as they are)
        return {vid: p.aimed(x0s[vid][:2], t0_s, tracks) for vid, p in plans.items()}

    def _replan(self, x0s: dict[str, np.ndarray], t0_s: float, tracks: Sequence[TargetTrack],
                wind_ne: np.ndarray) -> dict[str, Plan]:
        warm = self.last_good if self.consecutive_failures == 0 else None
        res = self.planner.solve(x0s, t0_s, list(tracks), wind_ne, warm=warm)
        self.last_result = res
        st = self.stats
        st.replans += 1
        st.solve_times_s.append(res.solve_time_s)
        st.iterations.append(res.iterations)
        if res.success:
            self.last_good = res.plans
            self.consecutive_failures = 0
            self.loitering = False
            return res.plans
        self.consecutive_failures += 1
        covers = self.last_good is not None and min(p.end_s for p in self.last_good.values()) >= t0_s + self.replan_s
        then = after_failure(st, self.consecutive_failures, covers, res.max_defect)
        log.warning("central t=%.1fs joint solve failed (%s): %s", t0_s, res.status,
                    {LAST_GOOD: "flying the last good plans", LOITER: "safe loiter",
                     ITERATE: "flying the unconverged iterate"}[then])
        if then == LAST_GOOD and self.last_good is not None:
            return self.last_good
        if then == LOITER:
            self.loitering = True
            return {vid: loiter_plan(np.nan_to_num(x0s[vid]), t0_s, p.t_s - p.t_s[0], wind_ne, self.cfgs[vid])
                    for vid, p in res.plans.items()}
        return res.plans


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
                (float(wind_ne[0]), float(wind_ne[1])), cfg.alt_m, cfg.camera, gimbal=cfg.gimbal)
