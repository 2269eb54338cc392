"""Target estimation: a constant-velocity Kalman filter over noisy, late, irregular fixes.

The paper's target model is constant velocity; the filter estimates (north, east,
v_north, v_east) from position fixes (and velocity, when a source measures it) with
white-acceleration process noise, and predicts the track the planner uses. A fix with
zero uncertainty is the truth (the simulator's perfect fixes): the estimate becomes it
exactly, so runs fed perfect fixes plan on exactly what they were told. A fix older
than the estimate is late: counted and not applied (the estimate has moved past it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cloverleaf.kernel.plan import TargetTrack

UNKNOWN_VELOCITY = -1.0  # a fix's velocity sigma when the source measures no velocity


MAX_ABS = 1e9  # metres, m/s or seconds: beyond any mission; squared it still fits a float


@dataclass(frozen=True, kw_only=True)
class Fix:
    t_s: float
    pos_ne_m: tuple[float, float]
    vel_ne_m_s: tuple[float, float] = (0.0, 0.0)
    sigma_m: float = 0.0
    vel_sigma_m_s: float = 0.0  # UNKNOWN_VELOCITY: not measured


@dataclass(frozen=True, kw_only=True)
class FilterSettings:
    accel_sigma_m_s2: float = 0.5  # how hard the target manoeuvres (white acceleration)
    initial_speed_sigma_m_s: float = 10.0  # before any velocity is known
    lost_after_s: float = 10.0  # no fix for longer than this: the target is lost
    # a velocity estimate within this many sigmas of zero is taken as zero (the target
    # stands still): otherwise a standing target's velocity noise, carried through the
    # 20 s horizon, moves the predicted target by metres. 0: never.
    stationary_gate_sigma: float = 2.0
    # detections (sigma > 0) whose innovation lies beyond this many sigmas are dropped, not
    # fused (a false alarm, a wild geolocation); 0: no gate (fixes as before)
    gate_sigma: float = 0.0
    # ... unless no fix was fused for this long: then the estimate is stale (the target may
    # have turned out of view) and a fix inside the cue's reachable region restarts it
    restart_after_s: float = 5.0


class TargetFilter:
    def __init__(self, settings: FilterSettings | None = None) -> None:
        self.settings = settings or FilterSettings()
        self.x: np.ndarray | None = None  # (n, e, vn, ve)
        self.P = np.zeros((4, 4))
        self.t_s = 0.0
        self.last_fix_s: float | None = None
        self.fixes = 0
        self.late = 0
        self.invalid = 0  # not numbers a fix can hold
        self.gated = 0  # outside the gate or the cue's reachable region
        self.cue: tuple[float, float, float, float, float] | None = None  # (n, e, radius, speed bound, t)

    def start_from(self, n_m: float, e_m: float, radius_m: float, vel_bound_m_s: float, t_s: float) -> None:
        """Start from a cue: the target is somewhere within radius_m of (n, e), at most
        vel_bound_m_s fast (0: unknown). Uniform over a disc of radius r is r/2 per axis,
        so the estimate's 2-sigma circle is the cue's."""
        v_sigma = vel_bound_m_s / 2.0 if vel_bound_m_s > 0 else self.settings.initial_speed_sigma_m_s
        self.x = np.array([n_m, e_m, 0.0, 0.0])
        self.P = np.diag([(radius_m / 2.0) ** 2] * 2 + [v_sigma ** 2] * 2)
        self.t_s = t_s
        self.cue = (n_m, e_m, radius_m, vel_bound_m_s, t_s)

    def reachable(self, pos: np.ndarray, t_s: float) -> bool:
        """Inside the region the cued target can have reached by t_s (no cue: anywhere)."""
        if self.cue is None:
            return True
        n, e, r, vmax, t0 = self.cue
        reach = r + (vmax if vmax > 0 else 3.0 * self.settings.initial_speed_sigma_m_s) * max(t_s - t0, 0.0)
        return math.hypot(pos[0] - n, pos[1] - e) <= reach

    def _predict(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        assert self.x is not None
        dt = t_s - self.t_s
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        q = self.settings.accel_sigma_m_s2 ** 2
        g = np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]]) * q
        Q = np.zeros((4, 4))
        Q[np.ix_([0, 2], [0, 2])] = g
        Q[np.ix_([1, 3], [1, 3])] = g
        return F @ self.x, F @ self.P @ F.T + Q

    def update(self, fix: Fix) -> bool:
        """Apply a fix; False if it was late (older than the estimate) and not applied."""
        if self.x is not None and fix.t_s < self.t_s:
            self.late += 1
            return False
        pos, vel = np.asarray(fix.pos_ne_m, float), np.asarray(fix.vel_ne_m_s, float)
        sizes = [*pos, *vel, fix.sigma_m, fix.vel_sigma_m_s, fix.t_s]
        if not all(math.isfinite(v) and abs(v) < MAX_ABS for v in sizes):
            self.invalid += 1
            return False  # numbers no fix can hold (the door refuses them first; this keeps the maths finite)
        has_vel = fix.vel_sigma_m_s >= 0.0
        if fix.sigma_m > 0.0 and not self.reachable(pos, fix.t_s):
            self.gated += 1
            return False
        if fix.sigma_m > 0.0 and self.settings.gate_sigma > 0 and self.x is not None:
            gate = self._gate(fix, pos)
            if gate == "drop":
                self.gated += 1
                return False
            if gate == "restart":
                self.x = None
        if fix.sigma_m <= 0.0 and (fix.vel_sigma_m_s == 0.0 or (not has_vel and self.x is None)):
            self.x = np.concatenate([pos, vel if has_vel else np.zeros(2)])  # the truth
            self.P = np.zeros((4, 4))
        elif self.x is None:
            v_var = fix.vel_sigma_m_s ** 2 if has_vel else self.settings.initial_speed_sigma_m_s ** 2
            self.x = np.concatenate([pos, vel if has_vel else np.zeros(2)])
            self.P = np.diag([fix.sigma_m ** 2] * 2 + [v_var] * 2)
        else:
            x, P = self._predict(fix.t_s)
            rows = [0, 1, 2, 3] if has_vel else [0, 1]
            H = np.eye(4)[rows]
            z = np.concatenate([pos, vel])[rows]
            R = np.diag(([max(fix.sigma_m, 1e-3) ** 2] * 2 + [max(fix.vel_sigma_m_s, 1e-3) ** 2] * 2)[:len(rows)])
            S = H @ P @ H.T + R
            K = P @ H.T @ np.linalg.inv(S)
            self.x = x + K @ (z - H @ x)
            self.P = (np.eye(4) - K @ H) @ P
        self.t_s = fix.t_s
        self.last_fix_s = fix.t_s
        self.fixes += 1
        return True

    def _gate(self, fix: Fix, pos: np.ndarray) -> str:
        """"fuse", "drop" (beyond the gate) or "restart" (beyond it, but the estimate is stale)."""
        x, P = self._predict(fix.t_s)
        nu = pos - x[:2]
        S = P[:2, :2] + np.eye(2) * fix.sigma_m ** 2
        if float(nu @ np.linalg.solve(S, nu)) <= self.settings.gate_sigma ** 2:
            return "fuse"
        stale = self.last_fix_s is None or fix.t_s - self.last_fix_s > self.settings.restart_after_s
        return "restart" if stale else "drop"

    def position_cov(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The estimate's position and its 2x2 covariance predicted to t_s (no stationary gate)."""
        assert self.x is not None
        if t_s <= self.t_s:
            return self.x[:2].copy(), self.P[:2, :2].copy()
        x, P = self._predict(t_s)
        return x[:2], P[:2, :2]

    def ready(self) -> bool:
        return self.x is not None

    def lost(self, t_s: float) -> bool:
        return self.last_fix_s is not None and t_s - self.last_fix_s > self.settings.lost_after_s

    def track(self, t_s: float | None = None, hold_when_lost: bool = True) -> TargetTrack:
        """The estimate as the planner's constant-velocity track. Once the target is lost
        (no fix for `lost_after_s`) the track holds still where the estimate was when it
        was lost: the team circles the last estimate instead of chasing a guess (unless
        not `hold_when_lost`: a team that searches when the estimate is too wide keeps the
        prediction until then)."""
        if self.x is None:
            raise ValueError("no fix yet")
        lost_at = None if self.last_fix_s is None else self.last_fix_s + self.settings.lost_after_s
        if hold_when_lost and t_s is not None and lost_at is not None and t_s > lost_at:
            x = self.x[:2] + self.x[2:] * (lost_at - self.t_s)
            return TargetTrack((float(x[0]), float(x[1])), (0.0, 0.0), t_s)
        if self.P.any() and self.standing():
            return TargetTrack((float(self.x[0]), float(self.x[1])), (0.0, 0.0), self.t_s if t_s is None else t_s)
        if t_s is None or t_s <= self.t_s or not self.P.any():  # a perfect fix is already a CV track
            x = self.x
            at = self.t_s
        else:
            x, _ = self._predict(t_s)
            at = t_s
        return TargetTrack((float(x[0]), float(x[1])), (float(x[2]), float(x[3])), at)

    def standing(self) -> bool:
        """Is the estimated velocity indistinguishable from zero (the stationary gate)?"""
        k = self.settings.stationary_gate_sigma
        if k <= 0 or self.x is None:
            return False
        var = max(float(self.P[2, 2] + self.P[3, 3]) / 2.0, 1e-12)
        return float(self.x[2] ** 2 + self.x[3] ** 2) < k * k * var

    def position_sigma_m(self) -> float:
        return float(np.sqrt(max(self.P[0, 0], self.P[1, 1])))
