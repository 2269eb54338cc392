"""Which target this aircraft watches: the team's assignment (`coordinator.assignment`),
computed once per cycle from the plans everyone flew last, turned into the planner's
distance pull per target, and logged whenever it changes."""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence

from cloverleaf.coordinator.assignment import TargetAssigner, pull_weights
from cloverleaf.kernel.eventlog import EventLog
from cloverleaf.kernel.plan import Plan, TargetTrack

log = logging.getLogger(__name__)


class TargetWatch:
    def __init__(self, vehicle_id: str, targets: Sequence[str], assigner: TargetAssigner, event_log: EventLog) -> None:
        self.vehicle_id, self.targets, self.assigner, self.log = vehicle_id, tuple(targets), assigner, event_log
        self.assigned: dict[str, int] = {}
        self._cycle: int | None = None

    def pull(self, t0_s: float, tracks: Sequence[TargetTrack], cycle: int, flown: Mapping[str, Plan],
             members: Sequence[str]) -> tuple[float, ...]:
        """The pull for this cycle; `flown` is each member's last plan (the same data every
        agent holds), `members` the aircraft in the team now."""
        if self._cycle != cycle:
            before = dict(self.assigned)
            self.assigned = self.assigner.update(t0_s, flown, tracks, members)
            self._cycle = cycle
            if self.assigned != before:
                names = {a: self.targets[j] for a, j in self.assigned.items()}
                self.log.write("assignment", t_s=t0_s, assigned=names)
                log.info("%s t=%.1f s: watching %s (team: %s)", self.vehicle_id, t0_s, names.get(self.vehicle_id),
                         ", ".join(f"{a}->{t}" for a, t in names.items()))
        return pull_weights(self.assigned.get(self.vehicle_id), len(self.targets))
