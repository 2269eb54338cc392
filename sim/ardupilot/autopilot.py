"""What a simulated ArduPlane does with commands: modes, guided point, roll override,
and the inner loop between the command and the airframe. No I/O here.

- FBWA: wings level, hold the target airspeed (the state a vehicle starts in).
- GUIDED: loiter around the guided point; a SET_ATTITUDE_TARGET roll overrides the
  navigation roll for 3 s after the last one, as ArduPlane's guided_state does.
- LOITER: loiter around the point where the mode was entered.
- Inner loop: bank follows the commanded roll as a first-order lag (time constant
  `roll_tau_s`) with a roll-rate limit; airspeed follows its target at most at the
  acceleration limit. So the aircraft no longer flies exactly what the plan says.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cloverleaf.kernel.models import GRAVITY_M_S2, PSI, Limits, V
from cloverleaf.protocol.mavlink.modes import MODES
from cloverleaf.protocol.mavlink.units import wrap_pi

# ArduPlane custom_mode numbers (Mode::Number)
SUPPORTED_MODES = {MODES["FBWA"], MODES["LOITER"], MODES["GUIDED"]}
ROLL_OVERRIDE_S = 3.0


@dataclass(frozen=True, kw_only=True)
class InnerLoop:
    roll_tau_s: float = 0.5
    roll_rate_max_rad_s: float = math.radians(60.0)
    speed_gain_1_s: float = 1.0
    loiter_radius_m: float = 60.0
    climb_rate_m_s: float = 2.5


class Autopilot:
    def __init__(self, limits: Limits, x0: np.ndarray, alt_m: float, loop: InnerLoop | None = None) -> None:
        self.limits = limits
        self.loop = loop or InnerLoop()
        self.mode = MODES["FBWA"]
        self.bank_rad = 0.0
        self.target_speed_m_s = float(np.clip(x0[V], limits.speed_min_m_s, limits.speed_max_m_s))
        self.alt_m = alt_m
        self.guided_ne_m = (float(x0[0]), float(x0[1]))
        self.guided_alt_m = alt_m
        self.forced_roll_rad = 0.0
        self.forced_roll_t_s: float | None = None
        self.climb_rate_m_s = 0.0
        self.pitch_rad: float | None = None  # a flight model's own pitch and yaw (None: kinematic)
        self.yaw_rad: float | None = None
        self.bank_clips = 0  # roll commands beyond the bank limit (clipped)
        self.bank_rate_clips = 0  # steps the roll-rate limit held the bank back

    # -- commands (each returns None if accepted, else the reason) ------------------
    def set_mode(self, custom_mode: int, x: np.ndarray) -> str | None:
        if custom_mode not in SUPPORTED_MODES:
            name = next((k for k, v in MODES.items() if v == custom_mode), str(custom_mode))
            return f"mode {name} not supported by the cloverleaf simulator (FBWA, LOITER, GUIDED are)"
        if custom_mode == MODES["LOITER"] or (custom_mode == MODES["GUIDED"] and self.mode != MODES["GUIDED"]):
            self.guided_ne_m = (float(x[0]), float(x[1]))  # ArduPlane loiters where the mode was entered
        self.mode = custom_mode
        return None

    def reposition(self, north_m: float, east_m: float, alt_m: float | None, change_mode: bool) -> str | None:
        if self.mode != MODES["GUIDED"] and not change_mode:
            return "DO_REPOSITION needs GUIDED mode (or the change-mode flag)"
        if alt_m is not None and not (0.0 < alt_m < 10_000.0):
            return f"altitude {alt_m:.1f} m out of range"
        self.mode = MODES["GUIDED"]
        self.guided_ne_m = (north_m, east_m)
        if alt_m is not None:
            self.guided_alt_m = alt_m
        return None

    def change_speed(self, speed_m_s: float) -> str | None:
        lim = self.limits
        if speed_m_s < 0:  # -1: no change
            return None
        if not lim.speed_min_m_s - 1e-6 <= speed_m_s <= lim.speed_max_m_s + 1e-6:
            return f"airspeed {speed_m_s:.2f} m/s outside [{lim.speed_min_m_s:.2f}, {lim.speed_max_m_s:.2f}]"
        self.target_speed_m_s = speed_m_s
        return None

    def force_roll(self, roll_rad: float, t_s: float) -> str | None:
        if self.mode != MODES["GUIDED"]:
            return "SET_ATTITUDE_TARGET is only obeyed in GUIDED"
        if not math.isfinite(roll_rad):
            return "non-finite roll"
        if abs(roll_rad) > self.limits.bank_max_rad + 1e-9:
            self.bank_clips += 1
        self.forced_roll_rad = float(np.clip(roll_rad, -self.limits.bank_max_rad, self.limits.bank_max_rad))
        self.forced_roll_t_s = t_s
        return None

    def reboot(self, initial_mode: int, x: np.ndarray, cruise_m_s: float) -> None:
        """An in-flight reboot: ArduPlane re-arms itself after a watchdog reset (it is the
        only vehicle that does: ArduPilot issue 14054) and enters INITIAL_MODE
        (Plane::init_ardupilot: set_mode_by_number(g.initial_mode), then the RC mode switch,
        which the simulator has none of); guided point and roll override are forgotten, the
        airspeed target is the cruise speed again."""
        self.forced_roll_t_s = None
        self.target_speed_m_s = float(np.clip(cruise_m_s, self.limits.speed_min_m_s, self.limits.speed_max_m_s))
        self.mode = -1  # entering the mode afresh (LOITER and GUIDED take the point where they start)
        if self.set_mode(initial_mode, x) is not None:
            self.mode = MODES["FBWA"]

    def sense(self, roll_rad: float, pitch_rad: float, yaw_rad: float, alt_m: float, climb_m_s: float) -> None:
        """A flight model flies itself: what the autopilot reports is what it senses."""
        self.bank_rad, self.pitch_rad, self.yaw_rad = roll_rad, pitch_rad, yaw_rad
        self.alt_m, self.climb_rate_m_s = alt_m, climb_m_s

    def roll_override_active(self, t_s: float) -> bool:
        return (self.mode == MODES["GUIDED"] and self.forced_roll_t_s is not None
                and t_s - self.forced_roll_t_s < ROLL_OVERRIDE_S)

    # -- the loop -------------------------------------------------------------------
    def _loiter_roll(self, x: np.ndarray, wind_ne: np.ndarray) -> float:
        """Fly to the guided point and circle it clockwise (a vector-field guidance law)."""
        cn, ce = self.guided_ne_m
        dn, de = x[0] - cn, x[1] - ce
        d = math.hypot(dn, de)
        r = self.loop.loiter_radius_m
        theta = math.atan2(de, dn)  # bearing from the centre to the aircraft
        course_cmd = theta + math.pi / 2 + math.atan(2.0 * (d - r) / r)
        err = wrap_pi(course_cmd - x[PSI])
        turn_rate = 0.5 * err  # rad/s per rad of heading error
        return math.atan(x[V] * turn_rate / GRAVITY_M_S2)

    def roll_command(self, x: np.ndarray, t_s: float, wind_ne: np.ndarray) -> float:
        if self.roll_override_active(t_s):
            cmd = self.forced_roll_rad
        elif self.mode in (MODES["GUIDED"], MODES["LOITER"]):
            cmd = self._loiter_roll(x, wind_ne)
        else:
            cmd = 0.0
        return float(np.clip(cmd, -self.limits.bank_max_rad, self.limits.bank_max_rad))

    def step(self, x: np.ndarray, t_s: float, dt_s: float, wind_ne: np.ndarray) -> np.ndarray:
        """Advance the inner loop by dt; returns the control (accel, bank) for the airframe."""
        cmd = self.roll_command(x, t_s, wind_ne)
        rate = (cmd - self.bank_rad) / self.loop.roll_tau_s
        if abs(rate) > self.loop.roll_rate_max_rad_s:
            self.bank_rate_clips += 1
        rate = float(np.clip(rate, -self.loop.roll_rate_max_rad_s, self.loop.roll_rate_max_rad_s))
        self.bank_rad = float(np.clip(self.bank_rad + rate * dt_s, -self.limits.bank_max_rad, self.limits.bank_max_rad))
        accel = float(np.clip(self.loop.speed_gain_1_s * (self.target_speed_m_s - x[V]),
                              -self.limits.accel_max_m_s2, self.limits.accel_max_m_s2))
        climb = float(np.clip(self.guided_alt_m - self.alt_m, -self.loop.climb_rate_m_s * dt_s,
                              self.loop.climb_rate_m_s * dt_s))
        self.alt_m += climb
        self.climb_rate_m_s = climb / dt_s if dt_s > 0 else 0.0
        return np.array([accel, self.bank_rad])
