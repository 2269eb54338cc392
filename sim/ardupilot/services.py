"""A simulated ArduPlane's parameter protocol and time sync: what ground stations and
MAVSDK ask of any autopilot before they fly it (the mission protocol:
`sim.ardupilot.mission_protocol`; stream rates: `sim.ardupilot.streams`).

Mixed into `sim.ardupilot.endpoint.MavlinkEndpoint`. Parameters (`sim.ardupilot.params`)
are sent with their ArduPlane types, integers C-cast to the float field. As
GCS_MAVLINK::handle_param_set: a PARAM_SET of an unknown name or a non-finite value is
ignored without an answer; any other is stored (AP_Param::set_float) and its PARAM_VALUE
goes to every link, so a bridge learns of a change a ground station made; the ones that
bound flight take effect at once (`Autopilot.configure`); SYSID_THISMAV at the next reboot.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from cloverleaf.sim.ardupilot.mount import mount_specs
from cloverleaf.sim.ardupilot.params import ParamTable, specs

M = mavlink2
NO_INDEX = 65535  # param_index of a PARAM_VALUE answering a set (ArduPilot sends -1)


class ServiceHandling:
    autopilot: Any
    mav: Any
    sysid: int

    def _send(self, msg: Any, to: tuple[str, int] | None = None) -> None:
        raise NotImplementedError

    if TYPE_CHECKING:  # TelemetryBuilding's (a stub here would shadow it at run time)
        def boot_ns(self) -> int: ...

    @property
    def params(self) -> ParamTable:
        table: ParamTable | None = getattr(self, "_params", None)
        if table is None:
            gimbal = getattr(self, "gimbal", None)  # a mount's MNT1_* follow the vehicle's own
            table = ParamTable({**specs(self.sysid, self.autopilot.limits, self.autopilot.loop.loiter_radius_m),
                                **(mount_specs(gimbal) if gimbal is not None else {})})
            self._params = table
            self.autopilot.configure(table)
        return table

    def _param_value(self, name: str, to: tuple[str, int] | None, index: int | None = None) -> None:
        p = self.params
        self._send(self.mav.param_value_encode(name.encode(), p[name], p.kind(name), len(p),
                                               p.index(name) if index is None else index), to)

    def set_param(self, name: str, value: float) -> bool:
        """PARAM_SET's effect (also for the simulator's own use); False if ignored."""
        if name not in self.params or not math.isfinite(value):
            return False
        self.params.set(name, float(value))
        self.autopilot.configure(self.params)
        self._param_value(name, None, NO_INDEX)  # to every link
        return True

    def service(self, kind: str, msg: Any, addr: tuple[str, int]) -> bool:
        """Handle a parameter or time-sync message; False if it is none of those."""
        if kind == "PARAM_REQUEST_LIST":
            for name in self.params:
                self._param_value(name, addr)
        elif kind == "PARAM_REQUEST_READ":
            names = self.params.names
            name = msg.param_id if msg.param_index < 0 else (names[msg.param_index]
                                                             if msg.param_index < len(names) else "")
            if name in self.params:
                self._param_value(name, addr)  # an unknown name goes unanswered, as on ArduPilot
        elif kind == "PARAM_SET":
            if msg.param_id in self.params:
                self.set_param(msg.param_id, msg.param_value)
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:  # a request: answer with the boot clock in ns (GCS_MAVLINK::handle_timesync)
                self._send(self.mav.timesync_encode(self.boot_ns(), msg.ts1), addr)
        else:
            return False
        return True
