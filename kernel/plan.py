"""A planned trajectory: node states and controls on a uniform time grid.

This is what an agent flies and what it shares with its peers: with the node times,
altitude and camera, anyone can rebuild the Hermite–Simpson trajectory and the
sender's view of a target at any time inside the horizon.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from cloverleaf.kernel.collocation import hermite_eval
from cloverleaf.kernel.gimbal import Gimbal, aim_choice
from cloverleaf.kernel.gimbal_surrogate import gimbal_view_surrogate
from cloverleaf.kernel.models import (
    BANK,
    GRAVITY_M_S2,
    NU,
    NX,
    PSI,
    Camera,
    Surrogate,
    aircraft_rhs,
    target_in_view_surrogate,
)


@dataclass(frozen=True)
class TargetTrack:
    """A target's last fix: position and velocity (NED, m and m/s) at mission time t_s."""

    pos_ne_m: tuple[float, float]
    vel_ne_m_s: tuple[float, float]
    t_s: float

    def position_at(self, t_s: np.ndarray | float) -> np.ndarray:
        dt = np.asarray(t_s, dtype=float) - self.t_s
        return np.stack([self.pos_ne_m[0] + self.vel_ne_m_s[0] * dt, self.pos_ne_m[1] + self.vel_ne_m_s[1] * dt])


@dataclass(frozen=True)
class VehicleState:
    """One vehicle's planning state at mission time t_s: x = (north_m, east_m, airspeed_m_s,
    heading_rad), its bank, and the wind (NED, m/s) the planner should assume."""

    t_s: float
    x: np.ndarray
    bank_rad: float
    wind_ne_m_s: tuple[float, float]

    def at(self, t_s: float) -> VehicleState:
        """This state carried to `t_s` (a fraction of a second away: telemetry stamped at
        another instant) at constant airspeed and bank, in the wind."""
        dt = t_s - self.t_s
        if dt == 0.0:
            return self
        v, psi = float(self.x[2]), float(self.x[PSI])
        rate = GRAVITY_M_S2 * math.tan(self.bank_rad) / v
        mid = psi + 0.5 * rate * dt  # the midpoint heading: second order in dt
        x = np.array([self.x[0] + (v * math.cos(mid) + self.wind_ne_m_s[0]) * dt,
                      self.x[1] + (v * math.sin(mid) + self.wind_ne_m_s[1]) * dt, v, psi + rate * dt])
        return VehicleState(t_s, x, self.bank_rad, self.wind_ne_m_s)


@dataclass(frozen=True)
class Plan:
    """Node states (n+1, 4) and controls (n+1, 2) at absolute mission times t_s (n+1,)."""

    t_s: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    wind_ne_m_s: tuple[float, float]
    alt_m: float
    camera: Camera = field(default_factory=Camera)
    gimbal: Gimbal | None = None  # the camera is pointed (kernel.gimbal); None: fixed to the body
    # the target estimate the gimbal points at, (N, E, vN, vE) at the plan's start (None: none chosen)
    aim: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        n = len(self.t_s)
        if self.states.shape != (n, NX) or self.controls.shape != (n, NU):
            raise ValueError(
                f"plan shapes disagree: t {self.t_s.shape}, x {self.states.shape}, u {self.controls.shape}")

    @property
    def start_s(self) -> float:
        return float(self.t_s[0])

    @property
    def end_s(self) -> float:
        return float(self.t_s[-1])

    def _slopes(self) -> np.ndarray:
        slopes: np.ndarray = aircraft_rhs(self.states.T, self.controls.T, np.asarray(self.wind_ne_m_s)).T
        return slopes

    def sample(self, t_s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """States (4, m) and controls (2, m) at times inside the plan (clamped at its ends)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        seg_s = float(self.t_s[1] - self.t_s[0])
        rel = np.clip((t - self.t_s[0]) / seg_s, 0.0, len(self.t_s) - 1.0)
        k = np.minimum(np.floor(rel).astype(int), len(self.t_s) - 2)
        tau = rel - k
        f = self._slopes()
        x = hermite_eval(self.states[k].T, self.states[k + 1].T, f[k].T, f[k + 1].T, seg_s, tau)
        u = (1.0 - tau) * self.controls[k].T + tau * self.controls[k + 1].T
        return x, u

    def control_at(self, t_s: float) -> np.ndarray:
        return self.sample(t_s)[1][:, 0]

    def view_profile(self, t_s: np.ndarray, track: TargetTrack, sur: Surrogate) -> np.ndarray:
        """Smooth J_tiv of this plan's aircraft on `track` at times t_s; 1 outside the plan."""
        t = np.asarray(t_s, dtype=float)
        x, u = self.sample(t)
        if self.gimbal is not None:
            j = gimbal_view_surrogate(x, self.alt_m, track.position_at(t), self.camera, self.gimbal, sur)
        else:
            j = target_in_view_surrogate(x, u[BANK], self.alt_m, track.position_at(t), self.camera, sur)
        inside = (t >= self.start_s - 1e-9) & (t <= self.end_s + 1e-9)
        return np.where(inside, j, 1.0)

    def watches(self, j: int, tracks: Sequence[TargetTrack]) -> bool:
        """Whether this plan's camera can be on target j: a gimbal with an aim points at one
        target, the track nearest its aim at the plan's start; a fixed camera sees any."""
        if self.gimbal is None or self.aim is None or len(tracks) < 2:
            return True
        d = [math.hypot(t.position_at(self.start_s)[0] - self.aim[0], t.position_at(self.start_s)[1] - self.aim[1])
             for t in tracks]
        return j == int(np.argmin(d))

    def aim_at(self, t_s: float) -> np.ndarray | None:
        """Where the gimbal's aim is predicted to be at t_s (constant velocity), None if no aim."""
        if self.aim is None:
            return None
        dt = t_s - self.start_s
        return np.array([self.aim[0] + self.aim[2] * dt, self.aim[1] + self.aim[3] * dt])

    def aimed(self, x0_ne: Any, t0_s: float, tracks: Sequence[TargetTrack],
              pull: Sequence[float] | None = None) -> Plan:
        """This plan with its gimbal's aim: the track the aircraft at `x0_ne` watches at t0_s
        (`kernel.gimbal.aim_choice`), carried to the plan's start. A fixed camera: unchanged."""
        if self.gimbal is None or not tracks:
            return self
        tr = tracks[aim_choice(x0_ne, [t.position_at(t0_s) for t in tracks], pull)]
        n, e = tr.position_at(self.start_s)
        return replace(self, aim=(float(n), float(e), float(tr.vel_ne_m_s[0]), float(tr.vel_ne_m_s[1])))

    def guess_for(self, t_nodes_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Warm start on a new grid: this plan where it reaches, held straight beyond it."""
        x, u = self.sample(np.minimum(t_nodes_s, self.end_s))
        beyond = t_nodes_s > self.end_s
        if beyond.any():
            x_end = x[:, -1]
            dt = t_nodes_s[beyond] - self.end_s
            wind = np.asarray(self.wind_ne_m_s)
            x[0, beyond] = x_end[0] + (x_end[2] * np.cos(x_end[PSI]) + wind[0]) * dt
            x[1, beyond] = x_end[1] + (x_end[2] * np.sin(x_end[PSI]) + wind[1]) * dt
            u[:, beyond] = 0.0
        return x.T, u.T
