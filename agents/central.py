"""The centralised baseline: one joint DCNLP of every aircraft (paper case 4).

The state vector is augmented per aircraft; the cost is `agents.objective.team_stage`:
every aircraft's effort and distance terms, the team J_tiv (the soft minimum over all
aircraft) and, with three or more aircraft, the same overlap incentive each agent is
charged. Transcription, surrogate, weights and solver pair are the per-agent planner's,
so the scale comparison is between the same problem, decomposed or not.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from cloverleaf.agents.objective import target_at, team_stage
from cloverleaf.agents.solver import SolverPair
from cloverleaf.agents.transcription import (
    align_guess,
    bank_rate_limits,
    cold_guess,
    control_bounds,
    midpoint_speed_limits,
    segment_speed_limits,
    state_bounds,
    transcribe,
    unpack,
    unwrap_heading,
    variables_per_vehicle,
)
from cloverleaf.kernel.collocation import simpson_weights
from cloverleaf.kernel.config import PlannerConfig
from cloverleaf.kernel.models import NU, NX
from cloverleaf.kernel.plan import Plan, TargetTrack


@dataclass(frozen=True)
class JointResult:
    success: bool
    status: str
    cost: float
    iterations: int
    solve_time_s: float
    plans: dict[str, Plan]
    max_defect: float = float("inf")  # the largest collocation defect of the solution (inf: none)


class CentralPlanner:
    """`cfgs` maps each vehicle id to its planner configuration (its limits, altitude and
    camera; the horizon, weights and surrogate must agree)."""

    def __init__(self, cfgs: dict[str, PlannerConfig], compiled: bool | None = None) -> None:
        self.ids = list(cfgs)
        self.cfgs = cfgs
        first = cfgs[self.ids[0]]
        self.n, self.seg, self.n_targets = first.n_segments, first.seg_s, first.n_targets
        for c in cfgs.values():
            if (c.n_segments, c.horizon_s, c.samples_per_segment, c.weights, c.surrogate) != (
                    first.n_segments, first.horizon_s, first.samples_per_segment, first.weights, first.surrogate):
                raise ValueError("central planning needs one horizon, grid, weights and surrogate for all")
        self._build(first, compiled if compiled is not None else first.compiled)
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # w, lam_x, lam_g

    def _build(self, first: PlannerConfig, compiled: bool) -> None:
        n, seg, K = self.n, self.seg, len(self.ids)
        cfgs = [self.cfgs[v] for v in self.ids]
        x0 = ca.SX.sym("x0", NX, K)
        Xf = [ca.SX.sym(f"X{v}", NX, n) for v in range(K)]
        Us = [ca.SX.sym(f"U{v}", NU, n + 1) for v in range(K)]
        tracks = ca.SX.sym("tracks", 4, self.n_targets)
        wind = ca.SX.sym("wind", 2)
        m = first.samples_per_segment
        quad = simpson_weights(n, 1.0, m)
        rows: list[Any] = []  # defects, then any midpoint speed rows
        defects: list[Any] = []
        lbg, ubg, grids = [], [], []
        for v, c in enumerate(cfgs):
            tr = transcribe(ca.horzcat(x0[:, v], Xf[v]), Us[v], wind, seg, m)
            rows += tr.defects
            defects += tr.defects
            lbg.append(np.zeros(NX * n))
            ubg.append(np.zeros(NX * n))
            if c.midpoint_speed_limits:
                mid, lo, hi = midpoint_speed_limits(tr.midpoints, c.limits)
                rows += mid
                lbg.append(lo)
                ubg.append(hi)
            rate_rows, lo, hi = bank_rate_limits(Us[v], seg, c.limits)
            if rate_rows:
                rows += rate_rows
                lbg.append(lo)
                ubg.append(hi)
            if c.segment_speed_limits:
                seg_rows, lo, hi = segment_speed_limits(ca.horzcat(x0[:, v], Xf[v]), Us[v], seg, c.limits)
                rows += seg_rows
                lbg.append(lo)
                ubg.append(hi)
            grids.append(tr)
        self._lbg, self._ubg = np.concatenate(lbg), np.concatenate(ubg)
        cost = 0
        for g in range(m * n + 1):
            targets = [target_at(tracks, j, g * seg / m) for j in range(self.n_targets)]
            cost += quad[g] * seg * team_stage(
                [tr.grid_x[g] for tr in grids], [tr.grid_u[g] for tr in grids], targets,
                alts=[c.alt_m for c in cfgs], accel_maxes=[c.limits.accel_max_m_s2 for c in cfgs],
                bank_maxes=[c.limits.bank_max_rad for c in cfgs], cams=[c.camera for c in cfgs],
                w=first.weights, sur=first.surrogate,
                gimbals=[c.gimbal for c in cfgs] if any(c.gimbal for c in cfgs) else None)
        dec = ca.veccat(*[ca.veccat(Xf[v], Us[v]) for v in range(K)])
        par = ca.veccat(x0, tracks, wind)
        nlp = {"x": dec, "p": par, "f": cost, "g": ca.veccat(*rows)}
        self.solvers = SolverPair("central", nlp, first.max_iter, first.max_wall_s * K, compiled,
                                  f"the joint NLP of {K} aircraft")
        lbs, ubs = [], []
        for c in cfgs:
            (lx, ux), (lu, uu) = state_bounds(c.limits, n), control_bounds(c.limits, n + 1)
            lbs += [lx, lu]
            ubs += [ux, uu]
        self._lbw, self._ubw = np.concatenate(lbs), np.concatenate(ubs)
        self.n_variables = int(dec.numel())
        self._defect_fn = ca.Function("central_defects", [dec, par], [ca.veccat(*defects)])

    def solve(self, x0s: dict[str, np.ndarray], t0_s: float, tracks: Sequence[TargetTrack], wind_ne: np.ndarray,
              warm: dict[str, Plan] | None = None) -> JointResult:
        n, seg = self.n, self.seg
        t_nodes = t0_s + np.arange(n + 1) * seg
        wind_ne = np.asarray(wind_ne, dtype=float)
        unwrapped = [unwrap_heading(x0s[v]) for v in self.ids]
        guess = []
        for vid, (x0, _) in zip(self.ids, unwrapped, strict=True):
            if warm and vid in warm:
                xs, us = warm[vid].guess_for(t_nodes)
                xs = align_guess(xs, x0)
            else:
                xs, us = cold_guess(x0, wind_ne, n + 1, seg)
            guess += [xs[1:].ravel(), us.ravel()]
        w0 = np.clip(np.concatenate(guess), self._lbw, self._ubw)
        track_par = np.array([[*tr.position_at(t0_s), *tr.vel_ne_m_s] for tr in tracks], dtype=float)
        par = np.concatenate([np.array([x0 for x0, _ in unwrapped]).ravel(), track_par.ravel(), wind_ne])
        args: dict[str, Any] = dict(x0=w0, p=par, lbx=self._lbw, ubx=self._ubw, lbg=self._lbg, ubg=self._ubg)
        warm_start = bool(warm) and self._last is not None
        if warm_start and self._last is not None:
            args.update(lam_x0=self._last[1], lam_g0=self._last[2])
        out = self.solvers.solve(warm_start, **args)
        w_opt = np.asarray(out.sol["x"]).ravel() if out.sol is not None else np.full(len(w0), np.nan)
        success = out.success and bool(np.all(np.isfinite(w_opt)))
        plans, size = {}, variables_per_vehicle(n)
        for i, (vid, (x0, turns)) in enumerate(zip(self.ids, unwrapped, strict=True)):
            if not np.all(np.isfinite(w_opt)):  # an evaluation error: the guess, flagged failed
                states, us = cold_guess(x0, wind_ne, n + 1, seg)
            else:
                states, us = unpack(w_opt[i * size:(i + 1) * size], n, x0, turns)
            c = self.cfgs[vid]
            plans[vid] = Plan(t_nodes, states, us, (float(wind_ne[0]), float(wind_ne[1])), c.alt_m, c.camera,
                              gimbal=c.gimbal)
        if success and out.sol is not None:
            self._last = (w_opt, np.asarray(out.sol["lam_x"]).ravel(), np.asarray(out.sol["lam_g"]).ravel())
        cost = float(out.sol["f"]) if out.sol is not None else float("inf")
        max_defect = (float(np.max(np.abs(np.asarray(self._defect_fn(w_opt, par))))) if np.all(np.isfinite(w_opt))
                      else float("inf"))
        return JointResult(success, out.status, cost, out.iterations, out.solve_time_s, plans, max_defect)
