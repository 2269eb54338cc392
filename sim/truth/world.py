"""Simulator truth: vehicles, targets and wind.

The world owns the true state. A kinematic vehicle (the default) is integrated with RK4
on the planner's own model: it applies whatever control it is given, but only inside its
limits (a command beyond a limit is clipped and counted, airspeed is held inside its band,
as a real airframe or its autopilot would). A flight-model vehicle (`airframe =
"jsbsim:…"`) is flown by JSBSim under its inner loop, holding the setpoints it is given
(bank, airspeed inside the band, altitude); it has a full attitude and a true height.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from cloverleaf.kernel.gimbal import aim_choice, gimbal_aim, gimbal_follow
from cloverleaf.kernel.models import ACC, BANK, PSI, V, rk4_step
from cloverleaf.kernel.plan import Plan, TargetTrack
from cloverleaf.kernel.scenario import Scenario, VehicleSpec
from cloverleaf.protocol.mavlink.modes import ROLL_LEAD_S, SPEED_LEAD_S
from cloverleaf.sim.truth.inner_loop import LoopGains, Setpoints

ControlFn = Callable[[float], np.ndarray]

_TOL = 1e-6


@dataclass
class VehicleTruth:
    spec: VehicleSpec
    x: np.ndarray
    bank_rad: float = 0.0
    limit_violations: int = 0  # commands outside the envelope (clipped)
    speed_saturations: int = 0  # steps that ended outside the speed band (held at the edge)
    airframe: Any = None  # a flight model (sim.truth.jsbsim_airframe.JsbsimAirframe), None: kinematic
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0  # body yaw (kinematic: the heading)
    alt_m: float = 0.0  # true height above home
    bank_rate_clips: int = 0  # flight model: steps the roll-rate limit held the bank back
    tilt_rad: float = 0.0  # a gimballed camera's angles (kernel.gimbal): it starts looking straight down
    pan_rad: float = 0.0

    def __post_init__(self) -> None:
        self.yaw_rad, self.alt_m = float(self.x[PSI]), self.spec.alt_m


def plan_setpoints(plan: Plan, t_s: float, alt_m: float, roll_lead_s: float = ROLL_LEAD_S,
                   speed_lead_s: float = SPEED_LEAD_S) -> Setpoints:
    """What a plan asks an inner loop to hold at t when flown directly: its bank and its
    speed a little ahead, because the loops lag (the leads of the MAVLink bridge's
    defaults, `agents.config.BridgeConfig`)."""
    x, u = plan.sample(np.array([t_s + roll_lead_s, t_s + speed_lead_s]))  # one evaluation, two instants
    return Setpoints(float(u[BANK, 0]), float(x[V, 1]), alt_m)


def _flight_model(spec: VehicleSpec, scenario: Scenario) -> Any:
    from cloverleaf.sim.truth.jsbsim_airframe import JsbsimAirframe  # deferred: JSBSim only when a vehicle uses it

    lim = spec.limits
    gains = LoopGains(bank_max_rad=lim.bank_max_rad, accel_max_m_s2=lim.accel_max_m_s2)
    home = (scenario.home_lat_deg, scenario.home_lon_deg, scenario.home_alt_m)
    return JsbsimAirframe(spec.airframe.removeprefix("jsbsim:"), home, spec.initial_state(), spec.alt_m,
                          scenario.wind_ne_m_s, gains, scenario.turbulence)


class World:
    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.t_s = 0.0
        self.wind_ne = np.asarray(scenario.wind_ne_m_s, dtype=float)
        self.vehicles = {v.id: VehicleTruth(v, v.initial_state()) for v in scenario.vehicles}
        for veh in self.vehicles.values():
            if veh.spec.airframe != "kinematic":
                veh.airframe = _flight_model(veh.spec, scenario)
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

    def point_gimbals(self, aims: Mapping[str, np.ndarray | None], dt_s: float) -> None:
        """Each gimballed camera moves for `dt_s` (at most its rate, within its limits) towards
        the aim given for it, or, without one, the nearest true target (kernel.gimbal)."""
        truth = self.target_positions()
        for vid, veh in self.vehicles.items():
            g = veh.spec.gimbal
            if g is None:
                continue
            aim = aims.get(vid)
            if aim is None:
                aim = truth[aim_choice(veh.x[:2], truth)]
            want = gimbal_aim(veh.x[:2], veh.alt_m, veh.yaw_rad, aim, g)
            tilt, pan = gimbal_follow(veh.tilt_rad, veh.pan_rad, *want, dt_s, g)
            veh.tilt_rad, veh.pan_rad = float(tilt), float(pan)

    def flight_models(self) -> list[str]:
        return [vid for vid, veh in self.vehicles.items() if veh.airframe is not None]

    def _fly(self, veh: VehicleTruth, sp: Setpoints | None, dt: float) -> None:
        lim, af = veh.spec.limits, veh.airframe
        if sp is None:  # nothing commanded yet: wings level at the initial speed and height
            sp = Setpoints(0.0, veh.spec.speed_m_s, veh.spec.alt_m)
        speed = float(np.clip(sp.airspeed_m_s, lim.speed_min_m_s, lim.speed_max_m_s))
        if abs(speed - sp.airspeed_m_s) > 1e-3:
            veh.speed_saturations += 1  # asked for a speed outside the band: clipped
        if not np.isfinite(sp.bank_rad) or abs(sp.bank_rad) > lim.bank_max_rad + _TOL:
            veh.limit_violations += 1
        clips = af.loop.rate_clips
        af.step(Setpoints(sp.bank_rad if np.isfinite(sp.bank_rad) else 0.0, speed, sp.alt_m), dt)
        veh.bank_rate_clips += af.loop.rate_clips > clips
        veh.x = af.state()
        a = af.attitude
        veh.bank_rad, veh.pitch_rad, veh.yaw_rad, veh.alt_m = a.roll_rad, a.pitch_rad, a.yaw_rad, af.alt_m

    def step(self, controls: Mapping[str, ControlFn], dt_s: float | None = None,
             setpoints: Mapping[str, Setpoints] | None = None) -> None:
        """Advance every vehicle by one step: a kinematic one under its control function
        u(t), a flight model holding its setpoints (held over the step)."""
        dt = self.scenario.step_s if dt_s is None else dt_s
        for vid, veh in self.vehicles.items():
            if veh.airframe is not None:
                self._fly(veh, (setpoints or {}).get(vid), dt)
                continue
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
            veh.yaw_rad = float(x[PSI])
        self.t_s += dt
