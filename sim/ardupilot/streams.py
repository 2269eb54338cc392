"""Stream rates of a simulated ArduPlane: SET_MESSAGE_INTERVAL, GET_MESSAGE_INTERVAL and
REQUEST_DATA_STREAM, answered as GCS_Common.cpp does, over the messages the vehicle can
send (`defaults_s`: `telemetry.DEFAULT_INTERVALS_S`, and a mount's messages).

- SET_MESSAGE_INTERVAL (GCS_MAVLINK::set_message_interval): 0 is the default rate (FAILED
  for a message not streamed by default), -1 stops it, any other interval under 1 ms is
  1 ms; a message the vehicle cannot send is FAILED with "No ap_message for mavlink id (N)".
  ArduPilot then sends no faster than 80% of its main loop (set_ap_message_interval) and
  answers ACCEPTED; the simulated autopilot's loop is the simulator's step, so a rate
  beyond it streams at the step rate, ACCEPTED as ArduPilot does, with a STATUSTEXT
  saying the rate it got, and GET_MESSAGE_INTERVAL reports it (a message it cannot send,
  or an id beyond 16 bits: 0 and FAILED, handle_command_get_message_interval).
- REQUEST_DATA_STREAM (handle_request_data_stream): start_stop 1 sets every message of
  the stream group (ArduPlane's SRx_ groups: GCS_Mavlink.cpp STREAM_*_msgs) to the asked
  rate, 0 stops them; ALL sets every group. No answer.
A reboot forgets both (the stream rates are not saved: MAV_OPTIONS bit 2 unset).
"""

from __future__ import annotations

import logging
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

log = logging.getLogger(__name__)
M = mavlink2
GROUPS: dict[int, tuple[int, ...]] = {  # the messages of each MAV_DATA_STREAM this vehicle sends
    M.MAV_DATA_STREAM_RAW_SENSORS: (),
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_GPS_RAW_INT,
                                        M.MAVLINK_MSG_ID_MISSION_CURRENT),
    M.MAV_DATA_STREAM_RC_CHANNELS: (),
    M.MAV_DATA_STREAM_RAW_CONTROLLER: (),
    M.MAV_DATA_STREAM_POSITION: (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE,),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (M.MAVLINK_MSG_ID_WIND, M.MAVLINK_MSG_ID_SYSTEM_TIME,
                               M.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS),
}


def message_name(mid: int) -> str:
    cls = M.mavlink_map.get(mid)
    return cls.msgname if cls is not None else str(mid)


class StreamHandling:
    intervals_s: dict[int, float]
    defaults_s: dict[int, float]  # what the vehicle can stream, at these default intervals
    next_due_s: dict[int, float]
    asked: set[int]
    loop_s: float
    vehicle_id: str
    mav: Any
    _t_s: float

    def _ack(self, command: int, result: int, src: Any, addr: tuple[str, int], why: str | None = None) -> None:
        raise NotImplementedError

    def _send(self, msg: Any, to: tuple[str, int] | None = None) -> None:
        raise NotImplementedError

    def _statustext(self, text: str, to: tuple[str, int] | None, severity: int = M.MAV_SEVERITY_WARNING) -> None:
        raise NotImplementedError

    def _set_interval(self, mid: int, interval_s: float, addr: tuple[str, int] | None) -> None:
        """Stream `mid` every interval_s (0: stop), no faster than the loop."""
        if 0 < interval_s < self.loop_s - 1e-9:
            log.info("%s: %s asked every %.3f s, the loop steps every %.3f s", self.vehicle_id,
                     message_name(mid), interval_s, self.loop_s)
            if addr is not None:
                self._statustext(f"{message_name(mid)[:22]} at {1 / self.loop_s:g}Hz: loop rate", addr,
                                 M.MAV_SEVERITY_INFO)
            interval_s = self.loop_s
        self.intervals_s[mid] = interval_s
        self.next_due_s[mid] = self._t_s
        self.asked.add(mid)

    def interval_command(self, cmd: int, p: list[float], msg: Any, addr: tuple[str, int]) -> bool:
        """SET_/GET_MESSAGE_INTERVAL; False if `cmd` is neither."""
        if cmd not in (M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAV_CMD_GET_MESSAGE_INTERVAL):
            return False  # (before int(): another command's param1 may be infinite)
        mid = int(p[0])
        if cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            interval_us = int(p[1])
            if mid not in self.defaults_s:
                self._statustext(f"No ap_message for mavlink id ({mid})", addr, M.MAV_SEVERITY_INFO)
                self._ack(cmd, M.MAV_RESULT_FAILED, msg, addr)
                return True
            if interval_us == 0 and self.defaults_s[mid] <= 0:
                self._ack(cmd, M.MAV_RESULT_FAILED, msg, addr)  # no default rate to go back to
                return True
            if interval_us == 0:
                interval_s = self.defaults_s[mid]
            elif interval_us == -1:
                interval_s = 0.0
            else:
                interval_s = min(max(interval_us, 1000), 60_000_000) / 1e6
            self._set_interval(mid, interval_s, addr)
            self._ack(cmd, M.MAV_RESULT_ACCEPTED, msg, addr)
        elif cmd == M.MAV_CMD_GET_MESSAGE_INTERVAL:
            if mid not in self.defaults_s:  # beyond 16 bits or not sent: 0 and FAILED, as
                self._send(self.mav.message_interval_encode(mid & 0xFFFF, 0), addr)  # handle_command_get_
                self._ack(cmd, M.MAV_RESULT_FAILED, msg, addr)  # message_interval answers
                return True
            interval = self.intervals_s.get(mid)
            interval_us = 0 if interval is None else (round(interval * 1e6) if interval > 0 else -1)
            self._send(self.mav.message_interval_encode(mid, interval_us), addr)
            self._ack(cmd, M.MAV_RESULT_ACCEPTED, msg, addr)
        else:
            return False
        return True

    def request_data_stream(self, msg: Any) -> None:
        if msg.start_stop not in (0, 1):
            return
        rate_hz = float(msg.req_message_rate) if msg.start_stop == 1 else 0.0
        if msg.req_stream_id == M.MAV_DATA_STREAM_ALL:
            groups = list(GROUPS.values())
        elif msg.req_stream_id in GROUPS:
            groups = [GROUPS[msg.req_stream_id]]
        else:
            return
        for mid in (m for g in groups for m in g if m in self.defaults_s):
            self._set_interval(mid, 1.0 / rate_hz if rate_hz > 0 else 0.0, None)
