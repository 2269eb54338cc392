"""One aircraft's agent process: planner + mesh I/O + clock + vehicle link.

Transport callbacks only enqueue (`protocol.inbox`); this thread drains, keeps the latest
target fixes and peer plans, takes the vehicle's state from its link, and lets its clock
policy (`agents.clock`) decide when to plan:

- lockstep: on the simulator's tick for cycle k, round by round as the scheme says.
- realtime: on its own schedule in mission time. Nothing waits.

A peer whose plan is missing, late or stale simply contributes no coverage.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from cloverleaf.agents.clock import make_clock
from cloverleaf.agents.clockwatch import ClockWatch
from cloverleaf.agents.config import AgentConfig
from cloverleaf.agents.envelope import EnvelopeWatch
from cloverleaf.agents.faults import PlanFaults
from cloverleaf.agents.link import VehicleLink
from cloverleaf.agents.peers import PeerBook
from cloverleaf.agents.pilot import PilotWatch
from cloverleaf.agents.runtime import PlanningAgent, loiter_plan
from cloverleaf.agents.targets import Covariances, Estimates, TargetBook
from cloverleaf.agents.watch import TargetWatch
from cloverleaf.coordinator import Scheme, make_scheme
from cloverleaf.coordinator.assignment import TargetAssigner
from cloverleaf.kernel.eventlog import EventLog
from cloverleaf.kernel.plan import Plan, TargetTrack, VehicleState
from cloverleaf.protocol.codec import encode
from cloverleaf.protocol.door import Door
from cloverleaf.protocol.inbox import Inbox
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.messages import Message, PlanMsg, StatusMsg, TargetMsg, TickMsg
from cloverleaf.protocol.transport import Transport

log = logging.getLogger(__name__)


class AgentNode:
    """`link` is the aircraft side (`agents.link.VehicleLink`): the mesh-fed simulator link
    or an autopilot bridge; the agent treats both alike."""

    # the simulator's alive/sim token: once seen, its loss means the state source is gone
    # (e.g. killed): the vehicle loiters, and after `cfg.sim_gone_timeout_s` the agent exits
    sim_seen = False
    sim_lost_at: float | None = None  # monotonic
    sim_gone = False  # it exited because of that

    def __init__(self, cfg: AgentConfig, transport: Transport, link: VehicleLink,
                 assigner: TargetAssigner | None = None) -> None:
        if cfg.vehicle_id not in cfg.team:
            raise ValueError(f"{cfg.vehicle_id!r} is not in the team {cfg.team}")
        self.cfg = cfg
        self.scheme: Scheme = make_scheme(cfg.scheme, cfg.consensus_rounds)
        self.clock = make_clock(cfg.clock)
        if not self.scheme.distributed:
            raise ValueError(f"the {cfg.scheme} scheme cannot run in separate agent processes")
        self.keys = Keys(cfg.mission)
        self.log = EventLog(cfg.event_log, cfg.vehicle_id)
        self.transport = transport
        self.link = link
        self.agent = PlanningAgent(cfg.vehicle_id, cfg.planner, cfg.replan_s)
        self.peers = PeerBook(cfg.vehicle_id, cfg.team, cfg.stale_after_s)
        door = Door(cfg.bounds, lambda: self.state.t_s if self.state is not None else None) if cfg.bounds else None
        self.inbox = Inbox(self.keys, self._on_message, self._on_membership, cfg.queue_size, door)
        self.faults = PlanFaults(cfg.vehicle_id, cfg.faults, self.inbox.handle)
        self.stop_event = threading.Event()
        self.seq = 0
        self.state: VehicleState | None = None
        self.targets = TargetBook(cfg.vehicle_id, cfg.targets, cfg.estimation, self.log, cfg.target_starts, cfg.search)
        self.pilot = PilotWatch(cfg.vehicle_id, self.log)  # has the pilot taken the vehicle?
        self.clocks = ClockWatch(cfg.vehicle_id, self.log)  # do our peers' clocks agree with ours?
        self.envelope = EnvelopeWatch(cfg.vehicle_id, cfg.planner.limits, self.log)  # the autopilot's limits?
        self.finished = False
        self.own_plans: dict[tuple[int, int], Plan] = {}
        self._last_plan_bytes: bytes | None = None
        self._estimates: tuple[Estimates, Covariances] = ((), ())
        self._last_plan: Plan | None = None  # the plan last published: what this aircraft flies
        # several targets: who watches which (coordinator.assignment), once per cycle
        self.watch = TargetWatch(cfg.vehicle_id, cfg.targets, assigner, self.log) \
            if assigner is not None and len(cfg.targets) > 1 else None
        self.inbox.listen(transport, self.keys.plan(), self.keys.target(), self.keys.tick(), self.keys.status())
        self.inbox.watch(transport, self.keys.alive())
        transport.serve(self.keys.plan(cfg.vehicle_id), lambda: self._last_plan_bytes)
        transport.declare_token(self.keys.alive(cfg.vehicle_id))

    @property
    def dropped(self) -> int:
        """Every message this agent counted and dropped, its link's included."""
        return self.inbox.dropped + self.link.health().dropped

    def refused(self) -> tuple[tuple[str, int], ...]:
        """What this agent refused, by reason (its inbox, its mesh link's, its peer book)."""
        return self.peers.refusals(self.inbox, getattr(self.link, "inbox", None))

    def fetch_latest_plans(self, timeout_s: float = 1.0) -> int:
        """A late joiner asks every peer for its latest plan (their queryables)."""
        got = 0
        for key, payload in self.transport.query(self.keys.plan(), timeout_s):
            self.inbox.handle(key, payload)
            got += 1
        return got

    # -- intake ---------------------------------------------------------------------
    def _next_seq(self) -> int:
        self.seq += 1
        return self.seq

    def _on_message(self, key: str, msg: Message) -> bool:
        if isinstance(msg, PlanMsg):
            if self.peers.add(msg):
                self.log.write("peer_plan", peer=msg.sender, cycle=msg.cycle, round=msg.round, t_s=msg.t_s)
                if msg.sent_unix_s > 0:
                    self.clocks.check(msg.sender, "host", time.time() - msg.sent_unix_s)
                if self.clock.shares_mission_time and self.state is not None:
                    self.clocks.check(msg.sender, "mission", max(msg.t_s - self.state.t_s, 0.0))
            return True  # our own plan coming back, or a stranger's: ignored, not an error
        if isinstance(msg, TargetMsg):
            now = self.state.t_s if self.cfg.search and self.state else None  # camera: none from the future
            return self.targets.add(msg.target, msg.to_fix(), now, self.cfg.replan_s + 1.0, seq=msg.seq)
        if isinstance(msg, StatusMsg):
            now = self.state.t_s if self.state is not None else 0.0
            if self.peers.set_released(msg.sender, msg.state == "released", now):
                self.log.write("peer_released" if msg.state == "released" else "peer_engaged", peer=msg.sender,
                               t_s=msg.t_s)
            return True
        if isinstance(msg, TickMsg):
            if msg.final:
                self.finished = True
            else:
                self.clock.on_tick(self, msg)
            return True
        return False

    def _on_membership(self, agent: str, alive: bool) -> None:
        if agent == "sim":
            self._on_sim(alive)
            return
        t = self.state.t_s if self.state else 0.0
        if self.peers.membership(agent, alive, t):
            self.log.write("membership", agent=agent, alive=alive, t_s=t)
            log.info("%s: %s %s the team at t=%.1f s", self.cfg.vehicle_id, agent, "joined" if alive else "left", t)

    def _on_sim(self, alive: bool) -> None:
        if alive:
            if self.sim_lost_at is not None:
                log.warning("%s: the simulator is back", self.cfg.vehicle_id)
            self.sim_seen, self.sim_lost_at = True, None
            return
        if not self.sim_seen or self.sim_lost_at is not None or self.finished:
            return
        self.sim_lost_at = time.monotonic()
        log.warning("%s: the simulator is gone; loitering, exiting in %.0f s unless it comes back",
                    self.cfg.vehicle_id, self.cfg.sim_gone_timeout_s)
        self.log.write("sim_gone", t_s=self.state.t_s if self.state else 0.0)
        if self.state is not None and self._last_plan is not None:
            last = self._last_plan
            plan = loiter_plan(np.nan_to_num(self.state.x), self.state.t_s, last.t_s - last.t_s[0],
                               np.asarray(self.state.wind_ne_m_s), self.cfg.planner)
            self.link.loiter(plan, None)

    def _sim_timed_out(self) -> bool:
        if self.sim_lost_at is None or time.monotonic() - self.sim_lost_at < self.cfg.sim_gone_timeout_s:
            return False
        log.error("%s: the simulator has been gone for %.0f s: exiting (status 4)", self.cfg.vehicle_id,
                  self.cfg.sim_gone_timeout_s)
        self.sim_gone = True
        return True

    # -- output ---------------------------------------------------------------------
    def publish_status(self, state: str, note: str = "") -> None:
        st = self.agent.stats
        final = state == "final"
        msg = StatusMsg(
            sender=self.cfg.vehicle_id, seq=self._next_seq(), t_s=self.state.t_s if self.state else 0.0,
            state=state, replans=st.replans, failed_solves=st.failed_solves, fallbacks=st.fallbacks,
            safe_loiters=st.safe_loiters, unconverged=st.unconverged,
            dropped_messages=self.dropped, late_peer_plans=self.peers.late_plans, refused=self.refused(),
            commands=self.link.health().commands,
            events=tuple(self.peers.events) if final else (),
            solve_ms=np.array(st.solve_times_s) * 1e3 if final else np.zeros(0),
            iterations=np.array(st.iterations, dtype=float) if final else np.zeros(0),
            note=(note or "; ".join(n for n in (self.link.health().note, self.targets.note(), self.clocks.note())
                                    if n))[:200],
        )
        self.transport.publish(self.keys.status(self.cfg.vehicle_id), encode(msg))

    def publish_plan(self, plan: Plan, cycle: int, round_: int, fallback: bool = False) -> None:
        est, cov = self._estimates
        msg = PlanMsg.from_plan(plan, sender=self.cfg.vehicle_id, seq=self._next_seq(), cycle=cycle, round=round_,
                                fallback=fallback, sent_unix_s=time.time(), estimates=est, estimate_cov=cov)
        data = encode(msg)
        self._last_plan_bytes = data
        self._last_plan = plan
        self.transport.publish(self.keys.plan(self.cfg.vehicle_id), data)

    # -- planning -------------------------------------------------------------------
    def plan_and_publish(self, t0_s: float, peers: list[Plan], cycle: int, round_: int) -> None:
        assert self.state is not None
        near = abs(self.state.t_s - t0_s) <= self.cfg.state_tolerance_s
        state = self.state.at(t0_s) if near else self.state
        tracks = self.targets.tracks(t0_s)
        self._estimates = self.targets.estimates(t0_s), self.targets.covariances(t0_s)  # with the plan, for viewers
        pull = self._pull(t0_s, tracks, cycle)
        if self.cfg.search is not None:  # camera detections: this aircraft's search aims while searching
            tracks = self.targets.plan_tracks(t0_s, self.cfg.position, len(self.cfg.team), (state.x[0], state.x[1]))
        fresh = self.targets.handed_over(t0_s)  # a search just handed over to tracking: plan cold too
        try:
            plan = self.agent.replan(state.x, t0_s, tracks, np.asarray(state.wind_ne_m_s), peers, pull, fresh)
        except (ValueError, RuntimeError) as exc:  # inputs the planner cannot use: never fatal
            log.error("%s t=%.1f s: cannot plan: %s", self.cfg.vehicle_id, t0_s, exc)
            self.log.write("plan_error", t_s=t0_s, error=str(exc))
            return
        if peers and self.agent.last_result is not None and not self.agent.last_result.success:
            alone = self.agent.retry_alone(state.x, t0_s, tracks, np.asarray(state.wind_ne_m_s), pull)
            if alone is not None:  # the peers' plans made the solve fail: never fuse them again
                plan = alone
                self.peers.distrust_last_used(t0_s)
        fallback = self.agent.last_result is not None and plan is not self.agent.last_result.plan
        self.own_plans[(cycle, round_)] = plan
        hold = tracks[0].pos_ne_m if tracks else None  # the autopilot's loiter point: over the (first) target
        (self.link.loiter if self.agent.loitering else self.link.fly)(plan, hold)
        res = self.agent.last_result
        self.log.write("replan", t_s=t0_s, cycle=cycle, round=round_, success=bool(res and res.success),
                       status=res.status if res else "", solve_ms=round(res.solve_time_s * 1e3, 3) if res else None,
                       fallback=fallback, loiter=self.agent.loitering, peers=len(peers))
        self.publish_plan(plan, cycle, round_, fallback)

    def _pull(self, t0_s: float, tracks: list[TargetTrack], cycle: int) -> tuple[float, ...] | None:
        """Several targets: the distance pull towards the one the team assigns this aircraft."""
        if self.watch is None or len(tracks) != len(self.cfg.targets):
            return None
        flown = self.peers.latest_before(cycle)
        if self._last_plan is not None:
            flown[self.cfg.vehicle_id] = self._last_plan
        return self.watch.pull(t0_s, tracks, cycle, flown, [self.cfg.vehicle_id, *sorted(self.peers.alive)])

    def have_inputs(self, t_s: float) -> bool:
        """A state for the tick (stamped within the tolerance: telemetry is stamped when sent), all estimates."""
        near = self.state is not None and abs(self.state.t_s - t_s) <= self.cfg.state_tolerance_s
        return near and self.targets.ready()

    def run(self, max_wall_s: float | None = None) -> None:
        """Serve until the mission's final tick, `stop()`, or `max_wall_s`."""
        start = time.monotonic()
        if fetched := self.fetch_latest_plans(0.5):
            log.info("%s: fetched %d peer plan(s) on joining", self.cfg.vehicle_id, fetched)
        self.log.write("start", fetched_plans=fetched, team=list(self.cfg.team))
        self.publish_status("ready")
        last_status = time.monotonic()
        while not self.stop_event.is_set() and not self.finished:
            if max_wall_s is not None and time.monotonic() - start > max_wall_s:
                break
            if self._sim_timed_out():
                break
            self.inbox.drain(0.02, self.faults.receive)
            self.faults.release_due()
            st = self.link.state()
            if st is not None and (self.state is None or st.t_s > self.state.t_s):
                self.state = st
                self.targets.check(st.t_s)
            health, t_now = self.link.health(), self.state.t_s if self.state else 0.0
            self.agent.limits = self.envelope.update(health.limits, t_now)  # from the next replan
            if self.pilot.update(health, t_now):
                self.publish_status(self._state_name())
                last_status = time.monotonic()
            if self.pilot.released:
                self.clock.release()  # a released vehicle takes no part in the rounds
            else:
                self.clock.step(self)
            if time.monotonic() - last_status > 1.0:
                self.publish_status(self._state_name())
                last_status = time.monotonic()
        self.link.release()
        self._count_the_rest()
        self.publish_status("final")
        self.log.write("final", replans=self.agent.stats.replans, failed=self.agent.stats.failed_solves,
                       dropped=self.dropped, injected_losses=self.faults.losses)
        self.log.close()

    def _count_the_rest(self, budget_s: float = 1.0) -> None:
        """Take what is still queued before the final status, so its counts are complete (on
        a busy machine a flood can be seconds behind); the plans and fixes change nothing now."""
        deadline = time.monotonic() + budget_s
        while self.inbox.drain(0.0) and time.monotonic() < deadline:
            pass
        self.link.state()  # drains the link's own intake

    def _state_name(self) -> str:
        return "released" if self.pilot.released else "planning" if self.agent.stats.replans else "ready"

    def stop(self) -> None:
        self.stop_event.set()
