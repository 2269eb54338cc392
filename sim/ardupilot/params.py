"""The simulated ArduPlane's parameters: ArduPlane 4.5 names, each with the AP_Param type
ArduPlane declares it with, and the rules its PARAM_SET follows. No I/O here.

Types (MAVLink MAV_PARAM_TYPE numbers): as declared in ArduPlane/Parameters.h (Parameters:
SYSID_*, WP_RADIUS, RTL_*, FS_GCS_ENABL, INITIAL_MODE), libraries/AP_Vehicle/AP_FixedWing.h
(AIRSPEED_*, ROLL_LIMIT_DEG, PTCH_LIM_*_DEG, THR_*, TRIM_THROTTLE, WP_LOITER_RAD) and
libraries/AC_Fence (FENCE_ENABLE, FENCE_TYPE), libraries/AP_Arming (ARMING_CHECK). ArduPilot sends integers with the
PARAM_ENCODE_C_CAST convention (AP_Param::cast_to_float: the integer's value as a float),
which the vehicle advertises in AUTOPILOT_VERSION. A set is AP_Param::set_float: an
integer parameter takes the value rounded (0.01 towards the sign, then truncated) and
clamped to its type; @Range is documentation for ground stations, never enforced.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

INT8, INT16, INT32, REAL32 = 2, 4, 6, 9  # MAV_PARAM_TYPE
_BOUNDS = {INT8: (-128, 127), INT16: (-32768, 32767), INT32: (-2**31, 2**31 - 1)}
MANUAL, FBWA = 0, 5  # ArduPlane Mode::Number


@dataclass(frozen=True)
class Spec:
    kind: int  # MAV_PARAM_TYPE
    default: float


def specs(sysid: int, limits: Any, loiter_radius_m: float) -> dict[str, Spec]:
    """The table, in the order PARAM_REQUEST_LIST sends it. Defaults are ArduPlane's, but
    for what the scenario sets (the airframe's limits, the system id, the loiter radius)
    and INITIAL_MODE: FBWA, the mode the simulator's vehicles fly in at start (ArduPlane's
    default is MANUAL; a real aircraft's RC mode switch then decides)."""
    return {
        "SYSID_THISMAV": Spec(INT16, sysid),
        "SYSID_MYGCS": Spec(INT16, 255),
        "FS_GCS_ENABL": Spec(INT8, 1),
        "INITIAL_MODE": Spec(INT8, FBWA),
        "AIRSPEED_MIN": Spec(INT16, math.floor(limits.speed_min_m_s)),  # whole m/s: keep the band's edges inside
        "AIRSPEED_MAX": Spec(INT16, math.ceil(limits.speed_max_m_s)),
        "AIRSPEED_CRUISE": Spec(REAL32, round(0.5 * (limits.speed_min_m_s + limits.speed_max_m_s), 2)),
        "ROLL_LIMIT_DEG": Spec(REAL32, round(math.degrees(limits.bank_max_rad), 4)),
        "PTCH_LIM_MAX_DEG": Spec(REAL32, 20.0),
        "PTCH_LIM_MIN_DEG": Spec(REAL32, -25.0),
        "THR_MAX": Spec(INT8, 100),
        "THR_MIN": Spec(INT8, 0),
        "TRIM_THROTTLE": Spec(INT8, 45),
        "WP_LOITER_RAD": Spec(INT16, round(loiter_radius_m)),
        "WP_RADIUS": Spec(INT16, 90),
        "RTL_RADIUS": Spec(INT16, 0),
        "RTL_ALTITUDE": Spec(REAL32, 100.0),
        "ARMING_CHECK": Spec(INT32, 1),  # AP_Arming::checks_to_perform: all
        "FENCE_ENABLE": Spec(INT8, 0),
        "FENCE_TYPE": Spec(INT8, 4),  # Plane's default: polygon only (AC_FENCE_TYPE_DEFAULT)
    }


def set_float(kind: int, value: float) -> float:
    """AP_Param::set_float: what an integer parameter holds after PARAM_SET `value`."""
    if kind == REAL32:
        return float(value)
    lo, hi = _BOUNDS[kind]
    v = value + (0.01 if value >= 0 else -0.01)
    return float(int(min(max(v, lo), hi)))


class ParamTable:
    """Values by name, in table order; `index` is a parameter's PARAM_VALUE param_index."""

    def __init__(self, table: dict[str, Spec]) -> None:
        self.specs = table
        self.values = {name: float(s.default) for name, s in table.items()}
        self.names = list(table)

    def __contains__(self, name: object) -> bool:
        return name in self.values

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def __setitem__(self, name: str, value: float) -> None:
        self.set(name, value)

    def __iter__(self) -> Any:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def kind(self, name: str) -> int:
        return self.specs[name].kind

    def index(self, name: str) -> int:
        return self.names.index(name)

    def set(self, name: str, value: float) -> bool:
        """Set as ArduPilot does (finite values only); True if the value changed."""
        if name not in self.values or not math.isfinite(value):
            return False
        new = set_float(self.specs[name].kind, value)
        changed = new != self.values[name]
        self.values[name] = new
        return changed
