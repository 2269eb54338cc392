"""What a simulated ArduPlane streams, and how it stamps it.

Mixed into `sim.ardupilot.endpoint.MavlinkEndpoint`. Two stampings (`Stamping`):

- "lockstep" (the default): every message of a step carries the step's instant.
- "ardupilot": as the real autopilot does — each message is stamped when it is sent,
  a few milliseconds apart and with jitter, with its own boot clock (`boot_s` since
  power-up at mission start); the values are the truth carried to that instant.

Either way `time_boot_ms` is boot time and SYSTEM_TIME pairs it with GPS time (the
mission's start in UTC plus mission time). Streams and their default intervals follow
ArduPlane's defaults for a telemetry port; `SET_MESSAGE_INTERVAL` changes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from cloverleaf.kernel.models import GRAVITY_M_S2, PSI, V
from cloverleaf.protocol.mavlink.modes import MODES
from cloverleaf.protocol.mavlink.units import (
    heading_rad_to_cdeg,
    m_s_to_cm_s,
    m_to_mm,
    ned_to_global_e7,
    wind_to_mavlink,
    wrap_pi,
)

M = mavlink2
STAMPINGS = ("lockstep", "ardupilot")
DEFAULT_INTERVALS_S = {  # in the order a step sends them: the time base before what it stamps
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.25,
    M.MAVLINK_MSG_ID_ATTITUDE: 0.1,
    M.MAVLINK_MSG_ID_VFR_HUD: 0.25,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_WIND: 1.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 0.5,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.0,  # on request (and when asked for a stream)
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: 0.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 0.0,  # on change and on request (ArduPlane: EXTENDED_STATUS group)
}
_S = M.__dict__
# every sensor and controller a flying ArduPlane reports present, enabled and healthy; the
# geofence bit is added as AC_Fence::sys_status_present/enabled/failed say (`fence_bits`)
SENSORS = sum(_S[f"MAV_SYS_STATUS_{n}"] for n in (
    "SENSOR_3D_GYRO", "SENSOR_3D_ACCEL", "SENSOR_3D_MAG", "SENSOR_ABSOLUTE_PRESSURE",
    "SENSOR_DIFFERENTIAL_PRESSURE", "SENSOR_GPS", "SENSOR_ANGULAR_RATE_CONTROL", "SENSOR_ATTITUDE_STABILIZATION",
    "SENSOR_YAW_POSITION", "SENSOR_Z_ALTITUDE_CONTROL", "SENSOR_XY_POSITION_CONTROL", "SENSOR_MOTOR_OUTPUTS",
    "SENSOR_RC_RECEIVER", "SENSOR_BATTERY", "AHRS", "PREARM_CHECK", "LOGGING"))
CAPABILITIES = sum(_S[f"MAV_PROTOCOL_CAPABILITY_{n}"] for n in (
    "MAVLINK2", "MISSION_INT", "COMMAND_INT", "PARAM_FLOAT", "SET_ATTITUDE_TARGET",
    "SET_POSITION_TARGET_GLOBAL_INT", "PARAM_ENCODE_C_CAST", "MISSION_FENCE", "MISSION_RALLY"))
GEOFENCE = M.MAV_SYS_STATUS_GEOFENCE
GUIDED_FLAG = {MODES[n] for n in ("GUIDED", "LOITER", "RTL", "CIRCLE", "AUTO")}  # GCS_MAVLINK_Plane::base_mode
FIRMWARE_VERSION = (4 << 24) | (5 << 16) | (7 << 8) | M.FIRMWARE_VERSION_TYPE_OFFICIAL  # "ArduPlane V4.5.7"


def fence_bits(fence_type: int, enabled: bool, polygon_items: int) -> tuple[int, int, int]:
    """SYS_STATUS geofence bits (present, enabled, healthy) as ArduPilot sets them: present if
    a circle or altitude fence is configured, or a polygon one with points uploaded
    (AC_Fence::present); enabled if also FENCE_ENABLE; healthy unless breached (the simulator
    enforces no fence, so never breached). MAVProxy says "fence breach" on a missing
    healthy bit (mavproxy_fence.py handle_sys_status)."""
    present = bool(fence_type & (1 | 2 | 8)) or bool(fence_type & 4 and polygon_items > 0)
    return (GEOFENCE if present else 0, GEOFENCE if present and enabled else 0, GEOFENCE)


def heartbeat_key(msg: Any) -> str:
    """"system/component/MAV_TYPE_..." of a received heartbeat: who announced itself as what."""
    types = M.enums["MAV_TYPE"]
    name = types[msg.type].name if msg.type in types else str(msg.type)
    return f"{msg.get_srcSystem()}/{msg.get_srcComponent()}/{name}"


@dataclass(frozen=True, kw_only=True)
class Stamping:
    kind: str = "lockstep"
    boot_s: float = 0.0  # the autopilot's uptime at mission start
    start_unix_s: float = 0.0  # GPS time at mission start (0: none, SYSTEM_TIME says no GPS time)
    jitter_s: float = 0.015  # "ardupilot": each message goes out up to this long after the step


class TelemetryBuilding:
    """Message builders over the endpoint's truth (`_x`, `_t_s`, `_wind`, `autopilot`)."""

    autopilot: Any
    home: Any
    mav: Any
    sysid: int
    stamping: Stamping
    rng: np.random.Generator
    _x: np.ndarray
    _t_s: float
    _wind: np.ndarray
    params: Any
    rally_items: list[Any]
    fence_items: list[Any]
    boot_zero_s: float  # mission time at which the boot clock read 0

    def gimbal_build(self, mid: int, t_ms: int) -> Any | None:
        raise NotImplementedError
    gps_back_s: float  # mission time from which SYSTEM_TIME has GPS time again

    def _delay_s(self) -> float:
        if self.stamping.kind != "ardupilot":
            return 0.0
        return float(self.rng.uniform(0.0, self.stamping.jitter_s))

    def boot_ms(self, t_s: float) -> int:
        """The boot clock at mission time t_s: uptime since power-up (or the last reboot)."""
        return round((t_s - self.boot_zero_s) * 1000) & 0xFFFFFFFF

    def boot_ns(self) -> int:
        """The boot clock now, in ns (TIMESYNC's tc1: AP_HAL::micros64() * 1000)."""
        return max(0, round((self._t_s - self.boot_zero_s) * 1e9))

    def gps_time_us(self, t_s: float) -> int:
        """GPS time (UNIX µs) at mission time t_s; 0 with no GPS time (none set, or after a
        reboot until the receiver has time again)."""
        if self.stamping.start_unix_s <= 0 or t_s < self.gps_back_s:
            return 0
        return round((self.stamping.start_unix_s + t_s) * 1e6)

    def _truth_at(self, dt: float) -> np.ndarray:
        """The vehicle's state `dt` after the step (the instant a message goes out)."""
        x = self._x.copy()
        if dt and x[V] > 0:
            rate = GRAVITY_M_S2 * math.tan(self.autopilot.bank_rad) / x[V]
            x[0] += (x[V] * math.cos(x[PSI]) + self._wind[0]) * dt
            x[1] += (x[V] * math.sin(x[PSI]) + self._wind[1]) * dt
            x[PSI] += rate * dt
        return x

    def build(self, mid: int) -> tuple[Any | None, int]:
        """The message `mid` as sent now, and its time_boot_ms stamp."""
        dt = self._delay_s()
        t, ap = self._t_s + dt, self.autopilot
        x, t_ms = self._truth_at(dt), self.boot_ms(self._t_s + dt)
        vn = x[V] * math.cos(x[PSI]) + self._wind[0]
        ve = x[V] * math.sin(x[PSI]) + self._wind[1]
        climb = float(ap.climb_rate_m_s)
        home_mm = m_to_mm(self.home.alt_m)
        if mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
            if ap.armed:
                base |= M.MAV_MODE_FLAG_SAFETY_ARMED
            if ap.mode in GUIDED_FLAG:
                base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
            msg = self.mav.heartbeat_encode(M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, ap.mode,
                                            M.MAV_STATE_ACTIVE)
        elif mid == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            lat, lon = ned_to_global_e7(x[0], x[1], self.home.lat_deg, self.home.lon_deg)
            msg = self.mav.global_position_int_encode(t_ms, lat, lon, home_mm + m_to_mm(ap.alt_m), m_to_mm(ap.alt_m),
                                                      m_s_to_cm_s(vn), m_s_to_cm_s(ve), m_s_to_cm_s(-climb),
                                                      heading_rad_to_cdeg(x[PSI]))
        elif mid == M.MAVLINK_MSG_ID_ATTITUDE:
            v = max(float(x[V]), 1.0)  # (0 only before the first step)
            yaw_rate = GRAVITY_M_S2 * math.tan(ap.bank_rad) / v
            pitch = math.asin(max(-1.0, min(1.0, climb / v)))  # flight-path angle: no trim angle of attack
            if ap.pitch_rad is not None:  # a flight model's own
                pitch = ap.pitch_rad
            yaw = x[PSI] if ap.yaw_rad is None else ap.yaw_rad
            msg = self.mav.attitude_encode(t_ms, ap.bank_rad, pitch, wrap_pi(yaw), 0.0, 0.0, yaw_rate)
        elif mid == M.MAVLINK_MSG_ID_VFR_HUD:
            msg = self.mav.vfr_hud_encode(float(x[V]), math.hypot(vn, ve), round(math.degrees(x[PSI])) % 360, 50,
                                          self.home.alt_m + ap.alt_m, climb)
        elif mid == M.MAVLINK_MSG_ID_SYS_STATUS:
            p = self.params
            present, enabled, healthy = fence_bits(int(p["FENCE_TYPE"]), bool(p["FENCE_ENABLE"]), len(self.fence_items))
            msg = self.mav.sys_status_encode(SENSORS | present, SENSORS | enabled, SENSORS | healthy, 200, 12600, 1500,
                                             80, 0, 0, 0, 0, 0, 0)
        elif mid == M.MAVLINK_MSG_ID_WIND:
            direction, speed = wind_to_mavlink((float(self._wind[0]), float(self._wind[1])))
            msg = self.mav.wind_encode(direction, speed, 0.0)
        elif mid == M.MAVLINK_MSG_ID_SYSTEM_TIME:
            msg = self.mav.system_time_encode(self.gps_time_us(t), t_ms)
        elif mid == M.MAVLINK_MSG_ID_GPS_RAW_INT:
            lat, lon = ned_to_global_e7(x[0], x[1], self.home.lat_deg, self.home.lon_deg)
            cog = round(math.degrees(math.atan2(ve, vn)) * 100) % 36000
            msg = self.mav.gps_raw_int_encode(t_ms * 1000, M.GPS_FIX_TYPE_3D_FIX, lat, lon,
                                              home_mm + m_to_mm(ap.alt_m), 80, 120, m_s_to_cm_s(math.hypot(vn, ve)),
                                              cog, 14)
        elif mid == M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            msg = self.mav.extended_sys_state_encode(M.MAV_VTOL_STATE_UNDEFINED, M.MAV_LANDED_STATE_IN_AIR)
        elif mid == M.MAVLINK_MSG_ID_HOME_POSITION:
            lat, lon = ned_to_global_e7(0.0, 0.0, self.home.lat_deg, self.home.lon_deg)
            msg = self.mav.home_position_encode(lat, lon, home_mm, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                                                t_ms * 1000)
        elif mid == M.MAVLINK_MSG_ID_MISSION_CURRENT:
            mission, auto = ap.mission, ap.mode == MODES["AUTO"]
            state = (M.MISSION_STATE_NO_MISSION if len(mission.items) <= 1 else
                     M.MISSION_STATE_ACTIVE if auto else M.MISSION_STATE_PAUSED)
            msg = self.mav.mission_current_encode(mission.current, max(0, len(mission.items) - 1), state, int(auto))
        elif mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            msg = self.mav.autopilot_version_encode(CAPABILITIES, FIRMWARE_VERSION, 0, 0, 0, [0] * 8, [0] * 8,
                                                    [0] * 8, 0x1209, 0x5740, self.sysid)
        else:
            msg = self.gimbal_build(mid, t_ms)  # a mount's, or None (sim.ardupilot.mount_commands)
        return msg, t_ms
