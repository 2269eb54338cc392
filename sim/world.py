"""Simulator truth: vehicles, targets and wind, integrated with RK4 on the shared model.

The world owns the true state. It applies whatever control each vehicle is given, but
only inside that vehicle's limits: a command beyond a limit is clipped and counted, and
airspeed is held inside its band, as a real airframe (or its autopilot) would.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from kernel.models import ACC, BANK, V, rk4_step
from kernel.plan import TargetTrack
from kernel.scenario import Scenario, VehicleSpec

ControlFn = Callable[[float], np.ndarray]

_TOL = 1e-6


@dataclass
class VehicleTruth:
    spec: VehicleSpec
    x: np.ndarray
    bank_rad: float = 0.0
    limit_violations: int = 0  # commands outside the envelope (clipped)
    speed_saturations: int = 0  # steps that ended outside the speed band (held at the edge)


class World:
    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.t_s = 0.0
        self.wind_ne = np.asarray(scenario.wind_ne_m_s, dtype=float)
        self.vehicles = {v.id: VehicleTruth(v, v.initial_state()) for v in scenario.vehicles}
        self._targets0 = [np.array([t.north_m, t.east_m]) for t in scenario.targets]
        self._target_vel = [np.array([t.vel_north_m_s, t.vel_east_m_s]) for t in scenario.targets]

    # -- truth ------------------------------------------------------------------------
    def target_positions(self, t_s: float | None = None) -> list[np.ndarray]:
        t = self.t_s if t_s is None else t_s
        return [np.array(spec.track.position(t)) if spec.track is not None else p + v * t
                for spec, p, v in zip(self.scenario.targets, self._targets0, self._target_vel, strict=True)]

    def target_velocities(self, t_s: float | None = None) -> list[np.ndarray]:
        t = self.t_s if t_s is None else t_s
        return [np.array(spec.track.velocity(t)) if spec.track is not None else v
                for spec, v in zip(self.scenario.targets, self._target_vel, strict=True)]

    def tracks(self) -> list[TargetTrack]:
        """Perfect target fixes at the current time (the planner's view of the truth)."""
        return [
            TargetTrack((float(p[0]), float(p[1])), (float(v[0]), float(v[1])), self.t_s)
            for p, v in zip(self.target_positions(), self.target_velocities(), strict=True)
        ]

    def state(self, vehicle_id: str) -> np.ndarray:
        return self.vehicles[vehicle_id].x.copy()

    # -- integration ------------------------------------------------------------------
    def _clip(self, veh: VehicleTruth, u: np.ndarray) -> np.ndarray:
        lim = veh.spec.limits
        u = np.where(np.isfinite(u), u, 0.0)
        return np.array(
            [
                np.clip(u[ACC], -lim.accel_max_m_s2, lim.accel_max_m_s2),
                np.clip(u[BANK], -lim.bank_max_rad, lim.bank_max_rad),
            ]
        )

    def _clipped(self, veh: VehicleTruth, fn: ControlFn) -> ControlFn:
        return lambda t: self._clip(veh, np.asarray(fn(t), dtype=float))

    def step(self, controls: Mapping[str, ControlFn], dt_s: float | None = None) -> None:
        """Advance every vehicle by one step under its control function u(t)."""
        dt = self.scenario.step_s if dt_s is None else dt_s
        for vid, veh in self.vehicles.items():
            fn = controls[vid]
            u_start = np.asarray(fn(self.t_s), dtype=float)
            if not np.all(np.isfinite(u_start)) or np.any(np.abs(self._clip(veh, u_start) - u_start) > _TOL):
                veh.limit_violations += 1
            u_of_t = self._clipped(veh, fn)
            x = rk4_step(veh.x, u_of_t, self.t_s, dt, self.wind_ne)
            lim = veh.spec.limits
            if x[V] < lim.speed_min_m_s - 1e-3 or x[V] > lim.speed_max_m_s + 1e-3:
                veh.speed_saturations += 1
            x[V] = np.clip(x[V], lim.speed_min_m_s, lim.speed_max_m_s)
            veh.x = x
            veh.bank_rad = float(u_of_t(self.t_s + dt)[BANK])
        self.t_s += dt
