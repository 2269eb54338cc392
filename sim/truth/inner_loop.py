"""An ArduPlane-like inner loop for a 6-DOF airframe: setpoints in, surface commands out.

Pure arithmetic on the airframe's sensed state (no JSBSim here), so it can be read and
tested on its own. The split is the one ArduPlane flies with:

- roll: the bank error becomes a roll-rate demand (time constant `roll_tau_s`, limited to
  `roll_rate_max_rad_s`, as RLL_RATE_MAX), flown by a rate loop with feed-forward, P and I
  on the aileron (the rate controller of AP_RollController);
- yaw: a coordinated turn, rudder against sideslip plus a yaw damper about the turn rate
  a coordinated turn needs (g sin φ / V);
- pitch and throttle: TECS-like. Throttle holds the total specific energy (height and
  speed together), the elevator trades one for the other through a pitch demand (the
  energy balance), so a speed change does not cost height and a turn's extra lift is
  found by the integrators. The speed demand moves at most at the acceleration limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from cloverleaf.kernel.models import GRAVITY_M_S2


@dataclass(frozen=True)
class Setpoints:
    """What the inner loop is asked to hold: bank (rad), true airspeed (m/s), altitude above home (m)."""

    bank_rad: float
    airspeed_m_s: float
    alt_m: float


@dataclass(frozen=True)
class Sensed:
    """The airframe's state as the loop sees it (SI, body rates in rad/s)."""

    roll_rad: float
    pitch_rad: float
    p_rad_s: float
    q_rad_s: float
    r_rad_s: float
    beta_rad: float
    airspeed_m_s: float
    alt_m: float
    climb_m_s: float = 0.0


@dataclass(frozen=True)
class Surfaces:
    aileron: float
    elevator: float
    rudder: float
    throttle: float


@dataclass(frozen=True, kw_only=True)
class LoopGains:
    roll_tau_s: float = 0.2
    roll_rate_max_rad_s: float = math.radians(60.0)
    bank_max_rad: float = math.radians(30.0)
    accel_max_m_s2: float = 3.048
    rate_ff: float = 0.6  # aileron per rad/s of demanded roll rate
    rate_p: float = 0.8
    rate_i: float = 3.0
    rate_i_max: float = 0.5
    rate_i_band_rad: float = 0.2
    # JSBSim's positive rudder yaws the nose left: right rudder (negative) against positive
    # sideslip, left rudder against a yaw rate beyond the coordinated one
    yaw_beta: float = 4.0  # rudder per rad of sideslip
    yaw_damp: float = 1.5  # rudder per rad/s of excess yaw rate
    trim_throttle: float = 0.55
    thr_p: float = 0.008  # throttle per (m^2/s^2) of total specific energy error
    thr_i: float = 0.0006
    pitch_trim_rad: float = 0.05
    speed_weight: float = 1.0  # 0: pitch holds height only, 2: pitch holds speed only
    pitch_per_balance: float = 0.0015  # pitch demand (rad) per (m^2/s^2) of energy balance error
    pitch_balance_i: float = 0.0003
    pitch_damp: float = 0.01  # pitch demand (rad) per (m^2/s^3) of energy-balance rate (TECS_PTCH_DAMP)
    thr_damp: float = 0.008  # throttle per (m^2/s^3) of total energy rate (TECS_THR_DAMP)
    pitch_max_rad: float = math.radians(15.0)
    pitch_p: float = 3.0  # elevator per rad of pitch error
    pitch_i: float = 1.0
    pitch_d: float = 0.5  # elevator per rad/s of pitch rate


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


@dataclass
class InnerLoop6Dof:
    gains: LoopGains = field(default_factory=LoopGains)
    speed_demand_m_s: float | None = None
    i_rate: float = 0.0
    i_energy: float = 0.0
    i_pitch: float = 0.0
    i_balance: float = 0.0
    _last_speed: float | None = None
    accel_m_s2: float = 0.0  # airspeed rate, low-passed (1 s)
    rate_clips: int = 0  # substeps where the roll-rate limit held the demand back
    bank_clips: int = 0  # substeps where the bank setpoint exceeded the bank limit

    def update(self, sp: Setpoints, s: Sensed, dt_s: float) -> Surfaces:
        g = self.gains
        # roll: angle error -> limited rate demand -> aileron
        bank = _clip(sp.bank_rad, -g.bank_max_rad, g.bank_max_rad)
        if bank != sp.bank_rad:
            self.bank_clips += 1
        p_dem = (bank - s.roll_rad) / g.roll_tau_s
        if abs(p_dem) > g.roll_rate_max_rad_s:
            self.rate_clips += 1
            p_dem = math.copysign(g.roll_rate_max_rad_s, p_dem)
        rate_err = p_dem - s.p_rad_s
        if abs(bank - s.roll_rad) < g.rate_i_band_rad:  # no wind-up through a roll-in or a reversal
            self.i_rate = _clip(self.i_rate + g.rate_i * rate_err * dt_s, -g.rate_i_max, g.rate_i_max)
        aileron = g.rate_ff * p_dem + g.rate_p * rate_err + self.i_rate
        # yaw: coordinated turn
        v = max(s.airspeed_m_s, 5.0)
        r_coord = GRAVITY_M_S2 * math.sin(s.roll_rad) * math.cos(s.pitch_rad) / v
        rudder = -g.yaw_beta * s.beta_rad + g.yaw_damp * (s.r_rad_s - r_coord)
        # energy: speed demand slews at the acceleration limit
        vd = s.airspeed_m_s if self.speed_demand_m_s is None else self.speed_demand_m_s
        vd += _clip(sp.airspeed_m_s - vd, -g.accel_max_m_s2 * dt_s, g.accel_max_m_s2 * dt_s)
        self.speed_demand_m_s = vd
        if self._last_speed is not None:
            self.accel_m_s2 += (dt_s / 0.3) * ((s.airspeed_m_s - self._last_speed) / dt_s - self.accel_m_s2)
        self._last_speed = s.airspeed_m_s
        total_rate = GRAVITY_M_S2 * s.climb_m_s + vd * self.accel_m_s2
        balance_rate = (2.0 - g.speed_weight) * GRAVITY_M_S2 * s.climb_m_s - g.speed_weight * vd * self.accel_m_s2
        dh, dv = sp.alt_m - s.alt_m, vd - s.airspeed_m_s
        total = GRAVITY_M_S2 * dh + vd * dv  # specific total energy error
        # >0: too low for the speed -> pitch up; weighted as ArduPlane's TECS_SPDWEIGHT
        balance = (2.0 - g.speed_weight) * GRAVITY_M_S2 * dh - g.speed_weight * vd * dv
        self.i_energy = _clip(self.i_energy + g.thr_i * total * dt_s, -0.4, 0.4)
        throttle = _clip(g.trim_throttle + g.thr_p * total - g.thr_damp * total_rate + self.i_energy, 0.0, 1.0)
        self.i_balance = _clip(self.i_balance + g.pitch_balance_i * balance * dt_s, -0.15, 0.15)
        pitch_dem = _clip(g.pitch_trim_rad + g.pitch_per_balance * balance - g.pitch_damp * balance_rate
                          + self.i_balance, -g.pitch_max_rad, g.pitch_max_rad)
        pitch_err = pitch_dem - s.pitch_rad
        self.i_pitch = _clip(self.i_pitch + g.pitch_i * pitch_err * dt_s, -1.0, 1.0)
        elevator = -(g.pitch_p * pitch_err + self.i_pitch - g.pitch_d * s.q_rad_s)
        return Surfaces(_clip(aileron, -1.0, 1.0), _clip(elevator, -1.0, 1.0), _clip(rudder, -1.0, 1.0), throttle)
