"""The envelope an agent plans within: the stricter of the scenario's limits and its
autopilot's own (ROLL_LIMIT_DEG, AIRSPEED_MIN, AIRSPEED_MAX as the bridge read them).

An autopilot refuses or clips what lies beyond its parameters (ArduPlane denies a
DO_CHANGE_SPEED outside [AIRSPEED_MIN, AIRSPEED_MAX] and limits every roll demand to
ROLL_LIMIT_DEG), so a plan beyond them is a plan the aircraft does not fly. With no
autopilot (the mesh link) there is no override and the scenario's limits stand.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

from cloverleaf.kernel.eventlog import EventLog
from cloverleaf.kernel.models import Limits

log = logging.getLogger(__name__)

MIN_BAND_M_S = 1.0  # a speed band narrower than this (parameters that contradict each other) is not used


@dataclass(frozen=True)
class AutopilotLimits:
    """What the autopilot's parameters allow; None where it has not said (yet)."""

    bank_max_rad: float | None = None
    speed_min_m_s: float | None = None
    speed_max_m_s: float | None = None
    # the parameter each value came from (e.g. "ROLL_LIMIT_DEG", or "LIM_ROLL_CD" on ArduPlane < 4.5)
    bank_name: str = ""
    speed_min_name: str = ""
    speed_max_name: str = ""


def stricter(scenario: Limits, ap: AutopilotLimits | None) -> tuple[Limits, str]:
    """The envelope to plan within, and what of it the autopilot set ("" if nothing)."""
    if ap is None:
        return scenario, ""
    said = []
    bank, lo, hi = scenario.bank_max_rad, scenario.speed_min_m_s, scenario.speed_max_m_s
    if ap.bank_max_rad is not None and ap.bank_max_rad < bank:
        bank = ap.bank_max_rad
        said.append(f"bank {math.degrees(bank):.1f}° ({ap.bank_name})")
    new_lo = max(lo, ap.speed_min_m_s) if ap.speed_min_m_s is not None else lo
    new_hi = min(hi, ap.speed_max_m_s) if ap.speed_max_m_s is not None else hi
    if new_hi - new_lo >= MIN_BAND_M_S:
        if new_lo > lo:
            said.append(f"airspeed ≥ {new_lo:.1f} m/s ({ap.speed_min_name})")
        if new_hi < hi:
            said.append(f"airspeed ≤ {new_hi:.1f} m/s ({ap.speed_max_name})")
        lo, hi = new_lo, new_hi
    elif (new_lo, new_hi) != (lo, hi):
        said.append(f"not its airspeed band {new_lo:.1f}–{new_hi:.1f} m/s (too narrow: the scenario's kept)")
    return replace(scenario, bank_max_rad=bank, speed_min_m_s=lo, speed_max_m_s=hi), ", ".join(said)


class EnvelopeWatch:
    """Follows the link's autopilot limits; says so once per change."""

    def __init__(self, vehicle_id: str, scenario: Limits, event_log: EventLog) -> None:
        self.vehicle_id, self.scenario, self.log = vehicle_id, scenario, event_log
        self.said = ""
        self.limits: Limits | None = None  # None: the scenario's (no override)

    def update(self, ap: AutopilotLimits | None, t_s: float) -> Limits | None:
        lim, said = stricter(self.scenario, ap)
        if said != self.said:
            self.said = said
            self.log.write("envelope", t_s=t_s, note=said or "the scenario's limits")
            if said:
                log.warning("%s: planning within the autopilot's limits: %s", self.vehicle_id, said)
            else:
                log.info("%s: planning within the scenario's limits (the autopilot's are no stricter)",
                         self.vehicle_id)
        self.limits = None if lim == self.scenario else lim
        return self.limits
