"""The autopilot's own limits, read from its parameters: the bank limit and the airspeed band.

ArduPlane 4.5 renamed them: ROLL_LIMIT_DEG (degrees) was LIM_ROLL_CD (centidegrees),
AIRSPEED_MIN / AIRSPEED_MAX (m/s) were ARSPD_FBW_MIN / ARSPD_FBW_MAX; a vehicle has one
name or the other, and an unknown name goes unanswered (GCS_Param.cpp,
`GCS_MAVLINK::handle_param_request_read`), so both are asked for until one answers; the
new name wins if both do. ArduPilot sends PARAM_VALUE to every link when a parameter is
set (`GCS::send_parameter_value`), so a change during flight arrives by itself; because
a broadcast on a lossy radio is not repeated, the known names are also read again every
`refresh_s`. `ask` sends the reads over the bridge's connection.
"""

from __future__ import annotations

import logging
import math
from typing import Any

from cloverleaf.agents.envelope import AutopilotLimits

log = logging.getLogger(__name__)

# name -> (which limit, factor to SI: rad or m/s), newest names first
PARAMS: dict[str, tuple[str, float]] = {
    "ROLL_LIMIT_DEG": ("bank", math.pi / 180.0),
    "LIM_ROLL_CD": ("bank", math.pi / 18000.0),
    "AIRSPEED_MIN": ("min", 1.0),
    "ARSPD_FBW_MIN": ("min", 1.0),
    "AIRSPEED_MAX": ("max", 1.0),
    "ARSPD_FBW_MAX": ("max", 1.0),
}
RETRY_S = 1.0  # until every limit is known, ask this often ...
RETRIES = 10  # ... this many times, then every refresh_s


class ParamLimits:
    def __init__(self, vehicle_id: str, refresh_s: float = 10.0) -> None:
        self.vehicle_id, self.refresh_s = vehicle_id, refresh_s
        self.values: dict[str, float] = {}  # name -> value in the autopilot's units
        self.bad = 0  # PARAM_VALUEs of these names that no aircraft can have (counted, ignored)
        self._asked_at: float | None = None
        self._asked = 0

    def due(self, now: float) -> list[str]:
        """The names to ask for now (PARAM_REQUEST_READ), if any."""
        unknown = {kind for kind, _f in PARAMS.values()} - {PARAMS[n][0] for n in self.values}
        every = RETRY_S if unknown and self._asked < RETRIES else self.refresh_s
        if self._asked_at is not None and now - self._asked_at < every:
            return []
        self._asked_at, self._asked = now, self._asked + 1
        known = [n for n in PARAMS if n in self.values]
        return known + [n for n, (kind, _f) in PARAMS.items() if kind in unknown]

    def ask(self, mav: Any, now: float) -> None:
        """Send the reads that are due over `mav` (a MavConnection), by name."""
        for name in self.due(now):
            mav.send("param_request_read_send", mav.peer[0], mav.peer[1], name.encode(), -1)

    def on_value(self, name: str, value: float) -> bool:
        """A PARAM_VALUE; True if it changed one of the limits."""
        if name not in PARAMS:
            return False
        kind, factor = PARAMS[name]
        si = value * factor
        if not math.isfinite(si) or si <= 0 or (kind == "bank" and si >= math.pi / 2):
            self.bad += 1
            log.warning("%s: ignoring the autopilot's %s = %g: no aircraft flies with that", self.vehicle_id, name,
                        value)
            return False
        if self.values.get(name) == value:
            return False
        before = self.values.get(name)
        self.values[name] = value
        log.info("%s: autopilot parameter %s = %g%s", self.vehicle_id, name, value,
                 "" if before is None else f" (was {before:g})")
        return True

    def limits(self) -> AutopilotLimits | None:
        if not self.values:
            return None
        got: dict[str, tuple[float, str]] = {}
        for name, (kind, factor) in PARAMS.items():  # newest names first: they win
            if name in self.values and kind not in got:
                got[kind] = (self.values[name] * factor, name)
        bank, lo, hi = got.get("bank"), got.get("min"), got.get("max")
        return AutopilotLimits(bank_max_rad=bank[0] if bank else None, speed_min_m_s=lo[0] if lo else None,
                               speed_max_m_s=hi[0] if hi else None, bank_name=bank[1] if bank else "",
                               speed_min_name=lo[1] if lo else "", speed_max_name=hi[1] if hi else "")

    def clamp_roll(self, roll_rad: float) -> float:
        """The last line: no roll command beyond the autopilot's bank limit."""
        ap = self.limits()
        lim = ap.bank_max_rad if ap is not None and ap.bank_max_rad is not None else math.inf
        return max(-lim, min(lim, roll_rad))

    def clamp_speed(self, speed: float, lo: float, hi: float) -> float:
        """Into [lo, hi] and the autopilot's band where it is stricter (ArduPlane denies a
        DO_CHANGE_SPEED outside [AIRSPEED_MIN, AIRSPEED_MAX]:
        `Plane::do_change_speed`, ArduPlane/commands_logic.cpp)."""
        ap = self.limits()
        if ap is not None:
            a_lo, a_hi = max(lo, ap.speed_min_m_s or lo), min(hi, ap.speed_max_m_s or hi)
            if a_lo < a_hi:
                lo, hi = a_lo, a_hi
        return max(lo, min(hi, speed))
