"""Who flies the vehicle: the agent, or its pilot. A vehicle taken out of the agent's
hands (the pilot or ground station selected another flight mode: the link says it is
released) is not planned for, and the team hears so at once; planning resumes when the
link is engaged again (GUIDED selected again)."""

from __future__ import annotations

import logging

from cloverleaf.agents.link import LinkHealth
from cloverleaf.kernel.eventlog import EventLog

log = logging.getLogger(__name__)


class PilotWatch:
    def __init__(self, vehicle_id: str, event_log: EventLog) -> None:
        self.vehicle_id, self.log = vehicle_id, event_log
        self.released = False
        self.changes: list[tuple[float, bool]] = []

    def update(self, health: LinkHealth, t_s: float) -> bool:
        """Follow the link's health; True if the vehicle was released or engaged again now."""
        if health.released == self.released:
            return False
        self.released = health.released
        self.changes.append((t_s, self.released))
        self.log.write("released" if self.released else "engaged", t_s=t_s, note=health.note)
        if self.released:
            log.warning("%s t=%.1f s: released (%s): not planning until the vehicle is handed back",
                        self.vehicle_id, t_s, health.note)
        else:
            log.info("%s t=%.1f s: engaged again: planning resumes", self.vehicle_id, t_s)
        return True
