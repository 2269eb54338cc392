"""Unit and frame conversions at the MAVLink edge (pure functions, no pymavlink).

Inside cloverleaf everything is SI and NED about the scenario's home point; MAVLink
speaks degE7, millimetres, cm/s, centidegrees and quaternions. Positions go through the
WGS-84 mapping of `kernel.geodesy`.
"""

from __future__ import annotations

import math

from cloverleaf.kernel.geodesy import geodetic_to_ned, ned_to_geodetic


def ned_to_global_e7(north_m: float, east_m: float, home_lat_deg: float, home_lon_deg: float) -> tuple[int, int]:
    lat, lon = ned_to_geodetic(north_m, east_m, home_lat_deg, home_lon_deg)
    return round(lat * 1e7), round(lon * 1e7)


def global_e7_to_ned(lat_e7: int, lon_e7: int, home_lat_deg: float, home_lon_deg: float) -> tuple[float, float]:
    return geodetic_to_ned(lat_e7 / 1e7, lon_e7 / 1e7, home_lat_deg, home_lon_deg)


def m_to_mm(x_m: float) -> int:
    return round(x_m * 1000.0)


def mm_to_m(x_mm: int) -> float:
    return x_mm / 1000.0


def m_s_to_cm_s(v: float) -> int:
    return round(v * 100.0)


def cm_s_to_m_s(v: int) -> float:
    return v / 100.0


def heading_rad_to_cdeg(psi_rad: float) -> int:
    """Heading in [0, 36000) centidegrees, as GLOBAL_POSITION_INT.hdg wants it."""
    return round(math.degrees(psi_rad) * 100.0) % 36000


def cdeg_to_heading_rad(hdg_cdeg: int) -> float:
    return math.radians(hdg_cdeg / 100.0)


def wrap_pi(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


def roll_to_quaternion(roll_rad: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of a pure roll: what SET_ATTITUDE_TARGET carries with type_mask 0xC6."""
    return math.cos(roll_rad / 2.0), math.sin(roll_rad / 2.0), 0.0, 0.0


def quaternion_to_roll(q: tuple[float, float, float, float]) -> float:
    """Euler roll (ZYX convention, as ArduPilot's Quaternion::get_euler_roll)."""
    w, x, y, z = q
    return math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))


def wind_to_mavlink(wind_ne_m_s: tuple[float, float]) -> tuple[float, float]:
    """(direction the wind comes FROM in degrees, speed m/s), as ArduPilot's WIND message."""
    wn, we = wind_ne_m_s
    return math.degrees(math.atan2(-we, -wn)), math.hypot(wn, we)


def wind_from_mavlink(direction_deg: float, speed_m_s: float) -> tuple[float, float]:
    """Air-mass velocity (north, east) from WIND's from-direction and speed."""
    d = math.radians(direction_deg)
    return -speed_m_s * math.cos(d), -speed_m_s * math.sin(d)


def mount_quaternion(tilt_rad: float, pan_rad: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) a stabilised two-axis mount reports in GIMBAL_DEVICE_ATTITUDE_STATUS:
    Euler (roll 0, pitch tilt - 90°, yaw pan), yaw in the vehicle frame, as ArduPilot builds
    it (`Quaternion::from_euler` of the mount's roll, earth-frame pitch and body-frame yaw)."""
    p, y = (tilt_rad - math.pi / 2.0) / 2.0, pan_rad / 2.0
    return math.cos(p) * math.cos(y), -math.sin(p) * math.sin(y), math.sin(p) * math.cos(y), math.cos(p) * math.sin(y)


def quaternion_to_mount(q: tuple[float, float, float, float], yaw_in_earth_frame: bool = False,
                        vehicle_yaw_rad: float = 0.0) -> tuple[float, float] | None:
    """(tilt from nadir, pan from the nose) of a reported mount attitude (ZYX Euler, as
    ArduPilot's `Quaternion::to_euler`); None for a quaternion no attitude has (non-finite,
    or far from unit length; one near it is normalised, float32 rounding is not an attitude).
    At nadir the pan is not in the quaternion (any value may come back)."""
    norm2 = sum(v * v for v in q)
    if not all(math.isfinite(v) for v in q) or abs(norm2 - 1.0) > 0.1:
        return None
    w, x, y, z = (v / math.sqrt(norm2) for v in q)
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - x * z))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    if yaw_in_earth_frame:
        yaw -= vehicle_yaw_rad
    return pitch + math.pi / 2.0, wrap_pi(yaw)
