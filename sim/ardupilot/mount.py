"""The simulated ArduPlane's mount: a two-axis stabilised gimbal as AP_Mount drives it.

Pure state and rules, no I/O (its MAVLink side is `sim.ardupilot.mount_commands`). What it
follows is AP_Mount_Backend's (libraries/AP_Mount/AP_Mount_Backend.cpp, ArduPilot master):
- modes (MAV_MOUNT_MODE): RETRACT and NEUTRAL point at MNT1_RETRACT_* / MNT1_NEUTRAL_*;
  MAVLINK_TARGETING at an angle target (`set_angle_target`: pitch clamped to
  [MNT1_PITCH_MIN, MNT1_PITCH_MAX], a body-frame yaw wrapped and clamped to [MNT1_YAW_MIN,
  MNT1_YAW_MAX], an earth-frame one held against the vehicle's yaw) or a rate target
  (`set_rate_target`, zeroed 3 s after the last, `_update_mnt_target`); GPS_POINT at the ROI
  (`set_roi_target`; the angles of `get_angle_target_to_location`); HOME_LOCATION at home;
  RC_TARGETING (the default) and SYSID_TARGET hold where they were: the simulator has no RC
  and follows no other system. `clear_roi_target` goes back to MNT1_DEFLT_MODE.
- a NaN angle is constrained to the middle of its limits, as ArduPilot's `constrain_float`
  does (and counts an internal error: `nan_angles` here).
The device moves towards what the mode asks at its own rate (`kernel.gimbal.gimbal_follow`)
within the stricter of its own limits and the MNT1_* ones; its angles are the truth the
coverage is counted from (what GIMBAL_DEVICE_ATTITUDE_STATUS reports).

Angles: tilt from nadir, pan from the nose (`kernel.gimbal`); ArduPilot's mount pitch
(degrees, negative down) is tilt - 90, its body-frame yaw is pan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from cloverleaf.kernel.gimbal import Gimbal, gimbal_aim, gimbal_follow
from cloverleaf.sim.ardupilot.params import INT8, INT16, REAL32, Spec

RETRACT, NEUTRAL, MAVLINK_TARGETING, RC_TARGETING, GPS_POINT, SYSID_TARGET, HOME_LOCATION, WPNEXT_OFFSET = range(8)
MODE_END = 8  # MAV_MOUNT_MODE_ENUM_END: `valid_mode` refuses it and beyond
TYPE_MAVLINK = 6  # MNT1_TYPE 6: a MAVLink gimbal (Gremsy/AVT), which reports its own attitude
RATE_TIMEOUT_S = 3.0  # a rate target not renewed for this long is zero (`_update_mnt_target`)


def mount_specs(g: Gimbal) -> dict[str, Spec]:
    """MNT1_* as AP_Mount_Params declares them (types from AP_Mount_Params.h; defaults
    AP_Mount_Params.cpp's), but for what the scenario's gimbal sets: its pitch and yaw limits
    (whole degrees inside the device's), no roll axis, and a default mode NEUTRAL with the
    neutral angle straight down (ArduPilot: RC_TARGETING and forward; the simulator has no RC)."""
    pitch_max = math.floor(math.degrees(g.tilt_max_rad) - 90.0 + 1e-6)
    yaw_min = max(-180, math.ceil(math.degrees(g.pan_min_rad) - 1e-6))
    yaw_max = min(180, math.floor(math.degrees(g.pan_max_rad) + 1e-6))
    return {
        "MNT1_TYPE": Spec(INT8, TYPE_MAVLINK),
        "MNT1_DEFLT_MODE": Spec(INT8, NEUTRAL),
        "MNT1_RC_RATE": Spec(INT16, 0),
        "MNT1_ROLL_MIN": Spec(INT16, 0),
        "MNT1_ROLL_MAX": Spec(INT16, 0),
        "MNT1_PITCH_MIN": Spec(INT16, -90),
        "MNT1_PITCH_MAX": Spec(INT16, pitch_max),
        "MNT1_YAW_MIN": Spec(INT16, yaw_min),
        "MNT1_YAW_MAX": Spec(INT16, yaw_max),
        "MNT1_RETRACT_X": Spec(REAL32, 0.0), "MNT1_RETRACT_Y": Spec(REAL32, 0.0), "MNT1_RETRACT_Z": Spec(REAL32, 0.0),
        "MNT1_NEUTRAL_X": Spec(REAL32, 0.0), "MNT1_NEUTRAL_Y": Spec(REAL32, -90.0),
        "MNT1_NEUTRAL_Z": Spec(REAL32, 0.0),
    }


def _constrain(v: float, lo: float, hi: float) -> tuple[float, bool]:
    """ArduPilot's constrain_float: NaN becomes the middle (True: it was NaN); below `lo` is
    `lo`, above `hi` is `hi`, tested in that order (limits set the wrong way round, lo > hi,
    give lo or hi, never a value between)."""
    if math.isnan(v):
        return 0.5 * (lo + hi), True
    if v < lo:
        return lo, False
    return (hi if v > hi else v), False


@dataclass
class AngleTarget:
    pitch_deg: float
    yaw_deg: float
    yaw_earth: bool


@dataclass
class MountDevice:
    gimbal: Gimbal  # the device's own limits and rate
    params: Any  # the vehicle's ParamTable (MNT1_* read live: a PARAM_SET takes effect at once)
    tilt_rad: float = 0.0
    pan_rad: float = 0.0
    mode: int = NEUTRAL
    roi: tuple[float, float, float] | None = None  # (north, east, metres above home)
    angle: AngleTarget | None = None
    rate: tuple[float, float, bool, float] | None = None  # (pitch deg/s, yaw deg/s, earth yaw, since s)
    yaw_lock: bool = False
    control: tuple[int, int] = (0, 0)  # the primary control's system and component (GIMBAL_MANAGER_CONFIGURE)
    nan_angles: int = 0
    _t_s: float | None = None

    def __post_init__(self) -> None:
        self.mode = int(self.params["MNT1_DEFLT_MODE"]) if self.valid_mode(self.params["MNT1_DEFLT_MODE"]) else NEUTRAL

    # -- limits -------------------------------------------------------------------
    def deg(self, name: str) -> float:
        return float(self.params[f"MNT1_{name}"])

    def limits(self) -> tuple[Gimbal, float]:
        """The device's limits within the MNT1_* ones, and the smallest tilt they allow."""
        g = self.gimbal
        tilt_max = min(g.tilt_max_rad, max(0.0, math.radians(self.deg("PITCH_MAX") + 90.0)))
        tilt_min = min(tilt_max, max(0.0, math.radians(self.deg("PITCH_MIN") + 90.0)))
        lo, hi = math.radians(self.deg("YAW_MIN")), math.radians(self.deg("YAW_MAX"))
        if lo < hi and hi - lo < 2 * math.pi - 1e-6:
            g = replace(g, pan_min_rad=max(g.pan_min_rad, lo), pan_max_rad=min(g.pan_max_rad, hi))
        return replace(g, tilt_max_rad=tilt_max), tilt_min

    @staticmethod
    def valid_mode(mode: float) -> bool:
        return math.isfinite(mode) and 0 <= mode < MODE_END and mode == int(mode)

    def set_mode(self, mode: float) -> bool:
        if not self.valid_mode(mode):
            return False
        self.mode = int(mode)
        return True

    # -- targets (AP_Mount_Backend) ---------------------------------------------------
    def set_angle_target(self, pitch_deg: float, yaw_deg: float, yaw_earth: bool) -> None:
        pitch, nan_p = _constrain(pitch_deg, self.deg("PITCH_MIN"), self.deg("PITCH_MAX"))
        nan_y = math.isnan(yaw_deg)
        if not yaw_earth:
            yaw = yaw_deg - 360.0 if yaw_deg > 180.0 else yaw_deg
            yaw, nan_y = _constrain(yaw, self.deg("YAW_MIN"), self.deg("YAW_MAX"))
        else:
            yaw = 0.0 if nan_y else yaw_deg
        self.nan_angles += int(nan_p) + int(nan_y)
        self.angle, self.rate = AngleTarget(pitch, yaw, yaw_earth), None
        self.mode = MAVLINK_TARGETING

    def set_rate_target(self, pitch_degs: float, yaw_degs: float, yaw_earth: bool, t_s: float) -> None:
        self.rate, self.mode = (pitch_degs, yaw_degs, yaw_earth, t_s), MAVLINK_TARGETING

    def set_roi(self, north_m: float, east_m: float, alt_m: float) -> None:
        self.roi, self.mode = (north_m, east_m, alt_m), GPS_POINT

    def clear_roi(self) -> None:
        self.roi = None
        if self.mode == GPS_POINT:
            self.set_mode(self.params["MNT1_DEFLT_MODE"])

    # -- motion ---------------------------------------------------------------------
    def wanted(self, pos_ne: np.ndarray, alt_m: float, yaw_rad: float, t_s: float) -> tuple[float, float]:
        """(tilt, pan) the mode asks for now (before limits)."""
        hold = (self.tilt_rad, self.pan_rad)
        if self.mode in (RETRACT, NEUTRAL):
            which = "RETRACT" if self.mode == RETRACT else "NEUTRAL"
            return math.radians(self.deg(f"{which}_Y") + 90.0), math.radians(self.deg(f"{which}_Z"))
        if self.mode in (GPS_POINT, HOME_LOCATION):
            roi = self.roi if self.mode == GPS_POINT else (0.0, 0.0, 0.0)
            if roi is None:
                return hold
            tilt, pan = gimbal_aim(pos_ne, max(alt_m - roi[2], 1e-3), yaw_rad, np.array(roi[:2]),
                                   replace(self.gimbal, tilt_max_rad=math.pi / 2, pan_min_rad=-math.pi,
                                           pan_max_rad=math.pi))
            return float(tilt), float(pan)
        if self.mode == MAVLINK_TARGETING and self.rate is not None:
            p_degs, y_degs, _earth, since = self.rate
            if t_s - since > RATE_TIMEOUT_S or not (math.isfinite(p_degs) and math.isfinite(y_degs)):
                return hold
            dt = t_s - (self._t_s if self._t_s is not None else t_s)
            return self.tilt_rad + math.radians(p_degs) * dt, self.pan_rad + math.radians(y_degs) * dt
        if self.mode == MAVLINK_TARGETING and self.angle is not None:
            a = self.angle
            pan = math.radians(a.yaw_deg) - (yaw_rad if a.yaw_earth else 0.0)
            return math.radians(a.pitch_deg + 90.0), math.atan2(math.sin(pan), math.cos(pan))
        return hold  # RC_TARGETING, SYSID_TARGET: no RC, no other system followed

    def step(self, pos_ne: np.ndarray, alt_m: float, yaw_rad: float, t_s: float) -> None:
        """Move towards what the mode asks, at the device's rate, within the limits."""
        dt = 0.0 if self._t_s is None else max(0.0, t_s - self._t_s)
        want_tilt, want_pan = self.wanted(pos_ne, alt_m, yaw_rad, t_s)
        g, tilt_min = self.limits()
        want_tilt = min(max(want_tilt, tilt_min), g.tilt_max_rad)
        if self._t_s is None:  # power-up: the device starts where its mode points
            self.tilt_rad, self.pan_rad = want_tilt, 0.0
            dt = 1e9
        tilt, pan = gimbal_follow(self.tilt_rad, self.pan_rad, want_tilt, want_pan, dt, g)
        self.tilt_rad, self.pan_rad = max(float(tilt), tilt_min), float(pan)
        self._t_s = t_s

    def flags_yaw_lock(self) -> bool:
        """Whether the reported yaw is locked to the scenery (`get_gimbal_device_flags`)."""
        if self.mode in (GPS_POINT, SYSID_TARGET, HOME_LOCATION):
            return True
        if self.mode == MAVLINK_TARGETING:
            return bool(self.rate[2] if self.rate is not None else self.angle is not None and self.angle.yaw_earth)
        return self.mode == RC_TARGETING and self.yaw_lock
