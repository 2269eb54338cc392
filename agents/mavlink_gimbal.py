"""The bridge's gimbal: it points the autopilot's mount at the agent's target estimate, reads
the mount's limits from the autopilot's parameters and reads back the attitude it reports.

What ArduPlane accepts (docs/mavlink.md §1, checked in ArduPilot's GCS_Common.cpp and AP_Mount):
- the ROI as MAV_CMD_DO_SET_ROI_LOCATION in a COMMAND_INT (`handle_command_do_set_roi_location`;
  as COMMAND_LONG the location would be float32 degrees, ~0.5 m), frame
  GLOBAL_RELATIVE_ALT_INT, param1 0 (the primary mount), the target on the ground (0 m above
  home); confirmed by its COMMAND_ACK like every command (`agents.mavlink_commands`). The
  mount then aims itself every loop as the aircraft moves (`AP_Mount_Backend::
  get_angle_target_to_location`), so the ROI is sent only when the estimate moved
  `ROI_MOVE_M`, at most every `ROI_MIN_S`, and again every `ROI_REFRESH_S` (a ground station
  may have taken the mount meanwhile). The estimate is the plan's aim (the target its agent
  watches, with its velocity: `Plan.aim`), else the hold point; between plans it is carried
  forward by its velocity (at most 5 s), so a moving target is not left behind.
- an ROI beyond the fence radius is not sent (ArduPilot would take it: it has no such check):
  counted (`roi_refused`) and said once.
- MNT1_TYPE, MNT1_PITCH_MIN/MAX and MNT1_YAW_MIN/MAX (AP_Mount_Params.cpp, whole degrees) by
  PARAM_REQUEST_READ, as `agents.mavlink_params` reads the flight limits: MNT1_TYPE 0 (or
  no answer: not every build has a mount) means no mount — ArduPlane would still ACCEPT the
  ROI and point nothing, so the bridge sends none and says so. The limits are logged as
  the reach of the camera (tilt = pitch + 90°).
- the gimbal manager's primary control (gimbal protocol v2): before its first ROI the bridge
  takes it (MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, param1/2 -2: "the sender") and asks for
  GIMBAL_MANAGER_STATUS every `STATUS_EVERY_S`. ArduPilot only records who has control
  (`handle_command_do_gimbal_manager_configure`) and obeys the last pointing command from
  anyone, so a ground station that takes control (QGroundControl does, before it points)
  would otherwise lose the camera to the bridge's next ROI within `ROI_REFRESH_S`: while the
  status names another controller the bridge sends no ROI, counts it (`gimbal_yielded`)
  and says so; when control is released (0/0) it takes it again and points. A ground
  station's ROI or DO_SET_ROI_NONE without taking control is overridden by the next ROI, as
  before (nothing on the link says someone else pointed the mount).
- GIMBAL_DEVICE_ATTITUDE_STATUS (ArduPlane's EXTRA3 group; asked for at the telemetry rate
  once a mount is known): its quaternion (roll, earth-frame pitch, yaw in the vehicle frame
  unless the YAW_IN_EARTH_FRAME flag says otherwise) gives the tilt and pan the camera has.
  A report with a NaN or non-unit quaternion, of another mount (gimbal_device_id 2..6), or
  with contradictory frame flags is dropped and counted (`gimbal_bad`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

from cloverleaf.kernel.config import Fence
from cloverleaf.protocol.mavlink.connection import M
from cloverleaf.protocol.mavlink.units import ned_to_global_e7, quaternion_to_mount

log = logging.getLogger(__name__)

ROI_MOVE_M = 3.0
ROI_MIN_S = 0.5
ROI_REFRESH_S = 5.0
REPORT_STALE_S = 3.0  # a mount that reports nothing for this long is said
PARAMS = ("MNT1_TYPE", "MNT1_PITCH_MIN", "MNT1_PITCH_MAX", "MNT1_YAW_MIN", "MNT1_YAW_MAX")
ASK_EVERY_S = (1.0, 10.0)  # until MNT1_TYPE answers (ten times), then every param refresh
# MAVLink 2 only, so not in the MAVLink 1 dialect `M` is bound to before a link upgrades itself
MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS = 285
MSG_ID_GIMBAL_MANAGER_STATUS = 281
CMD_DO_GIMBAL_MANAGER_CONFIGURE = 1001
STATUS_EVERY_S = 1.0
GIMBAL_DEVICE_FLAGS_YAW_LOCK = 16
GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME = 32
GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME = 64
PRIMARY_DEVICE_ID = 1  # ArduPilot reports mount instance i as gimbal_device_id i + 1


@dataclass(frozen=True)
class GimbalReport:
    t_wall: float  # monotonic time of receipt
    time_boot_ms: int
    tilt_rad: float
    pan_rad: float


class GimbalPointer:
    def __init__(self, vehicle_id: str, commands: Any, home_lat_deg: float, home_lon_deg: float, fence: Fence,
                 telemetry_hz: float, refresh_s: float = 10.0, own_ids: tuple[int, int] = (0, 0)) -> None:
        self.vehicle_id, self.commands, self.fence = vehicle_id, commands, fence
        self.own_ids = own_ids  # the bridge's (system, component): the controller it claims to be
        self.home = (home_lat_deg, home_lon_deg)
        self.telemetry_hz, self.refresh_s = telemetry_hz, refresh_s
        self.values: dict[str, float] = {}
        self._asked_at: float | None = None
        self._asked = 0
        self.stream_asked = False
        self._estimate: tuple[float, float, float] | None = None  # (mission t, north, east)
        self._velocity = (0.0, 0.0)
        self._sent: tuple[float, float, float] | None = None  # (monotonic, north, east) of the last ROI
        self.report: GimbalReport | None = None
        self.roi_sent = self.roi_refused = self.reports = self.bad = self.yielded = 0
        self.claimed = False  # primary control asked for (again after a release or a reboot)
        self.controller: tuple[int, int] | None = None  # another controller that has the camera
        self._said: set[str] = set()

    # -- the autopilot's mount parameters --------------------------------------------
    @property
    def has_mount(self) -> bool | None:
        """True/False once MNT1_TYPE has answered; None before (or on a build without a mount)."""
        kind = self.values.get("MNT1_TYPE")
        return None if kind is None else kind != 0

    def ask(self, mav: Any, now: float) -> None:
        every = ASK_EVERY_S[0] if "MNT1_TYPE" not in self.values and self._asked < 10 else self.refresh_s
        if self._asked_at is not None and now - self._asked_at < every:
            return
        self._asked_at, self._asked = now, self._asked + 1
        for name in PARAMS:
            mav.send("param_request_read_send", mav.peer[0], mav.peer[1], name.encode(), -1)

    def on_param(self, name: str, value: float) -> bool:
        if name not in PARAMS:
            return False
        if not math.isfinite(value):
            self.bad += 1
            return True
        if self.values.get(name) != value:
            self.values[name] = value
            if name == "MNT1_TYPE":
                self._say_once(f"type{value:g}", logging.INFO if value else logging.WARNING,
                               "%s: the autopilot's mount: MNT1_TYPE %g%s", value,
                               "" if value else " (none): not pointing the camera")
            elif all(n in self.values for n in PARAMS[1:]):
                v = self.values
                if self.limits_wrong():
                    log.warning("%s: the autopilot's mount limits are the wrong way round (MNT1_PITCH %g..%g, "
                                "MNT1_YAW %g..%g): ArduPilot then clamps each angle to one end", self.vehicle_id,
                                v["MNT1_PITCH_MIN"], v["MNT1_PITCH_MAX"], v["MNT1_YAW_MIN"], v["MNT1_YAW_MAX"])
                log.info("%s: the mount's reach from the autopilot: tilt %.0f°..%.0f° from nadir (MNT1_PITCH %g..%g),"
                         " pan %g°..%g° (MNT1_YAW)", self.vehicle_id, v["MNT1_PITCH_MIN"] + 90,
                         v["MNT1_PITCH_MAX"] + 90, v["MNT1_PITCH_MIN"], v["MNT1_PITCH_MAX"], v["MNT1_YAW_MIN"],
                         v["MNT1_YAW_MAX"])
        return True

    def limits_wrong(self) -> bool:
        """MNT1_PITCH_MIN above MNT1_PITCH_MAX, or MNT1_YAW_MIN above MNT1_YAW_MAX (a ground
        station's PARAM_SET may do it mid-flight)."""
        v = self.values
        if not all(n in v for n in PARAMS[1:]):
            return False
        return v["MNT1_PITCH_MIN"] > v["MNT1_PITCH_MAX"] or v["MNT1_YAW_MIN"] > v["MNT1_YAW_MAX"]

    def tilt_max_rad(self) -> float | None:
        """The reach the autopilot allows (MNT1_PITCH_MAX + 90°), if known."""
        p = self.values.get("MNT1_PITCH_MAX")
        return None if p is None else math.radians(p + 90.0)

    # -- pointing ---------------------------------------------------------------------
    def estimate(self, t_s: float, target_ne: tuple[float, float] | None,
                 aim: tuple[float, float, float, float] | None = None) -> None:
        """The agent's target estimate at mission time t_s, with each plan: the plan's aim
        (position and velocity of the target its camera watches) if it carries one, else the
        hold point, whose velocity is then that of the last two."""
        if aim is not None and all(math.isfinite(v) for v in aim):
            self._estimate, self._velocity = (t_s, aim[0], aim[1]), (aim[2], aim[3])
            return
        if target_ne is None or not all(math.isfinite(v) for v in target_ne):
            return
        last = self._estimate
        if last is not None and 0.0 < t_s - last[0] <= 10.0:
            dt = t_s - last[0]
            self._velocity = ((target_ne[0] - last[1]) / dt, (target_ne[1] - last[2]) / dt)
        elif last is None or t_s - last[0] > 10.0:
            self._velocity = (0.0, 0.0)
        self._estimate = (t_s, float(target_ne[0]), float(target_ne[1]))

    def point(self, t_s: float | None, now: float, commanding: bool) -> None:
        """Send the ROI if it is due (called from the reader loop, and with each plan)."""
        if self._estimate is None or t_s is None or not commanding or not self.has_mount:
            return
        if not self.stream_asked:
            self.stream_asked = True
            self.commands.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS,
                                       1e6 / self.telemetry_hz)
            self.commands.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, MSG_ID_GIMBAL_MANAGER_STATUS,
                                       1e6 * STATUS_EVERY_S)
        if self.controller is not None:
            return  # a ground station has the camera (on_manager_status)
        if not self.claimed:
            self.claimed = True
            self.commands.command_long(CMD_DO_GIMBAL_MANAGER_CONFIGURE, -2, -2, -1)
        t0, n0, e0 = self._estimate
        ahead = min(max(t_s - t0, 0.0), 5.0)  # carried forward at most 5 s
        north, east = n0 + self._velocity[0] * ahead, e0 + self._velocity[1] * ahead
        sent = self._sent
        if sent is not None:
            since, moved = now - sent[0], math.hypot(north - sent[1], east - sent[2])
            if since < ROI_MIN_S or (moved < ROI_MOVE_M and since < ROI_REFRESH_S):
                return
        if math.hypot(north, east) > self.fence.radius_m:
            self.roi_refused += 1
            self._sent = (now, north, east)  # (not again before ROI_MIN_S)
            self._say_once("far", logging.ERROR, "%s: not pointing the camera at %.0f m from home: beyond the fence "
                           "radius %.0f m", math.hypot(north, east), self.fence.radius_m)
            return
        lat, lon = ned_to_global_e7(north, east, *self.home)
        self.commands.command_int(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0,
                                  lat, lon, 0.0)
        self.roi_sent += 1
        self._sent = (now, north, east)

    def forget(self) -> None:
        """The autopilot rebooted: its mount has forgotten the ROI, its stream rates and who
        had control."""
        self.stream_asked, self._sent, self.claimed, self.controller = False, None, False, None

    def on_manager_status(self, msg: Any) -> None:
        """GIMBAL_MANAGER_STATUS of the primary mount: who has primary control."""
        if int(msg.gimbal_device_id) not in (0, PRIMARY_DEVICE_ID):
            return
        who = (int(msg.primary_control_sysid), int(msg.primary_control_compid))
        if who in ((0, 0), self.own_ids):
            if self.controller is not None:
                log.warning("%s: the camera's control released by system %d component %d: pointing it again",
                            self.vehicle_id, *self.controller)
                self.claimed, self._sent = False, None  # take it again, and point at once
            self.controller = None
            return
        if self.controller != who:
            self.yielded += 1
            log.warning("%s: system %d component %d has taken the camera (gimbal manager primary control): "
                        "not pointing it", self.vehicle_id, *who)
        self.controller = who

    # -- what the mount reports -------------------------------------------------------
    def on_status(self, msg: Any, now: float, vehicle_yaw_rad: float | None) -> None:
        """A GIMBAL_DEVICE_ATTITUDE_STATUS from the autopilot (the link keeps only its own
        system and component): the primary mount's (gimbal_device_id 1, or 0 from a sender
        without the extension field), its yaw's frame from the flags as the message defines
        it. Another mount's report, both frame flags at once, an earth-frame yaw before the
        vehicle's is known, or a quaternion no attitude has: dropped and counted."""
        flags = int(msg.flags)
        in_vehicle, in_earth = bool(flags & GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME), \
            bool(flags & GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME)
        earth = in_earth or (not in_vehicle and bool(flags & GIMBAL_DEVICE_FLAGS_YAW_LOCK))  # (the legacy rule)
        q = [float(v) for v in msg.q]
        got = None
        if int(getattr(msg, "gimbal_device_id", 0)) in (0, PRIMARY_DEVICE_ID) and not (in_vehicle and in_earth) \
                and not (earth and vehicle_yaw_rad is None) and len(q) == 4:
            got = quaternion_to_mount((q[0], q[1], q[2], q[3]), earth, vehicle_yaw_rad or 0.0)
        if got is None:
            self.bad += 1
            return
        self.reports += 1
        self.report = GimbalReport(now, int(msg.time_boot_ms), got[0], got[1])

    def note(self, now: float) -> str:
        if self.has_mount is False:
            return "the autopilot has no mount (MNT1_TYPE 0): camera not pointed"
        if self.limits_wrong():
            return "the autopilot's mount limits are the wrong way round (MNT1_PITCH/YAW_MIN > MAX)"
        if self.controller is not None:
            sysid, compid = self.controller
            return f"the camera is controlled by system {sysid} component {compid}: not pointed"
        if self.roi_sent and (self.report is None or now - self.report.t_wall > REPORT_STALE_S):
            return "the mount reports no attitude (GIMBAL_DEVICE_ATTITUDE_STATUS)"
        return ""

    def counts(self) -> tuple[tuple[str, int], ...]:
        """For the status' command counts (only once there is a mount to speak of)."""
        if not self.has_mount and not self.roi_refused:
            return ()
        return (("roi_sent", self.roi_sent), ("roi_refused", self.roi_refused), ("gimbal_reports", self.reports),
                ("gimbal_bad", self.bad), ("gimbal_yielded", self.yielded))

    def _say_once(self, key: str, level: int, fmt: str, *args: object) -> None:
        if key not in self._said:
            self._said.add(key)
            log.log(level, fmt, self.vehicle_id, *args)
