"""What an agent knows of the targets: one estimate per target id from the fixes on the
mesh (`kernel.target_filter`), predicted to the planning instant, and the targets it has
lost (no fix for `lost_after_s`): reported once when lost and once when found again.
While a target is lost the planner is given the estimate held still where it was lost,
so the team circles the last estimate (the documented behaviour) until fixes return."""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Sequence

from cloverleaf.kernel.eventlog import EventLog
from cloverleaf.kernel.plan import TargetTrack
from cloverleaf.kernel.search import SearchSettings, TargetStart, search_aim, searching, start_filter
from cloverleaf.kernel.target_filter import FilterSettings, Fix, TargetFilter

log = logging.getLogger(__name__)

Estimates = tuple[tuple[str, tuple[float, float, float, float]], ...]  # id -> (N, E, vN, vE)
Covariances = tuple[tuple[str, tuple[float, float, float]], ...]  # id -> (P_NN, P_NE, P_EE), m^2


class TargetBook:
    def __init__(self, vehicle_id: str, targets: Sequence[str], settings: FilterSettings, event_log: EventLog,
                 starts: Sequence[TargetStart] = (), search: SearchSettings | None = None) -> None:
        """`starts`: what is known of the targets at the start (a cue or a handover fix: camera
        detections only); `search`: plan on search aims (`plan_tracks`), not only estimates."""
        self.vehicle_id, self.ids, self.log = vehicle_id, tuple(targets), event_log
        self.filters = {t: TargetFilter(settings) for t in self.ids}
        for st in starts:
            if st.id in self.filters:
                start_filter(self.filters[st.id], st)
        self.search = search
        self.lost: set[str] = set()
        self.future = 0  # fixes stamped later than now: counted and dropped
        self.searching: set[str] = set()
        # camera detections wait here until the next plan, then are fused in time order: the
        # mesh may deliver two aircraft's detections out of order, and the filter drops a late one
        self.pending: list[tuple[str, Fix]] = []
        self.arrived: dict[tuple[str, int], float] = {}  # (target, aircraft): when it reached the cue
        self.handed_over_s: float | None = None  # when a target last went from searched for to tracked
        self.seqs: deque[int] = deque(maxlen=4096)  # the message seqs of the fixes taken in, newest last

    def fixes_between(self, after_seq: int, before_seq: int) -> int:
        """How many fixes taken in have a message seq between the two (what a tick announced)."""
        return sum(after_seq < s < before_seq for s in self.seqs)

    def add(self, target: str, fix: Fix, now_s: float | None = None, ahead_s: float = 1.0, seq: int = -1) -> bool:
        """Apply a fix; False for a target this mission does not have. A fix stamped more
        than `ahead_s` after `now_s` (when given: the last state's time, which in lockstep is
        the last cycle's) is from no clock of this mission: counted and dropped. `seq`: its
        message's, kept for `fixes_between`."""
        f = self.filters.get(target)
        if f is None:
            return False
        self.seqs.append(seq)
        if now_s is not None and fix.t_s > now_s + ahead_s:
            self.future += 1
            return True
        if self.search is not None:
            self.pending.append((target, fix))
            return True
        f.update(fix)
        return True

    def settle(self) -> None:
        """Fuse the detections waiting, oldest first (ties in a fixed order)."""
        batch, self.pending = sorted(self.pending, key=lambda p: (p[1].t_s, p[1].pos_ne_m, p[0])), []
        for target, fix in batch:
            self.filters[target].update(fix)

    def plan_tracks(self, t_s: float, index: int, n_aircraft: int,
                    own_ne: tuple[float, float] | None = None) -> list[TargetTrack]:
        """What aircraft `index` of `n_aircraft` (at `own_ne`) plans on at t_s: each target's
        estimate, or, while it is to be searched for, this aircraft's search aim
        (`kernel.search`); a cue's sweep starts when the aircraft reaches the cue."""
        if self.search is None:
            return self.tracks(t_s)
        self.settle()
        out = []
        for tid in self.ids:
            f = self.filters[tid]
            if not f.ready():
                continue
            hunt = searching(f, t_s, self.search)
            if hunt != (tid in self.searching):
                (self.searching.add if hunt else self.searching.discard)(tid)
                self.handed_over_s = None if hunt else t_s
                log.info("%s t=%.1f s: target %s: %s", self.vehicle_id, t_s, tid, "searching" if hunt else "tracking")
                self.log.write("target_search" if hunt else "target_track", target=tid, t_s=t_s)
            out.append(search_aim(f, t_s, index, n_aircraft, self.search, self._arrival(tid, index, t_s, own_ne))
                       if hunt else f.track(t_s, False))
        return out

    def handed_over(self, t_s: float) -> bool:
        """Did a target go from searched for to tracked at t_s (the plan's aim jumped)?"""
        return self.handed_over_s is not None and abs(self.handed_over_s - t_s) < 1e-9

    def ready(self) -> bool:
        return all(f.ready() for f in self.filters.values())

    def any_ready(self) -> bool:
        return any(f.ready() for f in self.filters.values())

    def check(self, t_s: float) -> None:
        """Report targets lost or found again at mission time t_s."""
        for tid, f in self.filters.items():
            lost = f.lost(t_s)
            if lost and tid not in self.lost:
                self.lost.add(tid)
                log.warning("%s t=%.1f s: target %s lost (no fix since t=%.1f s): holding over its last estimate",
                            self.vehicle_id, t_s, tid, f.last_fix_s)
                self.log.write("target_lost", target=tid, t_s=t_s, last_fix_s=f.last_fix_s)
            elif not lost and tid in self.lost:
                self.lost.discard(tid)
                log.info("%s t=%.1f s: target %s found again", self.vehicle_id, t_s, tid)
                self.log.write("target_found", target=tid, t_s=t_s)

    def _arrival(self, tid: str, index: int, t_s: float, own_ne: tuple[float, float] | None) -> float | None:
        """When this aircraft reached the cue of a target never seen (now, if it has not yet)."""
        cue = self.filters[tid].cue
        if own_ne is None or cue is None or self.filters[tid].last_fix_s is not None:
            return None
        key = (tid, index)
        margin = self.search.arrive_margin_m if self.search is not None else 0.0
        if key not in self.arrived and math.dist(own_ne, cue[:2]) <= cue[2] + margin:
            self.arrived[key] = t_s
        return self.arrived.get(key, t_s)

    def tracks(self, t_s: float) -> list[TargetTrack]:
        """Every target's estimate for planning at t_s, in the mission's order."""
        self.settle()
        return [self.filters[t].track(t_s) for t in self.ids if self.filters[t].ready()]

    def estimates(self, t_s: float) -> Estimates:
        """Every ready target's estimate at t_s by id: (N, E, vN, vE)."""
        self.settle()
        out = []
        for t in self.ids:
            if self.filters[t].ready():
                tr = self.filters[t].track(t_s)
                n, e = tr.position_at(t_s)
                out.append((t, (float(n), float(e), float(tr.vel_ne_m_s[0]), float(tr.vel_ne_m_s[1]))))
        return tuple(out)

    def covariances(self, t_s: float) -> Covariances:
        """Every ready target's position covariance at t_s by id (a viewer draws its ellipse)."""
        self.settle()
        out = []
        for t in self.ids:
            if self.filters[t].ready():
                _, P = self.filters[t].position_cov(t_s)
                out.append((t, (float(P[0, 0]), float(P[0, 1]), float(P[1, 1]))))
        return tuple(out)

    def note(self) -> str:
        return f"target(s) lost: {', '.join(sorted(self.lost))}" if self.lost else ""

    @property
    def late_fixes(self) -> int:
        return sum(f.late for f in self.filters.values())

    def dropped(self) -> dict[str, int]:
        """Fixes counted and dropped, by why: late, not numbers, outside the gate or cue, from the future."""
        fs = self.filters.values()
        return {"late": self.late_fixes, "invalid": sum(f.invalid for f in fs), "gated": sum(f.gated for f in fs),
                "future": self.future}
