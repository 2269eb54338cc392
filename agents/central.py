"""The centralised baseline: one joint DCNLP of every aircraft (paper case 4).

The state vector is augmented per aircraft; the cost is the paper's team cost: every
aircraft's control-effort and distance terms plus W4 times the team J_tiv, the (soft)
minimum over all aircraft. Same transcription, surrogate, weights and solver settings as
the per-agent planner, so the comparison is of the decomposition alone.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np

from agents.codegen import compiled_solver
from agents.collocation import simpson_weights
from agents.plan import Plan, TargetTrack
from agents.planner import PlannerConfig, control_bounds, ipopt_options, midpoint_speed_limits, state_bounds, transcribe
from cloverleaf.models import ACC, BANK, NU, NX, PSI, V, smooth_min, target_in_view_surrogate


@dataclass(frozen=True)
class JointResult:
    success: bool
    status: str
    cost: float
    iterations: int
    solve_time_s: float
    plans: dict[str, Plan]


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
        w, sur = first.weights, first.surrogate
        x0 = ca.SX.sym("x0", NX, K)
        Xf = [ca.SX.sym(f"X{v}", NX, n) for v in range(K)]
        Us = [ca.SX.sym(f"U{v}", NU, n + 1) for v in range(K)]
        tracks = ca.SX.sym("tracks", 4, self.n_targets)
        wind = ca.SX.sym("wind", 2)
        m = first.samples_per_segment
        quad = simpson_weights(n, 1.0, m)
        rows, grids, lbg, ubg = [], [], [], []  # defects, then any midpoint speed rows
        for v in range(K):
            c = self.cfgs[self.ids[v]]
            tr = transcribe(ca.horzcat(x0[:, v], Xf[v]), Us[v], wind, seg, m)
            rows += tr.defects
            lbg.append(np.zeros(NX * n))
            ubg.append(np.zeros(NX * n))
            if c.midpoint_speed_limits:
                mid, lo, hi = midpoint_speed_limits(tr.midpoints, c.limits)
                rows += mid
                lbg.append(lo)
                ubg.append(hi)
            grids.append((tr.grid_x, tr.grid_u))
        self._lbg, self._ubg = np.concatenate(lbg), np.concatenate(ubg)
        cost = 0
        for g in range(m * n + 1):
            offset_s = g * seg / m
            stage = 0
            views = {j: [] for j in range(self.n_targets)}
            for v, vid in enumerate(self.ids):
                c = self.cfgs[vid]
                x, u = grids[v][0][g], grids[v][1][g]
                stage += w.accel * (u[ACC] / c.limits.accel_max_m_s2) ** 2
                stage += w.bank * (u[BANK] / c.limits.bank_max_rad) ** 2
                for j in range(self.n_targets):
                    tgt = tracks[0:2, j] + tracks[2:4, j] * offset_s
                    stage += w.distance * ((x[0] - tgt[0]) ** 2 + (x[1] - tgt[1]) ** 2) / w.distance_scale_m**2
                    views[j].append(target_in_view_surrogate(x, u[BANK], c.alt_m, tgt, c.camera, sur))
            for j in range(self.n_targets):
                stage += w.view * smooth_min(views[j], sur.team_sharpness)
            cost += quad[g] * seg * stage
        dec = ca.veccat(*[ca.veccat(Xf[v], Us[v]) for v in range(K)])
        par = ca.veccat(x0, tracks, wind)
        nlp = {"x": dec, "p": par, "f": cost, "g": ca.veccat(*rows)}
        opts = ipopt_options(first.max_iter, first.max_wall_s * K)
        cold_opts = {**opts, "ipopt.max_iter": max(first.max_iter, 500)}
        warm_opts = {**opts, "ipopt.warm_start_init_point": "yes"}
        cold = ca.nlpsol("central", "ipopt", nlp, cold_opts)
        warm = ca.nlpsol("central", "ipopt", nlp, warm_opts)
        if compiled:
            cold, warm = compiled_solver(cold, cold_opts), compiled_solver(warm, warm_opts)
        self._cold, self._warm = cold, warm
        lbs, ubs = [], []
        for vid in self.ids:
            lim = self.cfgs[vid].limits
            (lx, ux), (lu, uu) = state_bounds(lim, n), control_bounds(lim, n + 1)
            lbs += [lx, lu]
            ubs += [ux, uu]
        self._lbw, self._ubw = np.concatenate(lbs), np.concatenate(ubs)
        self.n_variables = int(dec.numel())

    def solve(self, x0s: dict[str, np.ndarray], t0_s: float, tracks: Sequence[TargetTrack], wind_ne: np.ndarray,
              warm: dict[str, Plan] | None = None) -> JointResult:
        n, seg = self.n, self.seg
        t_nodes = t0_s + np.arange(n + 1) * seg
        x0 = np.array([np.asarray(x0s[v], dtype=float) for v in self.ids])
        turns = np.round(x0[:, PSI] / (2 * math.pi))
        x0[:, PSI] -= turns * 2 * math.pi
        guess = []
        for i, vid in enumerate(self.ids):
            if warm and vid in warm:
                xs, us = warm[vid].guess_for(t_nodes)
                xs[:, PSI] -= 2 * math.pi * np.round((xs[0, PSI] - x0[i, PSI]) / (2 * math.pi))
            else:
                tau = np.arange(n + 1) * seg
                xs = np.tile(x0[i], (n + 1, 1))
                xs[:, 0] += (x0[i, V] * math.cos(x0[i, PSI]) + wind_ne[0]) * tau
                xs[:, 1] += (x0[i, V] * math.sin(x0[i, PSI]) + wind_ne[1]) * tau
                us = np.zeros((n + 1, NU))
            guess += [xs[1:].ravel(), us.ravel()]
        w0 = np.clip(np.concatenate(guess), self._lbw, self._ubw)
        track_par = np.array([[*tr.position_at(t0_s), *tr.vel_ne_m_s] for tr in tracks], dtype=float)
        par = np.concatenate([x0.ravel(), track_par.ravel(), np.asarray(wind_ne, dtype=float)])
        args = dict(x0=w0, p=par, lbx=self._lbw, ubx=self._ubw, lbg=self._lbg, ubg=self._ubg)
        solver = self._cold
        if warm and self._last is not None:
            args.update(lam_x0=self._last[1], lam_g0=self._last[2])
            solver = self._warm
        start = time.perf_counter()
        sol = solver(**args)
        elapsed = time.perf_counter() - start
        stats = solver.stats()
        w_opt = np.asarray(sol["x"]).ravel()
        success = bool(stats.get("success", False)) and bool(np.all(np.isfinite(w_opt)))
        plans, k = {}, 0
        for i, vid in enumerate(self.ids):
            xs = w_opt[k:k + NX * n].reshape(n, NX)
            k += NX * n
            us = w_opt[k:k + NU * (n + 1)].reshape(n + 1, NU)
            k += NU * (n + 1)
            states = np.vstack([x0[i], xs])
            states[:, PSI] += turns[i] * 2 * math.pi
            c = self.cfgs[vid]
            plans[vid] = Plan(t_nodes, states, us, (float(wind_ne[0]), float(wind_ne[1])), c.alt_m, c.camera)
        if success:
            self._last = (w_opt, np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
        return JointResult(success, str(stats.get("return_status")), float(sol["f"]), int(stats.get("iter_count", -1)),
                           elapsed, plans)
