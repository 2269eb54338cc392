"""What a simulated ArduPlane with a gimbal (`sim.ardupilot.mount`) does with the mount's
MAVLink commands, and the gimbal messages it sends.

Mixed into `sim.ardupilot.endpoint.MavlinkEndpoint`. A vehicle without a gimbal (`gimbal`
None) answers every one of these commands UNSUPPORTED and sends none of these messages, as
before. One with a gimbal but MNT1_TYPE 0 at boot (`mount` None) has the mount library and no
backend, as ArduPlane then: an ROI for the primary mount is ACCEPTED and points nothing
(`AP_Mount::set_roi_target` with no backend), the other mount commands are FAILED (`get_primary`
or `mount_device_from_mavlink_gimbal_id` finds none), and no gimbal message is sent.
Each answer is ArduPilot master's (libraries/GCS_MAVLink/GCS_Common.cpp, libraries/AP_Mount/):
- DO_SET_ROI_LOCATION / DO_SET_ROI_NONE (`GCS_MAVLINK::handle_command_do_set_roi_location`):
  param1 (the gimbal device id) infinite: DENIED; a location `location_from_command_t`
  refuses (lat/lon out of range, NaN or |alt| beyond LOCATION_ALT_MAX_M, a frame that is not
  one of the global ones): DENIED. param1 NaN or 0: the primary mount (`handle_command_do_set_
  roi`: ACCEPTED; all-zero lat, lon and alt clears the ROI); otherwise `AP_Mount::handle_
  command_do_set_roi`: a fractional or out-of-range id DENIED, no such mount FAILED. As
  COMMAND_LONG (`try_command_long_as_command_int`): degrees in param5/6 (NaN: 0), the frame
  GLOBAL_RELATIVE_ALT (`mav_frame_for_command_long`). A far ROI is not refused: ArduPilot
  has no such check.
- DO_MOUNT_CONTROL (`AP_Mount_Backend::handle_command_do_mount_control`, mode in param7):
  MAVLINK_TARGETING with |pitch| > 90, |roll| > 180 or |yaw| > 360: FAILED ("Mount: invalid
  angle targets"); GPS_POINT with lat/lon in param1/2 and x = y = 0: FAILED; an unknown mode FAILED.
- DO_MOUNT_CONFIGURE (`AP_Mount::handle_command_do_mount_configure`): a mode NaN, < 0, > 255
  or not a mode: DENIED.
- DO_GIMBAL_MANAGER_PITCHYAW (`AP_Mount::handle_command_do_gimbal_manager_pitchyaw`, device
  id in param7/z): no such device FAILED; RETRACT/NEUTRAL flags; pitch and yaw (degrees) or
  both rates; all four NaN sets the yaw lock; anything else (one angle NaN) FAILED.
- DO_GIMBAL_MANAGER_CONFIGURE: ACCEPTED, the primary control noted (`handle_command_do_
  gimbal_manager_configure`; sysid/compid below -3 or above 255 FAILED).
- GIMBAL_MANAGER_SET_PITCHYAW (a message, no ACK: `handle_gimbal_manager_set_pitchyaw`): in
  radians; both angles and both rates given, or no such device: ignored (counted unexpected).
Messages: GIMBAL_DEVICE_ATTITUDE_STATUS in ArduPlane's EXTRA3 stream group (GCS_Mavlink.cpp
`STREAM_EXTRA3_msgs`, 1 Hz here as WIND and SYSTEM_TIME) — `AP_Mount_Backend::send_gimbal_
device_attitude_status`: target 0/0, flags ROLL_LOCK | PITCH_LOCK | YAW_IN_VEHICLE_FRAME
(| YAW_LOCK when locked), the quaternion of (0, pitch, body yaw), rates and deltas NaN,
gimbal_device_id 1; GIMBAL_MANAGER_INFORMATION and GIMBAL_MANAGER_STATUS on request or
SET_MESSAGE_INTERVAL (no default rate). MOUNT_STATUS is not sent: ArduPilot 4.3 replaced it by
GIMBAL_DEVICE_ATTITUDE_STATUS (`mavlink_id_to_ap_message_id` has no MOUNT_STATUS), so a
REQUEST_MESSAGE for it is FAILED.
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from cloverleaf.protocol.mavlink.units import global_e7_to_ned, mount_quaternion
from cloverleaf.sim.ardupilot import mount as mnt

M = mavlink2
MOUNT_COMMANDS = {M.MAV_CMD_DO_SET_ROI_LOCATION, M.MAV_CMD_DO_SET_ROI_NONE, M.MAV_CMD_DO_MOUNT_CONTROL,
                  M.MAV_CMD_DO_MOUNT_CONFIGURE, M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
                  M.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE}
GIMBAL_INTERVALS_S = {M.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS: 1.0,  # EXTRA3, as WIND
                      M.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION: 0.0,  # on request
                      M.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS: 0.0}
GLOBAL_FRAMES = {M.MAV_FRAME_GLOBAL: "abs", M.MAV_FRAME_GLOBAL_INT: "abs", M.MAV_FRAME_GLOBAL_RELATIVE_ALT: "rel",
                 M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: "rel", M.MAV_FRAME_GLOBAL_TERRAIN_ALT: "rel",
                 M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: "rel"}  # terrain: the simulator's ground is home's
LOCATION_ALT_MAX_M = 83000.0  # Location's altitude is int32 cm with 2^23 headroom (LOCATION_ALT_MAX_M)
DEVICE_ID = 1  # the first mount's gimbal_device_id (instance + 1)
MAX_DEVICE_INDEX = 6  # ids 1..6 are mount instances (AP_CAMERA_MAX_ATTACHED_DEVICE_ID)
GIMBAL_COMPONENT = M.MAV_COMP_ID_GIMBAL  # a MAVLink gimbal's own id also selects it


def _device_ok(device_id: float) -> bool | None:
    """`mount_device_from_mavlink_gimbal_id`: True for our mount, False for none, None for an
    id that is not one (fractional, out of range, non-finite)."""
    if not math.isfinite(device_id) or device_id < 0 or device_id > 255 or device_id != math.floor(device_id):
        return None
    return int(device_id) in (0, DEVICE_ID, GIMBAL_COMPONENT)


class MountHandling:
    gimbal: Any  # kernel.gimbal.Gimbal | None: the vehicle has a gimbal at all
    mount: mnt.MountDevice | None  # its mount backend (None also with MNT1_TYPE 0)
    home: Any
    mav: Any
    counters: Any
    _t_s: float

    def _ack(self, command: int, result: int, src: Any, addr: tuple[str, int], why: str | None = None) -> None:
        raise NotImplementedError

    def _statustext(self, text: str, to: tuple[str, int] | None, severity: int = M.MAV_SEVERITY_WARNING) -> None:
        raise NotImplementedError

    def mount_command(self, cmd: int, p: list[float], frame: int | None, msg: Any, addr: tuple[str, int]) -> bool:
        """Answer a mount command; False if `cmd` is none (or there is no mount: UNSUPPORTED)."""
        if cmd not in MOUNT_COMMANDS or self.gimbal is None:
            return False
        result, why = self._mount_result(cmd, p, frame, msg)
        if result != M.MAV_RESULT_ACCEPTED:
            self.counters.mount_refused += 1
        if why:
            self._statustext(why, addr)
        ack = self.mav.command_ack_encode(cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        self._send(ack, addr)
        return True

    def _send(self, msg: Any, to: tuple[str, int] | None = None) -> None:
        raise NotImplementedError

    def _mount_result(self, cmd: int, p: list[float], frame: int | None, msg: Any) -> tuple[int, str | None]:
        dev = self.mount
        ok, failed, denied = M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_FAILED, M.MAV_RESULT_DENIED
        p = [float(v) for v in p]
        if cmd in (M.MAV_CMD_DO_SET_ROI_LOCATION, M.MAV_CMD_DO_SET_ROI_NONE):
            if math.isinf(p[0]):
                return denied, None
            loc = None
            if cmd == M.MAV_CMD_DO_SET_ROI_LOCATION:
                loc = self._location(p, frame)
                if loc is None:
                    return denied, None
            if not (math.isnan(p[0]) or p[0] == 0.0):
                which = _device_ok(p[0])
                if which is None:
                    return denied, None
                if not which or dev is None:
                    return failed, None
            if dev is None:
                return ok, None  # the primary mount's: none, so nothing points (MNT1_TYPE 0)
            if loc is None or (loc[0] == 0 and loc[1] == 0 and round(p[6] * 100) == 0):  # not `initialised()`
                dev.clear_roi()
            else:
                north, east = global_e7_to_ned(loc[0], loc[1], self.home.lat_deg, self.home.lon_deg)
                dev.set_roi(north, east, loc[2])
            return ok, None
        if dev is None:
            return failed, None  # no backend: `get_primary` / `mount_device_from_mavlink_gimbal_id` find none
        if cmd == M.MAV_CMD_DO_MOUNT_CONTROL:
            return self._mount_control(p, frame)
        if cmd == M.MAV_CMD_DO_MOUNT_CONFIGURE:
            return (ok if math.isfinite(p[0]) and 0 <= p[0] <= 255 and dev.set_mode(math.floor(p[0])) else denied), None
        if cmd == M.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE:
            if not (-3 <= p[0] <= 255 and -3 <= p[1] <= 255):
                return failed, None
            if p[0] == -2:
                dev.control = (msg.get_srcSystem(), msg.get_srcComponent())
            elif p[0] == -3 and dev.control == (msg.get_srcSystem(), msg.get_srcComponent()):
                dev.control = (0, 0)
            elif p[0] >= 0:
                dev.control = (int(p[0]), int(p[1]))
            return ok, None
        # DO_GIMBAL_MANAGER_PITCHYAW
        if not _device_ok(p[6]):
            return failed, None
        flags = int(p[4]) if math.isfinite(p[4]) else 0
        return (ok if self._pitch_yaw(flags, math.radians(p[0]), math.radians(p[1]), p[2], p[3]) else failed), None

    def _location(self, p: list[float], frame: int | None) -> tuple[int, int, float] | None:
        """`location_from_command_t` (COMMAND_LONG converted first): (lat e7, lon e7, m above home)."""
        if frame is None:  # COMMAND_LONG: degrees, NaN as 0, relative altitude
            lat, lon = (0 if math.isnan(v) else round(v * 1e7) for v in p[4:6])
            frame = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
        else:
            lat, lon = int(p[4]), int(p[5])
        z = p[6]
        if abs(lat) > 900_000_000 or abs(lon) > 1_800_000_000 or math.isnan(z) or abs(z) > LOCATION_ALT_MAX_M:
            return None
        kind = GLOBAL_FRAMES.get(int(frame))
        if kind is None:
            return None
        return lat, lon, z - float(self.home.alt_m) if kind == "abs" else z

    def _mount_control(self, p: list[float], frame: int | None) -> tuple[int, str | None]:
        dev = self.mount
        assert dev is not None
        mode = p[6]
        if not math.isfinite(mode) or mode != math.floor(mode):
            return M.MAV_RESULT_FAILED, None
        mode = int(mode)
        if mode in (mnt.RETRACT, mnt.NEUTRAL, mnt.RC_TARGETING, mnt.HOME_LOCATION):
            dev.set_mode(mode)
        elif mode == mnt.MAVLINK_TARGETING:
            pitch, roll, yaw = p[0], p[1], p[2]
            if abs(pitch) > 90 or abs(roll) > 180 or abs(yaw) > 360:
                return M.MAV_RESULT_FAILED, "Mount: invalid angle targets"
            dev.set_angle_target(pitch, yaw, False)
        elif mode == mnt.GPS_POINT:
            x, y = (int(v) if math.isfinite(v) else 0 for v in p[4:6])  # degE7 in x/y (param5/6 as integers)
            if p[0] != 0 and p[1] != 0 and x == 0 and y == 0:
                return M.MAV_RESULT_FAILED, "Mount: GPS_POINT target invalid"
            north, east = global_e7_to_ned(x, y, self.home.lat_deg, self.home.lon_deg)
            dev.set_roi(north, east, float(int(p[3])) if math.isfinite(p[3]) else 0.0)
        else:
            return M.MAV_RESULT_FAILED, None
        return M.MAV_RESULT_ACCEPTED, None

    def _pitch_yaw(self, flags: int, pitch_rad: float, yaw_rad: float, pitch_rate: float, yaw_rate: float) -> bool:
        """The gimbal manager's pitch/yaw (angles in radians, rates in deg/s); False: refused."""
        dev = self.mount
        assert dev is not None
        earth = bool(flags & M.GIMBAL_MANAGER_FLAGS_YAW_LOCK)
        if flags & M.GIMBAL_MANAGER_FLAGS_RETRACT:
            return dev.set_mode(mnt.RETRACT)
        if flags & M.GIMBAL_MANAGER_FLAGS_NEUTRAL:
            return dev.set_mode(mnt.NEUTRAL)
        if not math.isnan(pitch_rad) and not math.isnan(yaw_rad):
            dev.set_angle_target(math.degrees(pitch_rad), math.degrees(yaw_rad), earth)
            return True
        if not math.isnan(pitch_rate) and not math.isnan(yaw_rate):
            dev.set_rate_target(pitch_rate, yaw_rate, earth, self._t_s)
            return True
        if all(math.isnan(v) for v in (pitch_rad, yaw_rad, pitch_rate, yaw_rate)):
            dev.yaw_lock = earth
            return True
        return False

    def mount_message(self, kind: str, msg: Any) -> bool:
        """GIMBAL_MANAGER_SET_PITCHYAW; False for any other message."""
        if kind != "GIMBAL_MANAGER_SET_PITCHYAW":
            return False
        vals = [float(v) for v in (msg.pitch, msg.yaw, msg.pitch_rate, msg.yaw_rate)]
        if self.mount is None or not _device_ok(msg.gimbal_device_id) or not any(math.isnan(v) for v in vals):
            self.counters.unexpected += 1  # no mount, another device, or both angles and rates
            return True
        rates = [math.degrees(v) for v in vals[2:]]
        if not self._pitch_yaw(int(msg.flags), vals[0], vals[1], *rates):
            self.counters.unexpected += 1
        return True

    def gimbal_build(self, mid: int, t_ms: int) -> Any | None:
        """A gimbal message as sent now (None: not a gimbal message, or no mount)."""
        dev = self.mount
        if dev is None or mid not in GIMBAL_INTERVALS_S:
            return None
        if mid == M.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS:
            flags = (M.GIMBAL_DEVICE_FLAGS_ROLL_LOCK | M.GIMBAL_DEVICE_FLAGS_PITCH_LOCK
                     | M.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
                     | (M.GIMBAL_DEVICE_FLAGS_YAW_LOCK if dev.flags_yaw_lock() else 0))
            nan = float("nan")
            return self.mav.gimbal_device_attitude_status_encode(0, 0, t_ms, flags,
                                                                 list(mount_quaternion(dev.tilt_rad, dev.pan_rad)),
                                                                 nan, nan, nan, 0, nan, nan, DEVICE_ID)
        if mid == M.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION:
            caps = sum(getattr(M, f"GIMBAL_MANAGER_CAP_FLAGS_{n}") for n in (
                "HAS_RETRACT", "HAS_NEUTRAL", "HAS_RC_INPUTS", "CAN_POINT_LOCATION_LOCAL", "CAN_POINT_LOCATION_GLOBAL",
                "HAS_PITCH_AXIS", "HAS_PITCH_FOLLOW", "HAS_PITCH_LOCK", "HAS_YAW_AXIS", "HAS_YAW_FOLLOW",
                "HAS_YAW_LOCK"))  # no roll axis (MNT1_ROLL_MIN = MAX): `get_gimbal_manager_capability_flags`
            r = [math.radians(dev.deg(n)) for n in ("ROLL_MIN", "ROLL_MAX", "PITCH_MIN", "PITCH_MAX", "YAW_MIN",
                                                       "YAW_MAX")]
            return self.mav.gimbal_manager_information_encode(t_ms, caps, DEVICE_ID, *r)
        flags = M.GIMBAL_MANAGER_FLAGS_ROLL_LOCK | M.GIMBAL_MANAGER_FLAGS_PITCH_LOCK
        flags |= M.GIMBAL_MANAGER_FLAGS_YAW_LOCK if dev.yaw_lock else 0
        return self.mav.gimbal_manager_status_encode(t_ms, flags, DEVICE_ID, *dev.control, 0, 0)
