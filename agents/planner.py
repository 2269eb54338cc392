"""One aircraft's receding-horizon DCNLP: built once, solved every replan.

Problem (SPEC §4), transcription (`agents.collocation`) and solver (CasADi + IPOPT) are
kept apart: the NLP is assembled once from the pure model functions; each solve only
changes the bounds that pin x0, the parameter vector (target tracks, wind, the peers'
view profiles) and the warm start. Peers occupy a fixed number of slots, so a change of
team size never rebuilds the NLP. A solve never raises on non-convergence: it returns a
`PlanResult` and the caller decides the fallback.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca
import numpy as np

from agents.codegen import compiled_solver
from agents.collocation import hermite_eval, midpoint_control, midpoint_slope, midpoint_state, simpson_weights
from agents.plan import Plan, TargetTrack
from cloverleaf.models import (
    ACC,
    BANK,
    NU,
    NX,
    PSI,
    V,
    Camera,
    Limits,
    Surrogate,
    aircraft_rhs,
    smooth_min,
    target_in_view_surrogate_parts,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class Weights:
    """Objective weights (SPEC §4); each term is normalised so 1.0 means 'at the limit'.

    L = accel (a/a_max)^2 + bank (phi/phi_max)^2 + distance (d/distance_scale_m)^2
        + view * sum_targets J_tiv,team + overlap * sum_targets I(J_own) I(J_peers)

    with I the smooth in-view indicator of `in_view_indicator` and J_peers the peers'
    soft minimum (the same that enters J_tiv,team).

    The overlap term is the paper's "simultaneous coverage is not advantageous" made an
    incentive: with three or more aircraft the team minimum alone leaves an agent
    indifferent to watching what a peer already watches.
    """

    accel: float = 0.01
    bank: float = 0.01
    distance: float = 0.2
    distance_scale_m: float = 500.0
    view: float = 1.0
    overlap: float = 0.5


@dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    horizon_s: float = 20.0
    n_segments: int = 10
    alt_m: float = 91.44
    limits: Limits = field(default_factory=Limits)
    camera: Camera = field(default_factory=Camera)
    weights: Weights = field(default_factory=Weights)
    surrogate: Surrogate = field(default_factory=Surrogate)
    n_targets: int = 1
    n_peer_slots: int = 3
    max_iter: int = 100
    max_wall_s: float = 1.0
    # Speed limits at the segment midpoints too (see `midpoint_speed_limits`). Off by
    # default: it makes every plan flyable at stall but costs ~30 % solve time (measured
    # on cases 2 and 4), and only a slow target keeps the aircraft at stall.
    midpoint_speed_limits: bool = False
    # Quadrature steps per segment for the objective (even; 2 = Simpson on nodes and
    # midpoints). The peers' view profiles are exchanged on the same grid.
    samples_per_segment: int = 2
    compiled: bool = True  # C code of the NLP compiled once and cached (agents.codegen)

    @property
    def seg_s(self) -> float:
        return self.horizon_s / self.n_segments

    @property
    def n_nodes(self) -> int:
        return self.n_segments + 1

    @property
    def n_grid(self) -> int:
        """Points of the quadrature grid that the peers' views are given on."""
        return self.samples_per_segment * self.n_segments + 1

    def grid_offsets_s(self) -> np.ndarray:
        return np.linspace(0.0, self.horizon_s, self.n_grid)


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


@dataclass(frozen=True)
class Transcription:
    """One aircraft's Hermite–Simpson defects, its collocation midpoints, and its states
    and controls on the quadrature grid (`samples` equal steps per segment)."""

    defects: list
    midpoints: list
    grid_x: list
    grid_u: list


def transcribe(X: ca.SX, U: ca.SX, wind: ca.SX, seg: ca.SX, samples: int = 2) -> Transcription:
    """Transcription of node states X (4, n+1) and controls U (2, n+1)."""
    n = X.shape[1] - 1
    rhs = lambda x, u: aircraft_rhs(x, u, wind)  # noqa: E731
    F = [rhs(X[:, i], U[:, i]) for i in range(n + 1)]
    defects, mids, grid_x, grid_u = [], [], [], []
    for i in range(n):
        x_c = midpoint_state(X[:, i], X[:, i + 1], F[i], F[i + 1], seg)
        u_c = midpoint_control(U[:, i], U[:, i + 1])
        defects.append(rhs(x_c, u_c) - midpoint_slope(X[:, i], X[:, i + 1], F[i], F[i + 1], seg))
        mids.append(x_c)
        for k in range(samples):
            tau = k / samples
            if k == 0:
                grid_x.append(X[:, i])
            elif 2 * k == samples:
                grid_x.append(x_c)  # the cubic at tau = 1/2 is the collocation midpoint
            else:
                grid_x.append(hermite_eval(X[:, i], X[:, i + 1], F[i], F[i + 1], seg, tau))
            grid_u.append(u_c if 2 * k == samples else (1 - tau) * U[:, i] + tau * U[:, i + 1])
    grid_x.append(X[:, n])
    grid_u.append(U[:, n])
    return Transcription(defects, mids, grid_x, grid_u)


def in_view_indicator(j: ca.SX) -> ca.SX:
    """Smooth 'in view' from a smooth J_tiv in [0, 1]: 0 outside the image (J = 1), ~1 near
    its centre (0.76 at J = 0.8).

    The parabolic J itself is almost 1 near the image edge, where the target still counts.
    An indicator that stays well above 0 outside the image (the logistic used before read
    0.5 there) also charges an aircraft for seeing the target alone, so the overlap weight
    trades coverage away.
    """
    return ca.tanh(5.0 * (1.0 - j))


def midpoint_speed_limits(midpoints: list, lim: Limits) -> tuple[list, np.ndarray, np.ndarray]:
    """Constraint rows keeping the speed inside its limits at every segment midpoint.

    The node bounds alone let a linear acceleration take the cubic speed below stall
    between two nodes (decelerate early, accelerate late): a plan the aircraft cannot fly,
    which the simulator and the bridge then clip.
    """
    n = len(midpoints)
    rows = [x_c[V] for x_c in midpoints]
    return rows, np.full(n, lim.speed_min_m_s), np.full(n, lim.speed_max_m_s)


def ipopt_options(max_iter: int, max_wall_s: float) -> dict:
    return {
        "print_time": False,
        "calc_lam_p": False,  # parametric sensitivities: unused, and ~0.3 ms a solve
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": max_iter,
        "ipopt.max_wall_time": max_wall_s,
        "ipopt.tol": 1e-5,
        "ipopt.acceptable_tol": 1e-3,
        "ipopt.acceptable_iter": 3,
        "ipopt.mu_strategy": "adaptive",
    }


def state_bounds(lim: Limits, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    lb = np.tile([-np.inf, -np.inf, lim.speed_min_m_s, -np.inf], (n_nodes, 1)).ravel()
    ub = np.tile([np.inf, np.inf, lim.speed_max_m_s, np.inf], (n_nodes, 1)).ravel()
    return lb, ub


def control_bounds(lim: Limits, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    ub = np.tile([lim.accel_max_m_s2, lim.bank_max_rad], (n_nodes, 1)).ravel()
    return -ub, ub


class Planner:
    """Hermite–Simpson NLP for one aircraft; `solve` is the only per-cycle call."""

    def __init__(self, cfg: PlannerConfig) -> None:
        self.cfg = cfg
        self._build()
        self._last_lam: tuple[np.ndarray, np.ndarray] | None = None

    # -- construction ---------------------------------------------------------------
    def _constants(self, n_peers: int | None = None) -> np.ndarray:
        """Per-vehicle numbers that enter the NLP as parameters, so that one compiled
        NLP serves every vehicle with the same grid and slot count."""
        c, w, lim, cam, sur = self.cfg, self.cfg.weights, self.cfg.limits, self.cfg.camera, self.cfg.surrogate
        return np.array([
            c.seg_s, c.alt_m, lim.accel_max_m_s2, lim.bank_max_rad,
            # the overlap incentive only with two or more peers flying: with one, the team
            # minimum already staggers the passes (paper case 4)
            w.accel, w.bank, w.distance, w.distance_scale_m, w.view,
            w.overlap if (c.n_peer_slots if n_peers is None else n_peers) > 1 else 0.0,
            cam.width_px, cam.height_px, cam.focal_px,
            sur.max_sharpness, sur.clip_sharpness, sur.team_sharpness, sur.depth_eps_m2, sur.guide,
        ], dtype=float)

    def _build(self) -> None:
        cfg = self.cfg
        n = cfg.n_segments
        # x0 is a parameter, not a variable pinned by bounds: IPOPT then never sees it
        x0 = ca.SX.sym("x0", NX)
        X_free = ca.SX.sym("X", NX, n)
        X = ca.horzcat(x0, X_free)
        U = ca.SX.sym("U", NU, cfg.n_nodes)
        tracks = ca.SX.sym("tracks", 4, cfg.n_targets)  # (N, E, vN, vE) at plan start
        wind = ca.SX.sym("wind", 2)
        # The peers enter as ONE number per grid point and target: the soft minimum of their
        # views (softmin is associative, so softmin(own, p1..pK) = softmin(own, softmin(p1..pK))).
        # The NLP is then the same whatever the team size: per-agent work stays flat.
        peers = ca.SX.sym("peers", cfg.n_grid, cfg.n_targets)
        k = ca.SX.sym("k", len(self._constants()))
        seg, alt, a_max, bank_max = k[0], k[1], k[2], k[3]
        w = Weights(accel=k[4], bank=k[5], distance=k[6], distance_scale_m=k[7], view=k[8], overlap=k[9])
        cam = Camera(width_px=k[10], height_px=k[11], focal_px=k[12])
        sur = Surrogate(max_sharpness=k[13], clip_sharpness=k[14], team_sharpness=k[15], depth_eps_m2=k[16], guide=k[17])

        m = cfg.samples_per_segment
        tr = transcribe(X, U, wind, seg, m)
        defects = tr.defects

        quad = simpson_weights(n, 1.0, m)
        cost = 0
        for g, (x, u) in enumerate(zip(tr.grid_x, tr.grid_u)):
            offset_s = g * seg / m
            stage = w.accel * (u[ACC] / a_max) ** 2 + w.bank * (u[BANK] / bank_max) ** 2
            for j in range(cfg.n_targets):
                tgt = tracks[0:2, j] + tracks[2:4, j] * offset_s
                d2 = (x[0] - tgt[0]) ** 2 + (x[1] - tgt[1]) ** 2
                stage += w.distance * d2 / w.distance_scale_m**2
                clipped, off_axis = target_in_view_surrogate_parts(x, u[BANK], alt, tgt, cam, sur)
                own = clipped + sur.guide * off_axis
                team_peers = peers[g, j]
                stage += w.view * smooth_min([own, team_peers], sur.team_sharpness)
                # Zero weight with fewer than two peers: the team minimum already staggers.
                # The peers' soft minimum reads ln(slots)/k below 1 when nobody sees the
                # target (0.12 of the indicator for two slots): a small charge for watching
                # alone that, measured over eight three-UAV starts, lowered the overlap
                # further than the hard minimum did (benchmarks/overlap.py).
                stage += w.overlap * in_view_indicator(clipped) * in_view_indicator(team_peers)
            cost += quad[g] * seg * stage

        dec = ca.veccat(X_free, U)
        par = ca.veccat(x0, tracks, wind, peers, k)
        rows, self.lbg, self.ubg = list(defects), np.zeros(NX * n), np.zeros(NX * n)
        if cfg.midpoint_speed_limits:
            mid, lo, hi = midpoint_speed_limits(tr.midpoints, cfg.limits)
            rows += mid
            self.lbg, self.ubg = np.concatenate([self.lbg, lo]), np.concatenate([self.ubg, hi])
        nlp = {"x": dec, "p": par, "f": cost, "g": ca.veccat(*rows)}
        opts = ipopt_options(cfg.max_iter, cfg.max_wall_s)
        # A warm start is close to the answer: reuse the previous multipliers too, which
        # roughly halves the iterations of a replan and keeps it near the last plan.
        warm_opts = {**opts, "ipopt.warm_start_init_point": "yes"}
        # A cold start is rare (first plan, or after losing the last one) and far from
        # the answer: it may take more iterations than a replan.
        cold_opts = {**opts, "ipopt.max_iter": max(cfg.max_iter, 500)}
        cold = ca.nlpsol("dcnlp", "ipopt", nlp, cold_opts)
        warm = ca.nlpsol("dcnlp", "ipopt", nlp, warm_opts)
        if cfg.compiled:
            cold, warm = compiled_solver(cold, cold_opts), compiled_solver(warm, warm_opts)
        self._cold_solver, self._warm_solver = cold, warm
        self._defect_fn = ca.Function("defects", [dec, par], [ca.veccat(*defects)])
        # objective and constraints without derivatives, for derivative-free baselines
        self.objective_fn = ca.Function("f", [dec, par], [cost])
        self.constraints_fn = ca.Function("g", [dec, par], [ca.veccat(*rows)])  # within [lbg, ubg]

        # veccat stacks column by column: nodes 1..n's states, then every node's control.
        (lb_x, ub_x), (lb_u, ub_u) = state_bounds(cfg.limits, n), control_bounds(cfg.limits, cfg.n_nodes)
        self._lbw = np.concatenate([lb_x, lb_u])
        self._ubw = np.concatenate([ub_x, ub_u])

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
            slots = [plan.view_profile(t, track, cfg.surrogate) for plan in peer_plans]
            slots += [np.ones(cfg.n_grid)] * (cfg.n_peer_slots - len(peer_plans))
            out[:, j] = smooth_min(slots, cfg.surrogate.team_sharpness)
        return out

    def cold_guess(self, x0: np.ndarray, wind_ne: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """No information about the answer: straight, level, constant speed from x0."""
        tau = np.arange(self.cfg.n_nodes) * self.cfg.seg_s
        xs = np.tile(x0, (self.cfg.n_nodes, 1))
        xs[:, 0] += (x0[V] * math.cos(x0[PSI]) + wind_ne[0]) * tau
        xs[:, 1] += (x0[V] * math.sin(x0[PSI]) + wind_ne[1]) * tau
        return xs, np.zeros((self.cfg.n_nodes, NU))

    def instance(
        self,
        x0: np.ndarray,
        t0_s: float,
        tracks: Sequence[TargetTrack],
        wind_ne: np.ndarray,
        peer_plans: Sequence[Plan] = (),
        warm: Plan | None = None,
    ) -> NlpInstance:
        """The numbers of one solve: guess, parameters, bounds (also used by benchmarks)."""
        cfg = self.cfg
        if len(tracks) != cfg.n_targets:
            raise ValueError(f"planner built for {cfg.n_targets} targets, got {len(tracks)}")
        x0 = np.asarray(x0, dtype=float).copy()
        wind_ne = np.asarray(wind_ne, dtype=float)
        # Heading is unbounded in the NLP; keep it near zero so long runs stay well scaled.
        turns = round(x0[PSI] / (2 * math.pi))
        x0[PSI] -= turns * 2 * math.pi
        t_nodes = t0_s + np.arange(cfg.n_nodes) * cfg.seg_s
        if warm is None:
            xs, us = self.cold_guess(x0, wind_ne)
        else:
            xs, us = warm.guess_for(t_nodes)
            # the same unwrapping as x0, so the guess starts within a turn of it
            xs[:, PSI] -= 2 * math.pi * np.round((xs[0, PSI] - x0[PSI]) / (2 * math.pi))
        xs[0] = x0
        track_par = np.array([[*tr.position_at(t0_s), *tr.vel_ne_m_s] for tr in tracks], dtype=float)
        par = np.concatenate(
            [x0, track_par.ravel(), wind_ne, self.peer_profile(t0_s, peer_plans, tracks).T.ravel(),
             self._constants(len(peer_plans))]
        )
        lbw, ubw = self._lbw.copy(), self._ubw.copy()
        w0 = np.clip(np.concatenate([xs[1:].ravel(), us.ravel()]), lbw, ubw)
        lam = self._last_lam if warm is not None else None
        return NlpInstance(w0, par, lbw, ubw, lam, turns, x0)

    def solve(
        self,
        x0: np.ndarray,
        t0_s: float,
        tracks: Sequence[TargetTrack],
        wind_ne: np.ndarray,
        peer_plans: Sequence[Plan] = (),
        warm: Plan | None = None,
    ) -> PlanResult:
        """Plan from state x0 at mission time t0_s; `warm=None` is a cold start."""
        x0 = np.asarray(x0, dtype=float)
        t_nodes = t0_s + np.arange(self.cfg.n_nodes) * self.cfg.seg_s
        wind_ne = np.asarray(wind_ne, dtype=float)
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(wind_ne))):
            return self._failed("non-finite initial state or wind", 0.0, np.nan_to_num(x0), t_nodes, np.nan_to_num(wind_ne))
        inst = self.instance(x0, t0_s, tracks, wind_ne, peer_plans, warm)
        cfg, turns, par, lam = self.cfg, inst.turns, inst.par, inst.lam
        x0 = inst.x0
        args = dict(x0=inst.w0, p=par, lbx=inst.lbw, ubx=inst.ubw, lbg=self.lbg, ubg=self.ubg)
        if lam is not None:
            args.update(lam_x0=lam[0], lam_g0=lam[1])

        solver = self._cold_solver if lam is None else self._warm_solver
        start = time.perf_counter()
        try:
            sol = solver(**args)
            stats = solver.stats()
            status = str(stats.get("return_status", "unknown"))
            iters = int(stats.get("iter_count", -1))
            success = bool(stats.get("success", False))
        except RuntimeError as exc:  # CasADi raises on evaluation errors (NaN in callbacks)
            return self._failed(f"solver error: {exc}", time.perf_counter() - start, x0, t_nodes, wind_ne)
        elapsed = time.perf_counter() - start

        w_opt = np.asarray(sol["x"]).ravel()
        if not np.all(np.isfinite(w_opt)):
            return self._failed("non-finite solution", elapsed, x0, t_nodes, wind_ne)
        max_defect = float(np.max(np.abs(np.asarray(self._defect_fn(w_opt, par)))))
        n_x = NX * cfg.n_segments
        states = np.vstack([x0, w_opt[:n_x].reshape(cfg.n_segments, NX)])
        controls = w_opt[n_x:].reshape(cfg.n_nodes, NU)
        states[:, PSI] += turns * 2 * math.pi
        plan = Plan(t_nodes, states, controls, (float(wind_ne[0]), float(wind_ne[1])), cfg.alt_m, cfg.camera)
        if success:
            self._last_lam = (np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
        return PlanResult(success, status, float(sol["f"]), iters, elapsed, plan, max_defect)

    def _failed(self, status: str, elapsed: float, x0: np.ndarray, t_nodes: np.ndarray, wind_ne: np.ndarray) -> PlanResult:
        xs, us = self.cold_guess(x0, wind_ne)
        plan = Plan(t_nodes, xs, us, (float(wind_ne[0]), float(wind_ne[1])), self.cfg.alt_m, self.cfg.camera)
        return PlanResult(False, status, math.inf, 0, elapsed, plan, math.inf)
