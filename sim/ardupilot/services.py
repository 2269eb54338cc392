"""A simulated ArduPlane's parameter and mission protocols, and time sync: what ground
stations and MAVSDK ask of any autopilot before they fly it.

Mixed into `sim.ardupilot.endpoint.MavlinkEndpoint`. Parameters are a small table of
ArduPlane names whose values come from the vehicle's limits (sent as REAL32, cast as
ArduPilot encodes them); a PARAM_SET is stored and echoed but changes nothing else. The
vehicle has no stored mission (MISSION_COUNT 0: it flies GUIDED only).
"""

from __future__ import annotations

import math
import time
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from cloverleaf.protocol.mavlink.modes import MODES

M = mavlink2


def default_params(sysid: int, limits: Any, loiter_radius_m: float) -> dict[str, float]:
    return {
        "SYSID_THISMAV": float(sysid),
        "SYSID_MYGCS": 255.0,
        "FS_GCS_ENABL": 1.0,
        "AIRSPEED_MIN": float(limits.speed_min_m_s),
        "AIRSPEED_MAX": float(limits.speed_max_m_s),
        "AIRSPEED_CRUISE": float(0.5 * (limits.speed_min_m_s + limits.speed_max_m_s)),
        "ROLL_LIMIT_DEG": float(math.degrees(limits.bank_max_rad)),
        "WP_LOITER_RAD": float(loiter_radius_m),
        "INITIAL_MODE": float(MODES["FBWA"]),
    }


class ServiceHandling:
    autopilot: Any
    mav: Any
    sysid: int

    def _send(self, msg: Any, to: tuple[str, int] | None = None) -> None:
        raise NotImplementedError

    @property
    def params(self) -> dict[str, float]:
        table: dict[str, float] | None = getattr(self, "_params", None)
        if table is None:
            table = default_params(self.sysid, self.autopilot.limits, self.autopilot.loop.loiter_radius_m)
            self._params = table
        return table

    def _param_value(self, name: str, addr: tuple[str, int]) -> None:
        names = list(self.params)
        self._send(self.mav.param_value_encode(name.encode(), self.params[name], M.MAV_PARAM_TYPE_REAL32,
                                               len(names), names.index(name)), addr)

    def service(self, kind: str, msg: Any, addr: tuple[str, int]) -> bool:
        """Handle a parameter, mission or time-sync message; False if it is none of those."""
        if kind == "PARAM_REQUEST_LIST":
            for name in self.params:
                self._param_value(name, addr)
        elif kind == "PARAM_REQUEST_READ":
            names = list(self.params)
            name = msg.param_id if msg.param_index < 0 else (names[msg.param_index]
                                                             if msg.param_index < len(names) else "")
            if name in self.params:
                self._param_value(name, addr)  # an unknown name goes unanswered, as on ArduPilot
        elif kind == "PARAM_SET":
            if msg.param_id in self.params and math.isfinite(msg.param_value):
                self.params[msg.param_id] = float(msg.param_value)
                self._param_value(msg.param_id, addr)
        elif kind == "MISSION_REQUEST_LIST":
            self._send(self.mav.mission_count_encode(msg.get_srcSystem(), msg.get_srcComponent(), 0,
                                                     msg.mission_type), addr)
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._send(self.mav.mission_ack_encode(msg.get_srcSystem(), msg.get_srcComponent(),
                                                   M.MAV_MISSION_INVALID_SEQUENCE, msg.mission_type), addr)
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:  # a request: answer with our clock
                self._send(self.mav.timesync_encode(time.monotonic_ns(), msg.ts1), addr)
        else:
            return False
        return True
