"""What a simulated ArduPlane does with commands: modes, guided point, roll override,
arming, and the inner loop between the command and the airframe. No I/O here.

Modes (Plane's Mode classes; the sticks of a pilot who is not there are centred):
- MANUAL, STABILIZE, TRAINING, FBWA: wings level (FBWA: the state a vehicle starts in).
- FBWB, CRUISE: wings level, holding the altitude they were entered at.
- CIRCLE: a bank of ROLL_LIMIT_DEG / 3 (ModeCircle::update), holding altitude.
- LOITER: circle where the mode was entered, radius WP_LOITER_RAD (negative:
  counter-clockwise). GUIDED: circle the guided point; a SET_ATTITUDE_TARGET roll
  overrides the navigation roll for 3 s after the last one, as ArduPlane's guided_state.
- RTL: fly home and circle it (RTL_RADIUS, or WP_LOITER_RAD) at RTL_ALTITUDE above home
  (-1: the altitude it was entered at).
- AUTO: the stored mission (`sim.ardupilot.waypoints`); when it is done, or has no item
  but home, RTL with "Mission complete, changing mode to RTL" (Plane::exit_mission_callback).
The limits are the parameters' (`configure`): ROLL_LIMIT_DEG bounds every roll command
(one beyond it is clipped and counted), DO_CHANGE_SPEED is taken only inside
[AIRSPEED_MIN, AIRSPEED_MAX] (Plane::do_change_speed; outside: refused, counted).
Disarmed in flight the motor stops: it glides down at GLIDE_SINK_M_S.
Inner loop: bank follows the commanded roll as a first-order lag (time constant
`roll_tau_s`) with a roll-rate limit; airspeed follows its target at most at the
acceleration limit. So the aircraft no longer flies exactly what the plan says.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from cloverleaf.kernel.models import Limits, V
from cloverleaf.protocol.mavlink.modes import MODES
from cloverleaf.sim.ardupilot import waypoints as wp
from cloverleaf.sim.ardupilot.navigation import goto_roll, loiter_roll

N = MODES
WINGS_LEVEL = {N["MANUAL"], N["STABILIZE"], N["TRAINING"], N["FBWA"], N["FBWB"], N["CRUISE"]}
SUPPORTED_MODES = WINGS_LEVEL | {N["CIRCLE"], N["LOITER"], N["GUIDED"], N["RTL"], N["AUTO"]}
HOLDS_ALTITUDE = {N["FBWB"], N["CRUISE"], N["CIRCLE"]}
ROLL_OVERRIDE_S = 3.0
GLIDE_SINK_M_S = 2.0


@dataclass(frozen=True, kw_only=True)
class InnerLoop:
    roll_tau_s: float = 0.5
    roll_rate_max_rad_s: float = math.radians(60.0)
    speed_gain_1_s: float = 1.0
    loiter_radius_m: float = 60.0
    climb_rate_m_s: float = 2.5


def mode_refusal(custom_mode: int) -> str:
    """What ArduPlane (or, for modes it has, the simulator) says to a mode it will not enter."""
    name = next((k for k, v in MODES.items() if v == custom_mode), None)
    if name is None:
        return f"No such mode {custom_mode}"  # Plane::notify_no_such_mode
    if name.startswith("Q"):
        return "Q_ENABLE 0"  # Plane::set_mode: no quadplane
    return f"{name}: not flown by the simulator"


class Autopilot:
    def __init__(self, limits: Limits, x0: np.ndarray, alt_m: float, loop: InnerLoop | None = None) -> None:
        self.limits = limits
        self.loop = loop or InnerLoop()
        self.mode = MODES["FBWA"]
        self.armed = True
        self.bank_rad = 0.0
        self.target_speed_m_s = float(np.clip(x0[V], limits.speed_min_m_s, limits.speed_max_m_s))
        self.alt_m = alt_m
        self.guided_ne_m = (float(x0[0]), float(x0[1]))  # the point the current mode circles or flies to
        self.guided_alt_m = alt_m
        self.forced_roll_rad = 0.0
        self.forced_roll_t_s: float | None = None
        self.climb_rate_m_s = 0.0
        self.pitch_rad: float | None = None  # a flight model's own pitch and yaw (None: kinematic)
        self.yaw_rad: float | None = None
        self.bank_limit_rad = limits.bank_max_rad  # ROLL_LIMIT_DEG
        self.speed_band = (limits.speed_min_m_s, limits.speed_max_m_s)  # AIRSPEED_MIN, AIRSPEED_MAX
        self.cruise_m_s = self.target_speed_m_s  # AIRSPEED_CRUISE
        self.loiter_radius_m = self.loop.loiter_radius_m  # WP_LOITER_RAD (negative: counter-clockwise)
        self.wp_radius_m, self.rtl_radius_m, self.rtl_alt_m = 90.0, 0.0, 100.0
        self.mission = wp.Mission()
        self.notes: list[tuple[str, Any]] = []  # what happened on its own, for the endpoint to tell
        self.bank_clips = 0  # roll commands beyond the bank limit (clipped)
        self.bank_rate_clips = 0  # steps the roll-rate limit held the bank back
        self.speed_refused = 0  # DO_CHANGE_SPEED outside [AIRSPEED_MIN, AIRSPEED_MAX]

    def configure(self, p: Any) -> None:
        """Take the parameters that bound flight (a `ParamTable`)."""
        self.bank_limit_rad = math.radians(min(max(p["ROLL_LIMIT_DEG"], 1.0), 85.0))
        self.speed_band = (p["AIRSPEED_MIN"], p["AIRSPEED_MAX"])
        self.cruise_m_s = p["AIRSPEED_CRUISE"]
        self.loiter_radius_m = p["WP_LOITER_RAD"] or self.loop.loiter_radius_m
        self.wp_radius_m, self.rtl_radius_m, self.rtl_alt_m = p["WP_RADIUS"], p["RTL_RADIUS"], p["RTL_ALTITUDE"]

    # -- commands (each returns None if accepted, else the reason) ------------------
    def set_mode(self, custom_mode: int, x: np.ndarray) -> str | None:
        if custom_mode not in SUPPORTED_MODES:
            return mode_refusal(custom_mode)
        entering = custom_mode != self.mode
        if custom_mode == MODES["LOITER"] or (custom_mode == MODES["GUIDED"] and entering):
            self.guided_ne_m = (float(x[0]), float(x[1]))  # ArduPlane loiters where the mode was entered
        if entering and custom_mode in HOLDS_ALTITUDE:
            self.guided_alt_m = self.alt_m
        if entering and custom_mode == MODES["RTL"]:
            self.guided_ne_m = (0.0, 0.0)
            self.guided_alt_m = self.alt_m if self.rtl_alt_m < 0 else self.rtl_alt_m
        if entering and custom_mode == MODES["AUTO"]:
            self.mission.leg = None  # resume at the current item (MIS_RESTART 0); the next step flies it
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
        """DO_CHANGE_SPEED (airspeed): -2 is back to AIRSPEED_CRUISE; else taken only inside
        [AIRSPEED_MIN, AIRSPEED_MAX], as Plane::do_change_speed (which answers FAILED)."""
        if speed_m_s == -2.0:
            self.target_speed_m_s = self.cruise_m_s
            return None
        lo, hi = self.speed_band
        if not lo <= speed_m_s <= hi:
            self.speed_refused += 1
            return f"airspeed {speed_m_s:.1f} outside AIRSPEED_MIN..MAX {lo:g}..{hi:g}"
        self.target_speed_m_s = speed_m_s
        return None

    def force_roll(self, roll_rad: float, t_s: float) -> str | None:
        if self.mode != MODES["GUIDED"]:
            return "SET_ATTITUDE_TARGET is only obeyed in GUIDED"
        if not math.isfinite(roll_rad):
            return "non-finite roll"
        if abs(roll_rad) > self.bank_limit_rad + 1e-9:
            self.bank_clips += 1
        self.forced_roll_rad = float(np.clip(roll_rad, -self.bank_limit_rad, self.bank_limit_rad))
        self.forced_roll_t_s = t_s
        return None

    def arm(self, armed: bool) -> None:
        self.armed = armed
        if not armed and self.mode != MODES["AUTO"]:
            self.mission.current, self.mission.leg = 1, None  # AP_Arming_Plane::disarm: mission.reset()

    def reboot(self, initial_mode: int, x: np.ndarray, cruise_m_s: float) -> None:
        """An in-flight reboot: ArduPlane re-arms itself after a watchdog reset (it is the
        only vehicle that does: ArduPilot issue 14054) and enters INITIAL_MODE
        (Plane::init_ardupilot: set_mode_by_number(g.initial_mode), then the RC mode switch,
        which the simulator has none of); guided point and roll override are forgotten, the
        airspeed target is the cruise speed again."""
        self.forced_roll_t_s = None
        self.armed = True
        self.target_speed_m_s = float(np.clip(cruise_m_s, *self.speed_band))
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

    # -- AUTO -----------------------------------------------------------------------
    def _auto(self, x: np.ndarray, dt_s: float) -> float:
        """The roll AUTO asks for now, advancing through the mission as items are done."""
        m, pos = self.mission, (float(x[0]), float(x[1]))
        for _ in range(len(m.items) + 1):  # at most one pass over the mission per step
            if m.leg is None:
                if m.current >= len(m.items):
                    return self._mission_complete(x)
                item = m.items[m.current]
                if item.command == wp.DO_CHANGE_SPEED:
                    self.change_speed(item.params[1])
                if item.command >= wp.NAV_MAX:  # a DO or condition item: passed as it comes
                    m.current += 1
                    continue
                m.leg = wp.Leg(item, pos)
                self.notes.append(("current", m.current))
            leg = m.leg
            if not wp.leg_done(leg, pos, self.alt_m, float(x[V]), self.wp_radius_m, abs(self.loiter_radius_m)):
                break
            self.notes.append(("reached", m.current))
            m.current, m.leg = m.current + 1, None
        else:
            return 0.0
        item = leg.item
        target = (0.0, 0.0) if item.command == wp.RTL else item.ne_m
        self.guided_alt_m = (self.rtl_alt_m if item.command == wp.RTL and self.rtl_alt_m >= 0
                             else item.alt_m if item.alt_m is not None else self.guided_alt_m)
        circles = item.command in wp.LOITERS or item.command == wp.LAND
        if circles and (leg.loiter_s > 0 or math.hypot(pos[0] - target[0], pos[1] - target[1])
                        <= wp.loiter_radius(item, abs(self.loiter_radius_m))[0] + self.wp_radius_m):
            leg.loiter_s += dt_s
            r, direction = wp.loiter_radius(item, self.loiter_radius_m)
            return loiter_roll(x, target, r, direction)
        if item.command == wp.TAKEOFF:
            return 0.0
        return goto_roll(x, target)

    def _mission_complete(self, x: np.ndarray) -> float:
        self.set_mode(MODES["RTL"], x)
        self.notes += [("mode", self.mode), ("text", "Mission complete, changing mode to RTL")]
        return self._circle_roll(x)

    def _circle_roll(self, x: np.ndarray) -> float:
        if self.mode == MODES["RTL"]:
            r = self.rtl_radius_m or self.loiter_radius_m
        else:
            r = self.loiter_radius_m
        return loiter_roll(x, self.guided_ne_m, abs(r), -1 if r < 0 else 1)

    # -- the loop -------------------------------------------------------------------
    def roll_command(self, x: np.ndarray, t_s: float, wind_ne: np.ndarray, dt_s: float = 0.0) -> float:
        if self.roll_override_active(t_s):
            cmd = self.forced_roll_rad
        elif self.mode in (MODES["GUIDED"], MODES["LOITER"], MODES["RTL"]):
            cmd = self._circle_roll(x)
        elif self.mode == MODES["AUTO"]:
            cmd = self._auto(x, dt_s)
        elif self.mode == MODES["CIRCLE"]:
            cmd = self.bank_limit_rad / 3.0
        else:
            cmd = 0.0
        return float(np.clip(cmd, -self.bank_limit_rad, self.bank_limit_rad))

    def step(self, x: np.ndarray, t_s: float, dt_s: float, wind_ne: np.ndarray) -> np.ndarray:
        """Advance the inner loop by dt; returns the control (accel, bank) for the airframe."""
        cmd = self.roll_command(x, t_s, wind_ne, dt_s)
        rate = (cmd - self.bank_rad) / self.loop.roll_tau_s
        if abs(rate) > self.loop.roll_rate_max_rad_s:
            self.bank_rate_clips += 1
        rate = float(np.clip(rate, -self.loop.roll_rate_max_rad_s, self.loop.roll_rate_max_rad_s))
        self.bank_rad = float(np.clip(self.bank_rad + rate * dt_s, -self.bank_limit_rad, self.bank_limit_rad))
        target = float(np.clip(self.target_speed_m_s, *self.speed_band))
        accel = float(np.clip(self.loop.speed_gain_1_s * (target - x[V]),
                              -self.limits.accel_max_m_s2, self.limits.accel_max_m_s2))
        goal = self.guided_alt_m if self.armed else 0.0
        rate_m_s = self.loop.climb_rate_m_s if self.armed else GLIDE_SINK_M_S
        climb = float(np.clip(goal - self.alt_m, -rate_m_s * dt_s, self.loop.climb_rate_m_s * dt_s))
        self.alt_m = max(self.alt_m + climb, 0.0)
        self.climb_rate_m_s = climb / dt_s if dt_s > 0 else 0.0
        return np.array([accel, self.bank_rad])
