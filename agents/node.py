"""One aircraft's agent process: planner + mesh I/O + clock.

Transport callbacks only enqueue raw bytes; this thread decodes (a malformed message is
counted and dropped), keeps the latest states, target fixes and peer plans, and decides
when to plan:

- lockstep: on the simulator's tick for cycle k. `sequential` waits (bounded) for the
  cycle-k plans of the agents before it in priority order; `consensus` plans round 0 at
  once from the previous cycle's plans, then each later round from the previous round's.
- realtime: on its own schedule in mission time, read from the time stamps of its state
  messages; in `sequential` the agents' schedules are offset by priority, so each sees
  its predecessors' fresh plans. Nothing waits.

A peer whose plan is missing, late or stale simply contributes no coverage.
"""

from __future__ import annotations

import heapq
import logging
import math
import queue
import random
import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from agents.plan import Plan
from agents.planner import PlannerConfig
from agents.runtime import PlanningAgent
from coordinator.schemes import consensus_updates
from protocol.codec import ProtocolError, decode, encode
from protocol.keys import Keys
from protocol.messages import PlanMsg, StateMsg, StatusMsg, TargetMsg, TickMsg
from protocol.transport import Transport

log = logging.getLogger(__name__)

CLOCKS = ("lockstep", "realtime")
DRAIN_BUDGET_S = 0.02  # longest the agent thread reads its inbox before it checks the clock


@dataclass(frozen=True, kw_only=True)
class AgentConfig:
    vehicle_id: str
    mission: str
    team: tuple[str, ...]  # every vehicle, in priority order
    planner: PlannerConfig
    replan_s: float = 2.0
    scheme: str = "sequential"
    consensus_rounds: int = 2
    clock: str = "lockstep"
    peer_wait_s: float = 2.0  # lockstep: longest wall wait for a peer's plan in one round
    stale_after_s: float = 10.0  # a peer plan that started longer ago than this is ignored
    queue_size: int = 10000
    plan_loss: float = 0.0  # fault injection: drop this fraction of received peer plans
    plan_delay_s: float = 0.0  # fault injection: hold every received peer plan this long
    event_log: str | None = None
    targets: tuple[str, ...] = ("tgt1",)  # the mission's target ids; fixes for others are ignored

    @property
    def position(self) -> int:
        return self.team.index(self.vehicle_id)

    @property
    def peers(self) -> tuple[str, ...]:
        return tuple(v for v in self.team if v != self.vehicle_id)


@dataclass
class _Round:
    cycle: int
    t_s: float
    round: int
    since: float  # wall time this round started waiting


class AgentNode:
    """`link` (optional) is the aircraft side: an object with `latest_state()`, `fly(plan)`,
    `hold_position(north_m, east_m)` and `status_note()` — the MAVLink bridge. Without it
    the agent takes its state from the mesh and the simulator flies its plans."""

    def __init__(self, cfg: AgentConfig, transport: Transport, link: object | None = None) -> None:
        if cfg.vehicle_id not in cfg.team:
            raise ValueError(f"{cfg.vehicle_id!r} is not in the team {cfg.team}")
        self.cfg = cfg
        self.keys = Keys(cfg.mission)
        self.transport = transport
        self.agent = PlanningAgent(cfg.vehicle_id, cfg.planner, cfg.replan_s)
        self.inbox: queue.Queue[tuple[str, bytes]] = queue.Queue(maxsize=cfg.queue_size)
        self.stop_event = threading.Event()
        self.seq = 0
        self.dropped = 0
        self.late_peer_plans = 0
        self.state: StateMsg | None = None
        self.tracks: dict[str, TargetMsg] = {}
        self.history: dict[str, deque[PlanMsg]] = {p: deque(maxlen=16) for p in cfg.peers}
        self.pending: _Round | None = None
        self.finished = False
        self.next_plan_t: float | None = None
        self.own_plans: dict[tuple[int, int], Plan] = {}
        self.cycle = 0
        self.link = link
        self._held_at: tuple[float, float] | None = None
        self.alive: set[str] = set()  # peers whose liveliness token is up
        self.events: list[tuple[str, bool, float, float]] = []
        self.injected_losses = 0
        self._delayed: list[tuple[float, int, str, bytes]] = []
        self._rng = random.Random(f"plan-loss-{cfg.vehicle_id}")
        self._last_plan_bytes: bytes | None = None
        from cloverleaf.eventlog import EventLog

        self.log = EventLog(cfg.event_log, cfg.vehicle_id)
        topics = [self.keys.plan(), self.keys.target(), self.keys.tick()]
        if link is None:
            topics.append(self.keys.state(cfg.vehicle_id))
        for expr in topics:
            transport.subscribe(expr, self._enqueue)
        transport.watch_liveliness(self.keys.alive(), self._on_liveliness)
        transport.serve(self.keys.plan(cfg.vehicle_id), lambda: self._last_plan_bytes)
        transport.declare_token(self.keys.alive(cfg.vehicle_id))

    # -- transport thread -----------------------------------------------------------
    def _enqueue(self, key: str, payload: bytes) -> None:
        try:
            self.inbox.put_nowait((key, payload))
        except queue.Full:
            self.dropped += 1

    def _on_liveliness(self, key: str, alive: bool) -> None:
        try:
            self.inbox.put_nowait(("__alive__" + key, b"1" if alive else b"0"))
        except queue.Full:
            self.dropped += 1

    def fetch_latest_plans(self, timeout_s: float = 1.0) -> int:
        """A late joiner asks every peer for its latest plan (their queryables)."""
        got = 0
        for key, payload in self.transport.query(self.keys.plan(), timeout_s):
            self.handle(key, payload)
            got += 1
        return got

    # -- agent thread ---------------------------------------------------------------
    def _next_seq(self) -> int:
        self.seq += 1
        return self.seq

    def publish_status(self, state: str, note: str = "") -> None:
        st = self.agent.stats
        final = state == "final"
        msg = StatusMsg(
            sender=self.cfg.vehicle_id, seq=self._next_seq(), t_s=self.state.t_s if self.state else 0.0,
            state=state, replans=st.replans, failed_solves=st.failed_solves, fallbacks=st.fallbacks,
            dropped_messages=self.dropped, late_peer_plans=self.late_peer_plans, events=tuple(self.events) if final else (),
            solve_ms=np.array(st.solve_times_s) * 1e3 if final else np.zeros(0),
            iterations=np.array(st.iterations, dtype=float) if final else np.zeros(0),
            note=(note or (self.link.status_note() if self.link is not None else ""))[:200],
        )
        self.transport.publish(self.keys.status(self.cfg.vehicle_id), encode(msg))

    def handle(self, key: str, payload: bytes) -> None:
        if key.startswith("__alive__"):
            self._membership(self.keys.last_segment(key[len("__alive__"):]), payload == b"1")
            return
        try:
            msg = decode(payload)
        except ProtocolError as exc:
            self.dropped += 1
            log.debug("dropped malformed message on %s: %s", key, exc)
            return
        if not self._on_its_key(key, msg):
            self.dropped += 1  # a well-formed message on a key that is not its own
            return
        if isinstance(msg, PlanMsg):
            if msg.sender == self.cfg.vehicle_id or msg.sender not in self.cfg.team:
                return
            self.history[msg.sender].append(msg)
            self.log.write("peer_plan", peer=msg.sender, cycle=msg.cycle, round=msg.round, t_s=msg.t_s)
        elif isinstance(msg, StateMsg):
            if msg.vehicle == self.cfg.vehicle_id and (self.state is None or msg.t_s >= self.state.t_s):
                self.state = msg
        elif isinstance(msg, TargetMsg):
            if msg.target not in self.cfg.targets:
                self.dropped += 1
                return
            prev_t = self.tracks.get(msg.target)
            if prev_t is None or msg.t_s >= prev_t.t_s:
                self.tracks[msg.target] = msg
        elif isinstance(msg, TickMsg):
            if msg.final:
                self.finished = True
            elif self.cfg.clock == "lockstep" and (self.pending is None or msg.cycle > self.pending.cycle):
                self.pending = _Round(msg.cycle, msg.t_s, 0, time.monotonic())
                self.cycle = msg.cycle

    def _on_its_key(self, key: str, msg: object) -> bool:
        """Each key carries one message type, and names its subject."""
        k, last = self.keys, self.keys.last_segment(key)
        if isinstance(msg, PlanMsg):
            return key == k.plan(last) and last == msg.sender
        if isinstance(msg, StateMsg):
            return key == k.state(last) and last == msg.vehicle
        if isinstance(msg, TargetMsg):
            return key == k.target(last) and last == msg.target
        if isinstance(msg, TickMsg):
            return key == k.tick()
        return False

    def _membership(self, agent: str, alive: bool) -> None:
        if agent == self.cfg.vehicle_id or agent not in self.cfg.team:
            return
        if alive == (agent in self.alive):
            return
        (self.alive.add if alive else self.alive.discard)(agent)
        t = self.state.t_s if self.state else 0.0
        self.events.append((agent, alive, t, time.time()))
        self.log.write("membership", agent=agent, alive=alive, t_s=t)
        log.info("%s: %s %s the team at t=%.1f s", self.cfg.vehicle_id, agent, "joined" if alive else "left", t)

    def _receive(self, key: str, payload: bytes) -> None:
        """Fault injection on the receiving side of plan messages, then handle."""
        if "/plan/" in key and (self.cfg.plan_loss or self.cfg.plan_delay_s):
            if self._rng.random() < self.cfg.plan_loss:
                self.injected_losses += 1
                return
            if self.cfg.plan_delay_s > 0:
                heapq.heappush(self._delayed, (time.monotonic() + self.cfg.plan_delay_s, len(self._delayed), key,
                                               payload))
                return
        self.handle(key, payload)

    def _release_delayed(self) -> None:
        now = time.monotonic()
        while self._delayed and self._delayed[0][0] <= now:
            _, _, key, payload = heapq.heappop(self._delayed)
            self.handle(key, payload)

    def _has_plan(self, peer: str, cycle: int, round_: int) -> bool:
        return any(m.cycle == cycle and m.round == round_ for m in self.history.get(peer, ()))

    def _peer_plans(self, t0_s: float, cycle: int, round_: int | None) -> list[Plan]:
        """Each peer's plan for (cycle, round) where it has arrived, else its newest plan
        from an earlier cycle (round None: only earlier cycles — a Jacobi round). A plan
        that is stale or already over is ignored: that peer contributes no coverage."""
        plans = []
        for pid in self.cfg.peers:
            if pid not in self.alive:
                continue  # departed (or never came): no coverage from it
            hist = self.history.get(pid, ())
            exact = [m for m in hist if round_ is not None and m.cycle == cycle and m.round == round_]
            older = [m for m in hist if m.cycle < cycle]
            msg = exact[-1] if exact else max(older, key=lambda m: (m.cycle, m.round, m.seq), default=None)
            if msg is None:
                continue
            if t0_s - msg.t_s > self.cfg.stale_after_s or msg.t_nodes_s[-1] <= t0_s:
                self.late_peer_plans += 1
                continue
            plans.append(msg.to_plan())
        return plans[: self.cfg.planner.n_peer_slots]

    def _plan_and_publish(self, t0_s: float, peers: list[Plan], cycle: int, round_: int) -> None:
        assert self.state is not None
        tracks = [self.tracks[t].to_track() for t in self.cfg.targets if t in self.tracks]
        try:
            plan = self.agent.replan(self.state.state, t0_s, tracks, np.asarray(self.state.wind_ne_m_s), peers)
        except (ValueError, RuntimeError) as exc:  # inputs the planner cannot use: never fatal
            log.error("%s t=%.1f s: cannot plan: %s", self.cfg.vehicle_id, t0_s, exc)
            self.log.write("plan_error", t_s=t0_s, error=str(exc))
            return
        fallback = self.agent.last_result is not None and plan is not self.agent.last_result.plan
        self.own_plans[(cycle, round_)] = plan
        if self.link is not None:
            if self.agent.loitering and hasattr(self.link, "loiter"):
                self.link.loiter()
            else:
                self.link.fly(plan)
            self._hold_over(tracks[0].pos_ne_m if tracks else None)
        res = self.agent.last_result
        self.log.write("replan", t_s=t0_s, cycle=cycle, round=round_, success=bool(res and res.success),
                       status=res.status if res else "", solve_ms=round(res.solve_time_s * 1e3, 3) if res else None,
                       fallback=fallback, loiter=self.agent.loitering, peers=len(peers))
        self._publish_plan(plan, cycle, round_, fallback)

    def _hold_over(self, target_ne: tuple[float, float] | None) -> None:
        """Keep the autopilot's guided point over the target: where it loiters if the
        roll stream ever stops."""
        if target_ne is None:
            return
        if self._held_at is None or math.dist(self._held_at, target_ne) > 100.0:
            self.link.hold_position(*target_ne)
            self._held_at = target_ne

    def _publish_plan(self, plan: Plan, cycle: int, round_: int, fallback: bool = False) -> None:
        msg = PlanMsg.from_plan(plan, sender=self.cfg.vehicle_id, seq=self._next_seq(), cycle=cycle, round=round_,
                                fallback=fallback)
        data = encode(msg)
        self._last_plan_bytes = data
        self.transport.publish(self.keys.plan(self.cfg.vehicle_id), data)

    def _have_inputs(self, t_s: float) -> bool:
        return self.state is not None and abs(self.state.t_s - t_s) < 1e-6 and all(t in self.tracks for t in self.cfg.targets)

    def _lockstep_step(self) -> None:
        r = self.pending
        if r is None:
            return
        waited = time.monotonic() - r.since
        if not self._have_inputs(r.t_s):
            if waited > self.cfg.peer_wait_s and self.state is not None and self.tracks:
                log.warning("%s cycle %d: no state for t=%.1f s after %.1f s; using t=%.1f s", self.cfg.vehicle_id,
                            r.cycle, r.t_s, waited, self.state.t_s)
            else:
                return
        sequential = self.cfg.scheme == "sequential"
        if sequential:
            waiting_for = [p for p in self.cfg.team[: self.cfg.position]
                           if p in self.alive and not self._has_plan(p, r.cycle, 0)]
        elif r.round == 0:
            waiting_for = []
        else:
            waiting_for = [p for p in self.cfg.peers if p in self.alive and not self._has_plan(p, r.cycle, r.round - 1)]
        if waiting_for and waited < self.cfg.peer_wait_s:
            return
        if waiting_for:
            log.warning("%s cycle %d round %d: no plan from %s after %.1f s; planning without it",
                        self.cfg.vehicle_id, r.cycle, r.round, ",".join(waiting_for), waited)
        t0 = r.t_s
        if sequential:
            self._plan_and_publish(t0, self._peer_plans(t0, r.cycle, 0), r.cycle, 0)
            self.pending = None
            return
        if r.round == 0:
            self._plan_and_publish(t0, self._peer_plans(t0, r.cycle, None), r.cycle, 0)
        elif consensus_updates(r.round, self.cfg.position):
            self._plan_and_publish(t0, self._peer_plans(t0, r.cycle, r.round - 1), r.cycle, r.round)
        else:
            self._publish_plan(self.own_plans[(r.cycle, r.round - 1)], r.cycle, r.round)
            self.own_plans[(r.cycle, r.round)] = self.own_plans[(r.cycle, r.round - 1)]
        if r.round + 1 >= self.cfg.consensus_rounds:
            self.pending = None
        else:
            self.pending = _Round(r.cycle, r.t_s, r.round + 1, time.monotonic())
        for k in [k for k in self.own_plans if k[0] < r.cycle - 1]:
            del self.own_plans[k]

    def _realtime_step(self) -> None:
        if self.state is None or not all(t in self.tracks for t in self.cfg.targets):
            return
        t = self.state.t_s
        if self.next_plan_t is None:
            offset = self.cfg.position * self.cfg.replan_s / len(self.cfg.team) if self.cfg.scheme == "sequential" else 0.0
            self.next_plan_t = offset + self.cfg.replan_s * math.floor(max(t - offset, 0.0) / self.cfg.replan_s)
        if t + 1e-9 < self.next_plan_t:
            return
        self.cycle += 1
        # every plan a peer has published counts: in realtime nothing is tied to a cycle
        self._plan_and_publish(t, self._peer_plans(t, 1 << 60, None), self.cycle, 0)
        while self.next_plan_t <= t + 1e-9:
            self.next_plan_t += self.cfg.replan_s

    def run(self, max_wall_s: float | None = None) -> None:
        """Serve until the mission's final tick, `stop()`, or `max_wall_s`."""
        start = time.monotonic()
        fetched = self.fetch_latest_plans(0.5)
        if fetched:
            log.info("%s: fetched %d peer plan(s) on joining", self.cfg.vehicle_id, fetched)
        self.log.write("start", fetched_plans=fetched, team=list(self.cfg.team))
        self.publish_status("ready")
        last_status = time.monotonic()
        while not self.stop_event.is_set() and not self.finished:
            if max_wall_s is not None and time.monotonic() - start > max_wall_s:
                break
            try:
                key, payload = self.inbox.get(timeout=0.02)
                self._receive(key, payload)
                # drain what else has arrived before deciding, but never for long: a flood
                # of messages must not starve planning
                deadline = time.monotonic() + DRAIN_BUDGET_S
                while time.monotonic() < deadline:
                    key, payload = self.inbox.get_nowait()
                    self._receive(key, payload)
            except queue.Empty:
                pass
            self._release_delayed()
            if self.link is not None:
                st = self.link.latest_state()
                if st is not None and (self.state is None or st.t_s > self.state.t_s):
                    self.state = st
            if self.cfg.clock == "lockstep":
                self._lockstep_step()
            else:
                self._realtime_step()
            if time.monotonic() - last_status > 1.0:
                self.publish_status("planning" if self.agent.stats.replans else "ready")
                last_status = time.monotonic()
        self.publish_status("final")
        self.log.write("final", replans=self.agent.stats.replans, failed=self.agent.stats.failed_solves,
                       dropped=self.dropped, injected_losses=self.injected_losses)
        self.log.close()

    def stop(self) -> None:
        self.stop_event.set()
