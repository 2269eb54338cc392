"""One aircraft's receding-horizon DCNLP: built once, solved every replan.

Problem (`agents.objective`), transcription (`agents.transcription`) and solver
(`agents.solver`) are kept apart; this module only assembles them. Each solve changes
only the parameter vector (x0, target tracks, wind, the peers' view profile, the
vehicle's constants) and the warm start. The peers enter as one soft-minimum profile, so
a change of team size never rebuilds the NLP. A solve never raises on non-convergence:
it returns a `PlanResult` and the caller decides the fallback.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from cloverleaf.agents.objective import agent_stage, holdability, target_at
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
)
from cloverleaf.kernel.collocation import simpson_weights
from cloverleaf.kernel.config import PlannerConfig, Weights
from cloverleaf.kernel.gimbal import Gimbal
from cloverleaf.kernel.models import NU, NX, Camera, Limits, Surrogate, smooth_min
from cloverleaf.kernel.plan import Plan, TargetTrack

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlanResult:
    success: bool
    status: str
    cost: float
    iterations: int
    solve_time_s: float
    plan: Plan
    max_defect: float


@dataclass(frozen=True)
class NlpInstance:
    """One solve's numbers: initial guess, parameters, variable bounds, multipliers."""

    w0: np.ndarray
    par: np.ndarray
    lbw: np.ndarray
    ubw: np.ndarray
    lam: tuple[np.ndarray, np.ndarray] | None
    turns: int
    x0: np.ndarray
    lbg: np.ndarray | None = None  # the constraint rows' bounds, when limits override the built ones
    ubg: np.ndarray | None = None


# The vehicle's constants in the parameter vector: grid step, altitude, the two control
# limits, then the packed weights, camera and surrogate (`kernel.models.Packed`).
_HEAD = 4
_W0 = _HEAD
_C0 = _W0 + Weights.size()
_S0 = _C0 + Camera.size()
N_CONSTANTS = _S0 + Surrogate.size()  # then, for a gimballed camera only, the packed gimbal


class Planner:
    """Hermite–Simpson NLP for one aircraft; `solve` is the only per-cycle call."""

    def __init__(self, cfg: PlannerConfig) -> None:
        self.cfg = cfg
        self._build()
        self._last_lam: tuple[np.ndarray, np.ndarray] | None = None

    # -- construction ---------------------------------------------------------------
    def _constants(self, n_peers: int | None = None, holdable: float = 0.0, limits: Limits | None = None) -> np.ndarray:
        """Per-vehicle numbers that enter the NLP as parameters, so that one compiled
        NLP serves every vehicle with the same grid and slot count."""
        c, lim = self.cfg, limits or self.cfg.limits
        # The overlap incentive. With one peer, the team minimum staggers the passes as long
        # as no aircraft can hold the target alone (paper case 4); as the wind (or the
        # target) lets one hold it, the holdability-scaled weight takes over. With two or
        # more peers the flat weight stands in calm air, and the scaled one in wind or on a
        # moving target where it is larger (benchmarks/families.py --defaults, tuning seeds
        # 1000-1005 at 8 samples: family I's overlap median 0.051 -> 0.026, B's 0.048 -> 0.043).
        peers = c.n_peer_slots if n_peers is None else n_peers
        held = c.weights.overlap_pair * holdable
        team = max(c.weights.overlap, held)
        w = replace(c.weights, overlap=team if peers > 1 else held if peers == 1 else 0.0)
        return np.array([c.seg_s, c.alt_m, lim.accel_max_m_s2, lim.bank_max_rad,
                         *w.pack(), *c.camera.pack(), *c.surrogate.pack(),
                         *(c.gimbal.pack() if c.gimbal is not None else ())], dtype=float)

    def _build(self) -> None:
        cfg = self.cfg
        n = cfg.n_segments
        # x0 is a parameter, not a variable pinned by bounds: IPOPT then never sees it
        x0 = ca.SX.sym("x0", NX)
        X_free = ca.SX.sym("X", NX, n)
        U = ca.SX.sym("U", NU, cfg.n_nodes)
        tracks = ca.SX.sym("tracks", 4, cfg.n_targets)  # (N, E, vN, vE) at plan start
        wind = ca.SX.sym("wind", 2)
        # The peers enter as ONE number per grid point and target: the soft minimum of their
        # views (softmin is associative, so softmin(own, p1..pK) = softmin(own, softmin(p1..pK))).
        # The NLP is then the same whatever the team size: per-agent work stays flat.
        peers = ca.SX.sym("peers", cfg.n_grid, cfg.n_targets)
        n_k = N_CONSTANTS + (Gimbal.size() if cfg.gimbal is not None else 0)
        k = ca.SX.sym("k", n_k)
        # several targets: the distance pull per target (towards the assigned one only)
        pull = ca.SX.sym("pull", cfg.n_targets) if cfg.n_targets > 1 else None
        ks = [k[i] for i in range(n_k)]
        seg, alt, a_max, bank_max = ks[:_HEAD]
        w = Weights.unpack(ks[_W0:_C0])
        cam = Camera.unpack(ks[_C0:_S0])
        if cfg.camera.pitch_rad == 0:  # docs/design.md §3's level camera: a literal 0, not a parameter
            cam = replace(cam, pitch_rad=0.0)
        sur = Surrogate.unpack(ks[_S0:N_CONSTANTS])
        # a pointed camera: the planner plans the aircraft, the gimbal points (docs/design.md §14)
        gimbal = Gimbal.unpack(ks[N_CONSTANTS:]) if cfg.gimbal is not None else None
        pan_limited = cfg.gimbal is not None and not cfg.gimbal.pan_unlimited

        m = cfg.samples_per_segment
        tr = transcribe(ca.horzcat(x0, X_free), U, wind, seg, m)
        quad = simpson_weights(n, 1.0, m)
        cost = 0
        for g, (x, u) in enumerate(zip(tr.grid_x, tr.grid_u, strict=True)):
            targets = [target_at(tracks, j, g * seg / m) for j in range(cfg.n_targets)]
            stage = agent_stage(x, u, targets, [peers[g, j] for j in range(cfg.n_targets)], alt=alt,
                                accel_max=a_max, bank_max=bank_max, cam=cam, w=w, sur=sur,
                                pulls=None if pull is None else [pull[j] for j in range(cfg.n_targets)],
                                gimbal=gimbal, pan_limited=pan_limited)
            cost += quad[g] * seg * stage

        dec = ca.veccat(X_free, U)
        par = ca.veccat(x0, tracks, wind, peers, k) if pull is None else ca.veccat(x0, tracks, wind, peers, k, pull)
        rows = list(tr.defects)
        if cfg.midpoint_speed_limits:
            rows += midpoint_speed_limits(tr.midpoints, cfg.limits)[0]
        rows += bank_rate_limits(U, seg, cfg.limits)[0]
        if cfg.segment_speed_limits:
            rows += segment_speed_limits(ca.horzcat(x0, X_free), U, seg, cfg.limits)[0]
        self.lbg, self.ubg = self.row_bounds(cfg.limits)
        nlp = {"x": dec, "p": par, "f": cost, "g": ca.veccat(*rows)}
        what = (f"the planner ({cfg.n_segments} segments over {cfg.horizon_s:g} s, {cfg.samples_per_segment} "
                f"samples each, {cfg.n_targets} target(s))")
        self.solvers = SolverPair("dcnlp", nlp, cfg.max_iter, cfg.max_wall_s, cfg.compiled, what)
        self._defect_fn = ca.Function("defects", [dec, par], [ca.veccat(*tr.defects)])
        # objective and constraints without derivatives, for derivative-free baselines
        self.objective_fn = ca.Function("f", [dec, par], [cost])
        self.constraints_fn = ca.Function("g", [dec, par], [ca.veccat(*rows)])  # within [lbg, ubg]

        # veccat stacks column by column: nodes 1..n's states, then every node's control.
        self._lbw, self._ubw = self.variable_bounds(cfg.limits)

    def variable_bounds(self, lim: Limits) -> tuple[np.ndarray, np.ndarray]:
        """lbw/ubw: nodes 1..n's states, then every node's control (veccat's order)."""
        (lb_x, ub_x), (lb_u, ub_u) = state_bounds(lim, self.cfg.n_segments), control_bounds(lim, self.cfg.n_nodes)
        return np.concatenate([lb_x, lb_u]), np.concatenate([ub_x, ub_u])

    def row_bounds(self, lim: Limits) -> tuple[np.ndarray, np.ndarray]:
        """lbg/ubg in the rows' order: the defects, then the speed and bank-rate rows that are built."""
        cfg, n = self.cfg, self.cfg.n_segments
        lo, hi = [np.zeros(NX * n)], [np.zeros(NX * n)]
        if cfg.midpoint_speed_limits:
            lo.append(np.full(n, lim.speed_min_m_s))
            hi.append(np.full(n, lim.speed_max_m_s))
        if math.isfinite(cfg.limits.bank_rate_max_rad_s):  # the rows exist only for a finite built rate
            lo.append(np.full(n, -lim.bank_rate_max_rad_s))
            hi.append(np.full(n, lim.bank_rate_max_rad_s))
        if cfg.segment_speed_limits:
            lo.append(np.full(n, lim.speed_min_m_s))
            hi.append(np.full(n, lim.speed_max_m_s))
        return np.concatenate(lo), np.concatenate(hi)

    def within(self, limits: Limits | None) -> Limits | None:
        """`limits` as this NLP can take them per solve: speeds, acceleration and bank; the
        roll rate stays the built one (its rows exist or not). None: the built limits."""
        if limits is None or limits == self.cfg.limits:
            return None
        return replace(limits, bank_rate_max_rad_s=self.cfg.limits.bank_rate_max_rad_s)

    # -- per-cycle ------------------------------------------------------------------
    def peer_profile(self, t0_s: float, peer_plans: Sequence[Plan], tracks: Sequence[TargetTrack]) -> np.ndarray:
        """The team's view without this aircraft on this horizon's grid, (n_grid, n_targets):
        the soft minimum of every peer slot's smooth J_tiv (an empty slot reads 1, no view)."""
        cfg = self.cfg
        if len(peer_plans) > cfg.n_peer_slots:
            raise ValueError(f"{len(peer_plans)} peer plans but only {cfg.n_peer_slots} peer slots")
        t = t0_s + cfg.grid_offsets_s()
        out = np.ones((cfg.n_grid, cfg.n_targets))
        for j, track in enumerate(tracks):
            # a gimbal points at one target: its view of the others does not count (Plan.watches)
            slots = [plan.view_profile(t, track, cfg.surrogate) if plan.watches(j, tracks) else np.ones(cfg.n_grid)
                     for plan in peer_plans]
            slots += [np.ones(cfg.n_grid)] * (cfg.n_peer_slots - len(peer_plans))
            out[:, j] = smooth_min(slots, cfg.surrogate.team_sharpness)
        return out

    def cold_guess(self, x0: np.ndarray, wind_ne: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return cold_guess(x0, wind_ne, self.cfg.n_nodes, self.cfg.seg_s)

    def instance(
        self,
        x0: np.ndarray,
        t0_s: float,
        tracks: Sequence[TargetTrack],
        wind_ne: np.ndarray,
        peer_plans: Sequence[Plan] = (),
        warm: Plan | None = None,
        pull: Sequence[float] | None = None,
        limits: Limits | None = None,
    ) -> NlpInstance:
        """The numbers of one solve: guess, parameters, bounds (also used by benchmarks);
        `limits` (e.g. the autopilot's, `within`) replace the built limits for this solve."""
        cfg = self.cfg
        lim = self.within(limits)
        if len(tracks) != cfg.n_targets:
            raise ValueError(f"planner built for {cfg.n_targets} targets, got {len(tracks)}")
        x0, turns = unwrap_heading(x0)
        wind_ne = np.asarray(wind_ne, dtype=float)
        t_nodes = t0_s + np.arange(cfg.n_nodes) * cfg.seg_s
        xs, us = self.cold_guess(x0, wind_ne) if warm is None else warm.guess_for(t_nodes)
        if warm is not None:
            xs = align_guess(xs, x0)
        xs[0] = x0
        track_par = np.array([[*tr.position_at(t0_s), *tr.vel_ne_m_s] for tr in tracks], dtype=float)
        parts = [x0, track_par.ravel(), wind_ne, self.peer_profile(t0_s, peer_plans, tracks).T.ravel(),
                 self._constants(len(peer_plans), holdability(tracks, wind_ne, (lim or cfg.limits).speed_min_m_s), lim)]
        if cfg.n_targets > 1:
            parts.append(np.ones(cfg.n_targets) if pull is None else np.asarray(pull, dtype=float))
        par = np.concatenate(parts)
        lbw, ubw = (self._lbw.copy(), self._ubw.copy()) if lim is None else self.variable_bounds(lim)
        w0 = np.clip(np.concatenate([xs[1:].ravel(), us.ravel()]), lbw, ubw)
        lam = self._last_lam if warm is not None else None
        lbg, ubg = (None, None) if lim is None else self.row_bounds(lim)
        return NlpInstance(w0, par, lbw, ubw, lam, turns, x0, lbg, ubg)

    def solve(
        self,
        x0: np.ndarray,
        t0_s: float,
        tracks: Sequence[TargetTrack],
        wind_ne: np.ndarray,
        peer_plans: Sequence[Plan] = (),
        warm: Plan | None = None,
        pull: Sequence[float] | None = None,
        limits: Limits | None = None,
    ) -> PlanResult:
        """Plan from state x0 at mission time t0_s; `warm=None` is a cold start; `pull` the
        distance pull per target (several targets; default: all alike); `limits` the
        envelope of this solve (default: the built one)."""
        x0 = np.asarray(x0, dtype=float)
        t_nodes = t0_s + np.arange(self.cfg.n_nodes) * self.cfg.seg_s
        wind_ne = np.asarray(wind_ne, dtype=float)
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(wind_ne))):
            return self._failed("non-finite initial state or wind", 0.0, np.nan_to_num(x0), t_nodes,
                                np.nan_to_num(wind_ne))
        inst = self.instance(x0, t0_s, tracks, wind_ne, peer_plans, warm, pull, limits)
        lbg, ubg = (self.lbg, self.ubg) if inst.lbg is None else (inst.lbg, inst.ubg)
        args: dict[str, Any] = dict(x0=inst.w0, p=inst.par, lbx=inst.lbw, ubx=inst.ubw, lbg=lbg, ubg=ubg)
        if inst.lam is not None:
            args.update(lam_x0=inst.lam[0], lam_g0=inst.lam[1])
        out = self.solvers.solve(inst.lam is not None, **args)
        if out.sol is None:
            return self._failed(out.status, out.solve_time_s, inst.x0, t_nodes, wind_ne)
        sol = out.sol
        w_opt = np.asarray(sol["x"]).ravel()
        if not np.all(np.isfinite(w_opt)):
            return self._failed("non-finite solution", out.solve_time_s, inst.x0, t_nodes, wind_ne)
        max_defect = float(np.max(np.abs(np.asarray(self._defect_fn(w_opt, inst.par)))))
        states, controls = unpack(w_opt, self.cfg.n_segments, inst.x0, inst.turns)
        plan = self._plan(t_nodes, states, controls, wind_ne)
        if out.success:
            self._last_lam = (np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
        return PlanResult(out.success, out.status, float(sol["f"]), out.iterations, out.solve_time_s, plan, max_defect)

    def _plan(self, t_nodes: np.ndarray, xs: np.ndarray, us: np.ndarray, wind_ne: np.ndarray) -> Plan:
        c = self.cfg
        return Plan(t_nodes, xs, us, (float(wind_ne[0]), float(wind_ne[1])), c.alt_m, c.camera, gimbal=c.gimbal)

    def _failed(self, status: str, elapsed: float, x0: np.ndarray, t_nodes: np.ndarray,
                wind_ne: np.ndarray) -> PlanResult:
        xs, us = self.cold_guess(x0, wind_ne)
        plan = self._plan(t_nodes, xs, us, wind_ne)
        return PlanResult(False, status, math.inf, 0, elapsed, plan, math.inf)
