"""What a simulated ArduPlane does with each MAVLink command it is sent.

Mixed into `sim.ardupilot.endpoint.MavlinkEndpoint`, which owns the socket, the streams
and the autopilot. Answers are GCS_Common.cpp's and GCS_Mavlink.cpp's (Plane):
- DO_SET_MODE: a custom mode, FAILED if the mode is not entered (_set_mode_common); the
  SET_MODE message is acked with command 11 (MAVLINK_MSG_ID_SET_MODE, handle_set_mode).
- NAV_RETURN_TO_LAUNCH: RTL. MISSION_START: AUTO. GET_HOME_POSITION: ACCEPTED, HOME_POSITION.
- COMPONENT_ARM_DISARM: arm: ACCEPTED; disarm in flight only forced (param2 21196), else
  FAILED (AP_Arming_Plane::disarm refuses a GCS disarm while flying).
- DO_CHANGE_SPEED: Plane::do_change_speed, FAILED if it changes nothing (an airspeed
  outside [AIRSPEED_MIN, AIRSPEED_MAX], no valid throttle).
- DO_SET_MISSION_CURRENT: ACCEPTED and MISSION_CURRENT, DENIED for an item not stored.
- REQUEST_MESSAGE: ACCEPTED and the message, FAILED for one the vehicle cannot send.
- PREFLIGHT_REBOOT_SHUTDOWN 1: reboot, FAILED while armed ("Disarm before reboot").
- the mount's (ROI, mount control, gimbal manager): `sim.ardupilot.mount_commands`, with a gimbal.
- anything else: UNSUPPORTED, without a STATUSTEXT, as ArduPilot.
A parameter that MAVLink allows to be NaN ("unused": DO_REPOSITION's yaw, which MAVSDK
always sends) is accepted as NaN; only the parameters a command uses must be finite.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from cloverleaf.protocol.mavlink.modes import MODES
from cloverleaf.protocol.mavlink.units import global_e7_to_ned, quaternion_to_roll

M = mavlink2
MODE_NAMES = {v: k for k, v in MODES.items()}
LOGGED = {"SET_ATTITUDE_TARGET", "COMMAND_LONG", "COMMAND_INT", "SET_MODE", "MISSION_ITEM", "MISSION_ITEM_INT"}
FORCE_DISARM = 21196.0  # GCS_MAVLINK::magic_force_disarm_value
BANNER = "ArduPlane V4.5.7 (cloverleaf simulator)"


def command_name(cmd: int) -> str:
    entry = M.enums["MAV_CMD"].get(cmd)
    return entry.name if entry is not None else f"MAV_CMD {cmd}"


class CommandHandling:
    """Command semantics over the endpoint's state (`autopilot`, `home`, `counters`, ...)."""

    autopilot: Any
    home: Any
    counters: Any
    events: Any
    last_attitude_target_ms: int | None
    mav: Any
    defaults_s: dict[int, float]  # what the vehicle can stream (its default intervals)
    _t_s: float
    _x: Any

    def _ack(self, command: int, result: int, src: Any, addr: tuple[str, int], why: str | None = None) -> None:
        raise NotImplementedError

    def _send(self, msg: Any, to: tuple[str, int] | None = None) -> None:
        raise NotImplementedError

    def _statustext(self, text: str, to: tuple[str, int] | None, severity: int = M.MAV_SEVERITY_WARNING) -> None:
        raise NotImplementedError

    def _emit(self, mid: int, to: tuple[str, int] | None = None) -> bool:
        raise NotImplementedError

    def mode_changed(self, by: Any) -> None:
        raise NotImplementedError

    if TYPE_CHECKING:  # the other mixins' (a stub here would shadow them at run time)
        def interval_command(self, cmd: int, p: list[float], msg: Any, addr: tuple[str, int]) -> bool: ...

        def mission_message(self, kind: str, msg: Any, addr: tuple[str, int]) -> bool: ...

        def mount_command(self, cmd: int, p: list[float], frame: int | None, msg: Any,
                          addr: tuple[str, int]) -> bool: ...

    def reboot(self, gps_gone_s: float = 8.0) -> None:
        raise NotImplementedError

    @property
    def mode_name(self) -> str:
        return MODE_NAMES.get(self.autopilot.mode, str(self.autopilot.mode))

    def _relative_alt(self, z: float, frame: int | None) -> float:
        if frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT):
            return float(z) - float(self.home.alt_m)
        return float(z)

    def _dispatch(self, kind: str, msg: Any, addr: tuple[str, int]) -> bool:
        """Handle a command-like message; False if `kind` is none of those."""
        if kind not in LOGGED:
            return False
        if kind.startswith("MISSION_ITEM") and msg.current not in (2, 3):
            return self.mission_message(kind, msg, addr)  # an item of an upload
        name = command_name(msg.command) if kind.startswith("COMMAND") else kind
        self.events.commands.append((round(self._t_s, 3), name, f"{msg.get_srcSystem()}/{msg.get_srcComponent()}"))
        mode = self.autopilot.mode
        if kind == "COMMAND_LONG":
            self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                                        msg.param7], None, msg, addr)
        elif kind == "COMMAND_INT":
            self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z],
                          msg.frame, msg, addr)
        elif kind == "SET_MODE":
            ok = bool(msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
            why = self.autopilot.set_mode(int(msg.custom_mode), self._x) if ok else None
            result = M.MAV_RESULT_DENIED if not ok else M.MAV_RESULT_FAILED if why else M.MAV_RESULT_ACCEPTED
            self._ack(M.MAVLINK_MSG_ID_SET_MODE, result, msg, addr, why)
        elif kind == "SET_ATTITUDE_TARGET":
            self._attitude_target(msg)
        else:
            self._guided_item(msg, addr, integer=kind == "MISSION_ITEM_INT")
        if self.autopilot.mode != mode:
            self.mode_changed(msg)
        return True

    def _command(self, cmd: int, p: list[float], frame: int | None, msg: Any, addr: tuple[str, int]) -> None:
        self.counters.commands += 1
        ap = self.autopilot
        ok, failed = M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_FAILED
        used = {M.MAV_CMD_DO_SET_MODE: (0, 1), M.MAV_CMD_DO_CHANGE_SPEED: (0, 1, 2),
                M.MAV_CMD_SET_MESSAGE_INTERVAL: (0, 1), M.MAV_CMD_GET_MESSAGE_INTERVAL: (0,),
                M.MAV_CMD_REQUEST_MESSAGE: (0,), M.MAV_CMD_DO_REPOSITION: (1, 4, 5),
                M.MAV_CMD_COMPONENT_ARM_DISARM: (0,), M.MAV_CMD_DO_SET_MISSION_CURRENT: (0,)}.get(cmd, ())
        if not all(math.isfinite(float(p[i])) for i in used):
            self._ack(cmd, M.MAV_RESULT_DENIED, msg, addr, "non-finite command parameter")
            return
        if cmd == M.MAV_CMD_DO_SET_MODE:
            if not int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                self._ack(cmd, M.MAV_RESULT_DENIED, msg, addr)
                return
            why = ap.set_mode(int(p[1]), self._x)
            self._ack(cmd, failed if why else ok, msg, addr, why)
        elif cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            ap.set_mode(MODES["RTL"], self._x)
            self._ack(cmd, ok, msg, addr)
        elif cmd == M.MAV_CMD_MISSION_START:
            ap.set_mode(MODES["AUTO"], self._x)
            self._ack(cmd, ok, msg, addr)
        elif cmd == M.MAV_CMD_DO_CHANGE_SPEED:
            self._ack(cmd, ok if self._change_speed(int(p[0]), float(p[1]), float(p[2])) else failed, msg, addr)
        elif self.interval_command(cmd, p, msg, addr):
            pass
        elif cmd == M.MAV_CMD_DO_REPOSITION and frame is None:  # COMMAND_LONG: degrees, relative altitude
            self._reposition([*p[:4], round(p[4] * 1e7), round(p[5] * 1e7), p[6]],
                             M.MAV_FRAME_GLOBAL_RELATIVE_ALT, msg, addr)
        elif cmd == M.MAV_CMD_DO_REPOSITION and frame is not None:
            self._reposition(p, frame, msg, addr)
        elif cmd == M.MAV_CMD_REQUEST_MESSAGE:
            known = int(p[0]) in self.defaults_s
            self._ack(cmd, ok if known else failed, msg, addr)
            if known:
                self._emit(int(p[0]), addr)
        elif cmd == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(cmd, ok, msg, addr)
            self._emit(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, addr)
        elif cmd == M.MAV_CMD_GET_HOME_POSITION:
            self._ack(cmd, ok, msg, addr)
            self._emit(M.MAVLINK_MSG_ID_HOME_POSITION, addr)
        elif cmd == M.MAV_CMD_DO_SEND_BANNER:
            self._ack(cmd, ok, msg, addr)
            self._statustext(BANNER, addr, M.MAV_SEVERITY_INFO)
        elif cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
            self._arm_disarm(p, msg, addr)
        elif cmd == M.MAV_CMD_DO_SET_MISSION_CURRENT:
            done = ap.mission.set_current(int(p[0]))
            self._ack(cmd, ok if done else M.MAV_RESULT_DENIED, msg, addr)
            if done:
                self._emit(M.MAVLINK_MSG_ID_MISSION_CURRENT)
        elif cmd == M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN and p[0] == 1:
            if ap.armed:
                self._ack(cmd, failed, msg, addr, "Disarm before reboot")
            else:
                self._ack(cmd, ok, msg, addr)
                self.reboot(gps_gone_s=0.0)
        elif self.mount_command(cmd, p, frame, msg, addr):  # a gimbal's (sim.ardupilot.mount_commands)
            pass
        else:
            self.counters.unsupported += 1
            self._ack(cmd, M.MAV_RESULT_UNSUPPORTED, msg, addr)

    def _change_speed(self, kind: int, speed: float, throttle_pct: float) -> bool:
        """Plane::do_change_speed: True if it changed something."""
        if kind == M.SPEED_TYPE_AIRSPEED and self.autopilot.change_speed(speed) is None:
            return True
        if kind == M.SPEED_TYPE_GROUNDSPEED:
            return True  # a minimum groundspeed: the simulator has no use for it
        return 0 < throttle_pct <= 100

    def _arm_disarm(self, p: list[float], msg: Any, addr: tuple[str, int]) -> None:
        cmd, ap = M.MAV_CMD_COMPONENT_ARM_DISARM, self.autopilot
        if p[0] not in (0.0, 1.0):
            self._ack(cmd, M.MAV_RESULT_UNSUPPORTED, msg, addr)
            return
        arm = p[0] == 1.0
        flying = ap.alt_m > 1.0
        if arm == ap.armed:
            self._ack(cmd, M.MAV_RESULT_ACCEPTED, msg, addr)
        elif not arm and flying and p[1] != FORCE_DISARM:
            self._ack(cmd, M.MAV_RESULT_FAILED, msg, addr)
        else:
            ap.arm(arm)
            self._ack(cmd, M.MAV_RESULT_ACCEPTED, msg, addr)
            self._statustext("Throttle armed" if arm else "Throttle disarmed", None, M.MAV_SEVERITY_INFO)
            self._emit(M.MAVLINK_MSG_ID_HEARTBEAT)

    def _reposition(self, p: list[float], frame: int, msg: Any, addr: tuple[str, int]) -> None:
        cmd, denied = M.MAV_CMD_DO_REPOSITION, M.MAV_RESULT_DENIED
        if frame not in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                         M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            self._ack(cmd, M.MAV_RESULT_UNSUPPORTED, msg, addr, f"DO_REPOSITION frame {frame} not flown")
            return
        north, east = global_e7_to_ned(int(p[4]), int(p[5]), self.home.lat_deg, self.home.lon_deg)
        if math.hypot(north, east) > 100_000:
            self._ack(cmd, denied, msg, addr, "DO_REPOSITION point more than 100 km away")
            return
        alt = self._relative_alt(p[6], frame) if math.isfinite(float(p[6])) else None
        why = self.autopilot.reposition(north, east, alt, bool(int(p[1]) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE))
        self._ack(cmd, denied if why else M.MAV_RESULT_ACCEPTED, msg, addr, why)

    def _attitude_target(self, msg: Any) -> None:
        # ArduPlane inverts the ignore mask; roll is taken from q when bit 0 or 7 says so.
        mask = (msg.type_mask ^ 0xFF) & 0b10000111
        if not (mask & 0b10000001 or mask == 0b10000000):
            self.counters.unexpected += 1
            return
        q = tuple(float(v) for v in msg.q)
        if not all(math.isfinite(v) for v in q) or abs(sum(v * v for v in q) - 1.0) > 0.1:
            self.counters.unexpected += 1
            return
        if self.autopilot.force_roll(quaternion_to_roll((q[0], q[1], q[2], q[3])), self._t_s) is None:
            self.counters.attitude_targets += 1
            self.last_attitude_target_ms = int(msg.time_boot_ms)

    def _guided_item(self, msg: Any, addr: tuple[str, int], integer: bool) -> None:
        """A mission item with current=2 is ArduPilot's 'fly to this point' in GUIDED; with
        current=3, a change of altitude only (GCS_MAVLINK::handle_mission_item)."""
        if msg.current == 3:
            self.autopilot.guided_alt_m = self._relative_alt(msg.z, msg.frame)
            self._send(self.mav.mission_ack_encode(msg.get_srcSystem(), msg.get_srcComponent(),
                                                   M.MAV_MISSION_ACCEPTED), addr)
            return
        lat_e7, lon_e7 = (msg.x, msg.y) if integer else (int(msg.x * 1e7), int(msg.y * 1e7))
        north, east = global_e7_to_ned(lat_e7, lon_e7, self.home.lat_deg, self.home.lon_deg)
        why = self.autopilot.reposition(north, east, self._relative_alt(msg.z, msg.frame), change_mode=False)
        result = M.MAV_MISSION_ERROR if why else M.MAV_MISSION_ACCEPTED
        if why:
            self._statustext(why, addr)
        self._send(self.mav.mission_ack_encode(msg.get_srcSystem(), msg.get_srcComponent(), result), addr)
