"""What an agent knows of its peers: who is in the team now (liveliness), and their
recent plans by (cycle, round); which of those plans it plans against."""

from __future__ import annotations

import logging
import time
from collections import Counter, deque

from cloverleaf.kernel.plan import Plan
from cloverleaf.protocol.inbox import Inbox
from cloverleaf.protocol.messages import PlanMsg

log = logging.getLogger(__name__)

Event = tuple[str, bool, float, float]  # (agent, alive, mission t_s, unix wall time)


class PeerBook:
    def __init__(self, vehicle_id: str, team: tuple[str, ...], stale_after_s: float) -> None:
        self.vehicle_id = vehicle_id
        self.peers = tuple(v for v in team if v != vehicle_id)
        self.stale_after_s = stale_after_s
        self.history: dict[str, deque[PlanMsg]] = {p: deque(maxlen=16) for p in self.peers}
        self.alive: set[str] = set()  # peers whose liveliness token is up
        self.released: set[str] = set()  # peers whose vehicle the pilot has taken: not flying plans
        self.released_at: dict[str, float] = {}  # our mission time when each release was heard
        self.contradicted_releases = 0  # releases the peer's own later plans proved false
        self.events: list[Event] = []
        self.late_plans = 0  # plans ignored because they were stale or already over
        self.last_used: list[PlanMsg] = []  # the messages behind the last `plans()`
        self.distrusted: set[tuple[str, int, int, int]] = set()  # (sender, seq, cycle, round) never fused again
        self.poisoned_plans = 0  # peer plans that made a solve fail (and nothing else did)

    def add(self, msg: PlanMsg) -> bool:
        """Keep a peer's plan; False for one that is not a peer's (our own, or a stranger's)."""
        if msg.sender not in self.history:
            return False
        self.history[msg.sender].append(msg)
        heard = self.released_at.get(msg.sender)
        if msg.sender in self.released and heard is not None and msg.t_s > heard:
            # a released agent does not plan: this plan proves the release false (forged, without TLS)
            self.released.discard(msg.sender)
            del self.released_at[msg.sender]
            self.contradicted_releases += 1
            log.warning("%s: peer %s planned at t=%.1f s after its release was heard at t=%.1f s: not released",
                        self.vehicle_id, msg.sender, msg.t_s, heard)
        return True

    def membership(self, agent: str, alive: bool, t_s: float) -> bool:
        """Note a peer joining or leaving; True if that changed the team."""
        if agent not in self.history or alive == (agent in self.alive):
            return False
        (self.alive.add if alive else self.alive.discard)(agent)
        self.events.append((agent, alive, t_s, time.time()))
        return True

    def set_released(self, peer: str, released: bool, now_s: float = 0.0) -> bool:
        """Note a peer's vehicle released by its pilot (or engaged again), heard at our
        mission time `now_s`; True if that changed."""
        if peer not in self.history or released == (peer in self.released):
            return False
        (self.released.add if released else self.released.discard)(peer)
        if released:
            self.released_at[peer] = now_s
        else:
            self.released_at.pop(peer, None)
        log.info("%s: peer %s %s", self.vehicle_id, peer, "released by its pilot" if released else "engaged again")
        return True

    def active(self, peer: str) -> bool:
        """In the team and flying the plans it publishes."""
        return peer in self.alive and peer not in self.released

    def has_plan(self, peer: str, cycle: int, round_: int) -> bool:
        return any(m.cycle == cycle and m.round == round_ for m in self.history.get(peer, ()))

    def missing(self, peers: tuple[str, ...], cycle: int, round_: int | None) -> list[str]:
        """The live ones among `peers` whose plan for (cycle, round_) has not arrived."""
        if round_ is None:
            return []
        return [p for p in peers if self.active(p) and not self.has_plan(p, cycle, round_)]

    def latest_before(self, cycle: int) -> dict[str, Plan]:
        """Each live peer's newest plan from a cycle before `cycle` (what it flew last)."""
        out = {}
        for pid in self.peers:
            older = [m for m in self.history.get(pid, ()) if m.cycle < cycle]
            if self.active(pid) and older:
                out[pid] = max(older, key=lambda m: (m.cycle, m.round, m.seq)).to_plan()
        return out

    def plans(self, t0_s: float, cycle: int, round_: int | None, slots: int) -> list[Plan]:
        """Each live peer's plan for (cycle, round_) where it has arrived, else its newest
        plan from an earlier cycle (round_ None: only earlier cycles, a Jacobi round). A
        plan that is stale or already over is ignored: that peer contributes no coverage."""
        plans, used = [], []
        for pid in self.peers:
            if not self.active(pid):
                continue  # departed, never came, or released: no coverage from it
            hist = [m for m in self.history.get(pid, ()) if _ident(m) not in self.distrusted]
            exact = [m for m in hist if round_ is not None and m.cycle == cycle and m.round == round_]
            older = [m for m in hist if m.cycle < cycle]
            msg = exact[-1] if exact else max(older, key=lambda m: (m.cycle, m.round, m.seq), default=None)
            if msg is None:
                continue
            if t0_s - msg.t_s > self.stale_after_s or msg.t_nodes_s[-1] <= t0_s:
                self.late_plans += 1
                continue
            plans.append(msg.to_plan())
            used.append(msg)
        self.last_used = used[:slots]
        return plans[:slots]

    def refusals(self, *inboxes: object) -> tuple[tuple[str, int], ...]:
        """Every drop by reason: the inboxes' (any that are `Inbox`es) and this book's own."""
        counts: Counter[str] = Counter()
        for inbox in inboxes:
            if isinstance(inbox, Inbox):
                counts.update(inbox.refused)
        if self.contradicted_releases:
            counts["release contradicted by a later plan"] += self.contradicted_releases
        if self.poisoned_plans:
            counts["peer plan made the solve fail"] += self.poisoned_plans
        return tuple(sorted(counts.items()))[:64]

    def distrust_last_used(self, t0_s: float) -> None:
        """The plans of the last `plans()` made a solve fail that succeeds without them."""
        for m in self.last_used:
            self.distrusted.add(_ident(m))
            self.poisoned_plans += 1
            log.warning("%s t=%.1f s: %s's plan of cycle %d made the solve fail: not fused again", self.vehicle_id,
                        t0_s, m.sender, m.cycle)


def _ident(m: PlanMsg) -> tuple[str, int, int, int]:
    return m.sender, m.seq, m.cycle, m.round
