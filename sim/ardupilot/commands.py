"""What a simulated ArduPlane does with each MAVLink command it is sent (GUIDED subset).

Mixed into `sim.ardupilot.endpoint.MavlinkEndpoint`, which owns the socket, the streams
and the autopilot; every command is answered (COMMAND_ACK, MISSION_ACK), and anything it
does not accept is DENIED or UNSUPPORTED with a STATUSTEXT saying why. A parameter that
MAVLink allows to be NaN ("unused": DO_REPOSITION's yaw, which MAVSDK always sends) is
accepted as NaN; only the parameters a command uses must be finite.
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from cloverleaf.protocol.mavlink.modes import MODES
from cloverleaf.protocol.mavlink.units import global_e7_to_ned, quaternion_to_roll
from cloverleaf.sim.ardupilot.telemetry import DEFAULT_INTERVALS_S

M = mavlink2
MODE_NAMES = {v: k for k, v in MODES.items()}
LOGGED = {"SET_ATTITUDE_TARGET", "COMMAND_LONG", "COMMAND_INT", "SET_MODE", "MISSION_ITEM", "MISSION_ITEM_INT"}


def command_name(cmd: int) -> str:
    entry = M.enums["MAV_CMD"].get(cmd)
    return entry.name if entry is not None else f"MAV_CMD {cmd}"


class CommandHandling:
    """Command semantics over the endpoint's state (`autopilot`, `home`, `counters`, ...)."""

    autopilot: Any
    home: Any
    counters: Any
    events: Any
    intervals_s: dict[int, float]
    next_due_s: dict[int, float]
    last_attitude_target_ms: int | None
    mav: Any
    _t_s: float
    _x: Any

    def _ack(self, command: int, result: int, src: Any, addr: tuple[str, int], why: str | None = None) -> None:
        raise NotImplementedError

    def _send(self, msg: Any, to: tuple[str, int] | None = None) -> None:
        raise NotImplementedError

    def _statustext(self, text: str, to: tuple[str, int]) -> None:
        raise NotImplementedError

    def _emit(self, mid: int, to: tuple[str, int] | None = None) -> bool:
        raise NotImplementedError

    def mode_changed(self, by: Any) -> None:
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
            why = self.autopilot.set_mode(int(msg.custom_mode), self._x)
            self._ack(M.MAV_CMD_DO_SET_MODE, M.MAV_RESULT_DENIED if why else M.MAV_RESULT_ACCEPTED, msg, addr, why)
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
        ok, denied, unsupported = M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_DENIED, M.MAV_RESULT_UNSUPPORTED
        used = {M.MAV_CMD_DO_SET_MODE: (1,), M.MAV_CMD_DO_CHANGE_SPEED: (1,), M.MAV_CMD_SET_MESSAGE_INTERVAL: (0, 1),
                M.MAV_CMD_REQUEST_MESSAGE: (0,), M.MAV_CMD_DO_REPOSITION: (1, 4, 5)}.get(cmd, ())
        if not all(math.isfinite(float(p[i])) for i in used):
            self._ack(cmd, denied, msg, addr, "non-finite command parameter")
            return
        if cmd == M.MAV_CMD_DO_SET_MODE:
            why = ap.set_mode(int(p[1]), self._x)
            self._ack(cmd, denied if why else ok, msg, addr, why)
        elif cmd == M.MAV_CMD_DO_CHANGE_SPEED:
            why = ap.change_speed(float(p[1]))
            self._ack(cmd, denied if why else ok, msg, addr, why)
        elif cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            mid, interval_us = int(p[0]), float(p[1])
            if mid not in DEFAULT_INTERVALS_S:  # as ArduPilot: refused, without a warning
                self._ack(cmd, unsupported, msg, addr)
                return
            if interval_us == 0:
                self.intervals_s[mid] = DEFAULT_INTERVALS_S[mid]
            elif interval_us < 0:
                self.intervals_s[mid] = 0.0
            else:
                self.intervals_s[mid] = max(interval_us / 1e6, 0.01)
            self.next_due_s[mid] = self._t_s
            self._ack(cmd, ok, msg, addr)
        elif cmd == M.MAV_CMD_DO_REPOSITION and frame is not None:
            self._reposition(p, frame, msg, addr)
        elif cmd == M.MAV_CMD_REQUEST_MESSAGE and int(p[0]) in DEFAULT_INTERVALS_S:
            self._ack(cmd, ok, msg, addr)
            self._emit(int(p[0]), addr)
        elif cmd == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(cmd, ok, msg, addr)
            self._emit(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, addr)
        else:
            self._ack(cmd, unsupported, msg, addr, f"{command_name(cmd)} not supported")

    def _reposition(self, p: list[float], frame: int, msg: Any, addr: tuple[str, int]) -> None:
        cmd, denied = M.MAV_CMD_DO_REPOSITION, M.MAV_RESULT_DENIED
        if frame not in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                         M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            self._ack(cmd, M.MAV_RESULT_UNSUPPORTED, msg, addr, f"DO_REPOSITION frame {frame} not supported")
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
        """A mission item with current=2 is ArduPilot's 'fly to this point' in GUIDED."""
        if msg.current != 2:
            self.counters.unexpected += 1
            self._send(self.mav.mission_ack_encode(msg.get_srcSystem(), msg.get_srcComponent(),
                                                   M.MAV_MISSION_UNSUPPORTED), addr)
            return
        lat_e7, lon_e7 = (msg.x, msg.y) if integer else (int(msg.x * 1e7), int(msg.y * 1e7))
        north, east = global_e7_to_ned(lat_e7, lon_e7, self.home.lat_deg, self.home.lon_deg)
        why = self.autopilot.reposition(north, east, self._relative_alt(msg.z, msg.frame), change_mode=False)
        result = M.MAV_MISSION_ERROR if why else M.MAV_MISSION_ACCEPTED
        if why:
            self._statustext(why, addr)
        self._send(self.mav.mission_ack_encode(msg.get_srcSystem(), msg.get_srcComponent(), result), addr)
