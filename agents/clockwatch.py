"""Does this agent's clock agree with its peers'? (The team's time base: `kernel.clock`.)

Every plan carries its sender's host time at publication (`sent_unix_s`) and starts at
its sender's mission time. On receipt an agent compares:

- host clocks: our time now less the plan's send time is the mesh latency (milliseconds
  on a LAN) plus the two hosts' clock difference;
- mission clocks (realtime only; in lockstep mission time is the simulator's): a plan
  cannot start later than our mission time now — a peer whose plans start in our future
  runs its mission clock ahead of ours (a wrong --mission-start, or a GPS-less autopilot).

Either beyond `CLOCK_TOLERANCE_S` (0.5 s: a 25 m/s aircraft moves 12 m, a tenth of a
footprint) is reported once per peer and kind — log, event log and status note — and
again if it recovers. What is needed: hosts disciplined by NTP/chrony (or PTP) to well
under 0.1 s, and autopilots with a GPS time fix (SYSTEM_TIME), or `--time-source host`.
"""

from __future__ import annotations

import logging

from cloverleaf.kernel.clock import CLOCK_TOLERANCE_S
from cloverleaf.kernel.eventlog import EventLog

log = logging.getLogger(__name__)


class ClockWatch:
    def __init__(self, vehicle_id: str, event_log: EventLog, tolerance_s: float = CLOCK_TOLERANCE_S) -> None:
        self.vehicle_id, self.log, self.tolerance_s = vehicle_id, event_log, tolerance_s
        self.off: dict[tuple[str, str], float] = {}  # (peer, "host"|"mission") -> offset while beyond tolerance
        self.reports = 0

    def check(self, peer: str, kind: str, offset_s: float) -> None:
        key, bad = (peer, kind), abs(offset_s) > self.tolerance_s
        if bad and key not in self.off:
            self.off[key] = offset_s
            self.reports += 1
            log.warning("%s: %s's %s clock disagrees with ours by %+.2f s (tolerance %.1f s; or its plans arrive "
                        "that late)", self.vehicle_id, peer, kind, offset_s, self.tolerance_s)
            self.log.write("clock_disagrees", peer=peer, clock=kind, offset_s=round(offset_s, 3))
        elif not bad and key in self.off:
            del self.off[key]
            log.info("%s: %s's %s clock agrees again (%+.2f s)", self.vehicle_id, peer, kind, offset_s)
            self.log.write("clock_agrees", peer=peer, clock=kind, offset_s=round(offset_s, 3))

    def note(self) -> str:
        if not self.off:
            return ""
        return "clock disagrees: " + ", ".join(f"{p} {k} {o:+.1f} s" for (p, k), o in sorted(self.off.items()))
