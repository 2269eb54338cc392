"""The simulator process: owns the truth, publishes states and target fixes, flies plans.

- lockstep: at each replan instant publish states, fixes, then a tick; wait (bounded by
  `plan_timeout_s` of wall time) for every agent's plan for that cycle; fly the replan
  period; repeat. Runs as fast as the solves allow and is reproducible.
- realtime: the mission clock is the wall clock times `speed`; states go out every
  simulator step; each plan takes effect when it arrives. Nobody waits.

A vehicle whose agent sent nothing keeps flying its last plan (or straight and level).
At the end it sends a final tick, collects the agents' final status (solve times) and
writes a run record for the launcher.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from agents.plan import Plan
from agents.runtime import SolveStats
from cloverleaf.scenario import Scenario
from protocol.codec import ProtocolError, decode, encode
from protocol.keys import Keys
from protocol.messages import PlanMsg, StateMsg, StatusMsg, TargetMsg, TickMsg
from protocol.transport import Transport
from sim.record import Recorder, RunRecord
from sim.world import World

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class SimConfig:
    mission: str
    clock: str = "lockstep"
    speed: float = 1.0
    scheme: str = "sequential"
    consensus_rounds: int = 2
    plan_timeout_s: float = 10.0  # lockstep: longest wall wait for the cycle's plans
    ready_timeout_s: float = 180.0  # how long to wait for agents at start (first compile)
    final_status_timeout_s: float = 3.0
    wait_for_agents: bool = True  # False: vehicles fly on their own (e.g. for a ground station)
    link: str = "direct"  # "direct": fly the plans; "mavlink": obey MAVLink commands through an autopilot
    mavlink_host: str = "127.0.0.1"
    mavlink_ports: tuple[int, ...] = ()  # one per vehicle; empty: any free port
    roll_tau_s: float = 0.5
    mavlink_wait_s: float = 1.0  # lockstep: longest wall wait for a bridge's command each step
    late: tuple[tuple[str, float], ...] = ()  # (agent, mission s): joins then; lockstep waits for it there
    event_log: str | None = None


@dataclass
class SimCounters:
    dropped_messages: int = 0
    missing_plans: int = 0
    plans_received: int = 0
    plan_latency_s: list[float] = field(default_factory=list)


class SimNode:
    def __init__(self, scenario: Scenario, cfg: SimConfig, transport: Transport) -> None:
        self.scenario, self.cfg, self.transport = scenario, cfg, transport
        self.keys = Keys(cfg.mission)
        self.team = tuple(v.id for v in scenario.vehicles)
        self.world = World(scenario)
        self.inbox: queue.Queue[tuple[str, bytes, float]] = queue.Queue(maxsize=100000)
        self.stop_event = threading.Event()
        self.counters = SimCounters()
        self.status: dict[str, StatusMsg] = {}
        self.plans: dict[str, Plan] = {}
        self.plan_msgs: dict[str, PlanMsg] = {}
        self.first_plans: dict[str, Plan] = {}
        self.cycle_plans: dict[tuple[str, int, int], Plan] = {}
        self.seq = 0
        self.autopilots: dict = {}
        self.endpoints: dict = {}
        if cfg.link == "mavlink":
            from sim.autopilot import Autopilot, InnerLoop
            from sim.mavlink_endpoint import make_endpoints

            loop = InnerLoop(roll_tau_s=cfg.roll_tau_s)
            self.autopilots = {v.id: Autopilot(v.limits, v.initial_state(), v.alt_m, loop) for v in scenario.vehicles}
            self.endpoints = make_endpoints(scenario, self.autopilots, cfg.mavlink_host, 0)
            if cfg.mavlink_ports:
                for ep in self.endpoints.values():
                    ep.close()
                from sim.mavlink_endpoint import MavlinkEndpoint

                self.endpoints = {
                    vid: MavlinkEndpoint(vid, i + 1, self.autopilots[vid], ep.home, cfg.mavlink_host, port)
                    for i, ((vid, ep), port) in enumerate(zip(self.endpoints.items(), cfg.mavlink_ports))
                }
        self._last_beat = 0.0
        self.alive: set[str] = set()
        self.ready: set[str] = set()  # alive agents that have reported since they (re)appeared
        self.membership: list[dict] = []
        from cloverleaf.eventlog import EventLog

        self.log = EventLog(cfg.event_log, "sim")
        transport.watch_liveliness(self.keys.alive(), self._on_liveliness)
        transport.subscribe(self.keys.plan(), self._enqueue)
        transport.subscribe(self.keys.status(), self._enqueue)

    def _enqueue(self, key: str, payload: bytes) -> None:
        try:
            self.inbox.put_nowait((key, payload, time.monotonic()))
        except queue.Full:
            self.counters.dropped_messages += 1

    def _on_liveliness(self, key: str, alive: bool) -> None:
        try:
            self.inbox.put_nowait(("__alive__" + key, b"1" if alive else b"0", time.monotonic()))
        except queue.Full:
            self.counters.dropped_messages += 1

    def _membership(self, agent: str, alive: bool) -> None:
        if agent not in self.team or alive == (agent in self.alive):
            return
        (self.alive.add if alive else self.alive.discard)(agent)
        if not alive:
            self.ready.discard(agent)
        ev = {"observer": "sim", "agent": agent, "alive": alive, "t_s": self.world.t_s, "wall_s": time.time()}
        self.membership.append(ev)
        self.log.write("membership", agent=agent, alive=alive, t_s=self.world.t_s)
        (log.warning if not alive or self.world.t_s > 0 else log.info)(
            "t=%.1f s: %s %s the team", self.world.t_s, agent, "joined" if alive else "left")

    def expected(self) -> list[str]:
        """The agents whose plans a lockstep cycle waits for: alive and reporting."""
        return [v for v in self.team if v in self.alive and v in self.ready]

    def _next_seq(self) -> int:
        self.seq += 1
        return self.seq

    # -- inbound --------------------------------------------------------------------
    def _handle(self, key: str, payload: bytes) -> None:
        if key.startswith("__alive__"):
            self._membership(self.keys.last_segment(key[len("__alive__"):]), payload == b"1")
            return
        try:
            msg = decode(payload)
        except ProtocolError as exc:
            self.counters.dropped_messages += 1
            log.debug("dropped malformed message on %s: %s", key, exc)
            return
        sender_key = self.keys.last_segment(key)
        if isinstance(msg, PlanMsg) and key == self.keys.plan(sender_key) and msg.sender == sender_key \
                and msg.sender in self.team:
            plan = msg.to_plan()
            self.counters.plans_received += 1
            self.cycle_plans[(msg.sender, msg.cycle, msg.round)] = plan
            if self.cfg.clock == "realtime":
                prev = self.plan_msgs.get(msg.sender)
                if prev is None or msg.seq > prev.seq:
                    self._adopt(msg.sender, plan, msg)
        elif isinstance(msg, StatusMsg) and key == self.keys.status(sender_key) and msg.sender == sender_key \
                and msg.sender in self.team:
            self.status[msg.sender] = msg
            if msg.sender in self.alive and msg.state != "final":
                self.ready.add(msg.sender)
        else:
            self.counters.dropped_messages += 1  # well formed, but not for us or not on its own key

    def _adopt(self, vid: str, plan: Plan, msg: PlanMsg | None = None) -> None:
        self.plans[vid] = plan
        self.first_plans.setdefault(vid, plan)
        if msg is not None:
            self.plan_msgs[vid] = msg

    def _service_mavlink(self, timeout: float = 0.0) -> None:
        """Handle datagrams; outside the mission clock keep heartbeats going (1 Hz wall)."""
        for ep in self.endpoints.values():
            ep.poll(timeout / max(len(self.endpoints), 1))
        if self.endpoints and time.monotonic() - self._last_beat > 1.0:
            self._last_beat = time.monotonic()
            for ep in self.endpoints.values():
                ep.beat()

    def _drain(self, timeout: float) -> None:
        if self.endpoints:
            self._service_mavlink()
        try:
            key, payload, _ = self.inbox.get(timeout=timeout)
            self._handle(key, payload)
            deadline = time.monotonic() + 0.02  # a flood must not stall the clock
            while time.monotonic() < deadline:
                key, payload, _ = self.inbox.get_nowait()
                self._handle(key, payload)
        except queue.Empty:
            pass

    # -- outbound -------------------------------------------------------------------
    def publish_world(self) -> None:
        w = self.world
        for vid, veh in w.vehicles.items():
            msg = StateMsg(sender="sim", seq=self._next_seq(), t_s=w.t_s, vehicle=vid, state=veh.x.copy(),
                           bank_rad=veh.bank_rad, wind_ne_m_s=(float(w.wind_ne[0]), float(w.wind_ne[1])))
            self.transport.publish(self.keys.state(vid), encode(msg))
        for spec, track in zip(w.scenario.targets, w.tracks()):
            msg = TargetMsg(sender="sim", seq=self._next_seq(), t_s=track.t_s, target=spec.id,
                            pos_ne_m=track.pos_ne_m, vel_ne_m_s=track.vel_ne_m_s)
            self.transport.publish(self.keys.target(spec.id), encode(msg))

    def publish_tick(self, cycle: int, final: bool = False) -> None:
        msg = TickMsg(sender="sim", seq=self._next_seq(), t_s=self.world.t_s, cycle=cycle, final=final)
        self.transport.publish(self.keys.tick(), encode(msg))

    # -- phases ---------------------------------------------------------------------
    def wait_for_agents(self) -> list[str]:
        """Wait until every agent reports ready; returns the ones that never did."""
        if not self.cfg.wait_for_agents:
            return []
        late = {a for a, _ in self.cfg.late}
        deadline = time.monotonic() + self.cfg.ready_timeout_s
        while time.monotonic() < deadline and not self.stop_event.is_set():
            self._drain(0.05)
            missing = [v for v in self.team if v not in late and v not in self.ready]
            if not missing:
                return []
        missing = [v for v in self.team if v not in late and v not in self.ready]
        if missing:
            log.warning("starting without agents %s: no status within %.0f s", missing, self.cfg.ready_timeout_s)
        return missing

    def _controls(self) -> dict[str, Callable[[float], np.ndarray]]:
        if self.autopilots:  # the autopilot's inner loop, held for one step
            w, out = self.world, {}
            for vid, ap in self.autopilots.items():
                u = ap.step(w.vehicles[vid].x, w.t_s, self.scenario.step_s, w.wind_ne)
                out[vid] = lambda t, u=u: u
            return out
        zero = lambda t: np.zeros(2)  # noqa: E731  straight and level until a plan arrives
        return {vid: (self.plans[vid].control_at if vid in self.plans else zero) for vid in self.team}

    def _step(self, lockstep: bool) -> None:
        """One simulator step; with MAVLink, telemetry goes out after it and (lockstep)
        each engaged bridge's roll command for the new time is awaited."""
        self.world.step(self._controls())
        if not self.endpoints:
            return
        w = self.world
        waiting = []
        t_ms = int(round(w.t_s * 1000))
        # wait only for bridges that answered the previous report: one that missed it is
        # not waited for again until it catches up (a dead agent costs one timeout)
        recent_ms = t_ms - int(round(2.5 * self.scenario.step_s * 1000))
        for vid, ep in self.endpoints.items():
            sent = ep.update(w.vehicles[vid].x, w.t_s, w.wind_ne)
            if sent and lockstep and (ep.last_attitude_target_ms or -10**9) >= recent_ms:
                waiting.append(ep)
        deadline = time.monotonic() + self.cfg.mavlink_wait_s
        while waiting and time.monotonic() < deadline:
            for ep in waiting:
                ep.poll(0.002)
            waiting = [ep for ep in waiting if (ep.last_attitude_target_ms or 0) < t_ms]
        self._service_mavlink()

    def _run_lockstep(self, rec: Recorder, progress: Callable[[float], None] | None) -> None:
        s = self.scenario
        steps_per_cycle = int(round(s.planner.replan_s / s.step_s))
        n_steps = int(round(s.duration_s / s.step_s))
        final_round = 0 if self.cfg.scheme == "sequential" else self.cfg.consensus_rounds - 1
        step, cycle = 0, 0
        joins = sorted(self.cfg.late, key=lambda j: j[1])
        while step < n_steps and not self.stop_event.is_set():
            while joins and joins[0][1] <= self.world.t_s + 1e-9:
                self._await_joiner(joins.pop(0)[0])
            self.publish_world()
            self.publish_tick(cycle)
            deadline = time.monotonic() + (self.cfg.plan_timeout_s if self.cfg.wait_for_agents else 0.0)
            while time.monotonic() < deadline and not self.stop_event.is_set():
                if all((v, cycle, final_round) in self.cycle_plans for v in self.expected()):
                    break
                self._drain(0.01)
            for vid in self.team if self.cfg.wait_for_agents else ():
                plan = self.cycle_plans.get((vid, cycle, final_round))
                if plan is not None:
                    self._adopt(vid, plan)
                elif vid in self.expected():
                    self.counters.missing_plans += 1
                    self.log.write("missing_plan", agent=vid, cycle=cycle)
                    log.warning("cycle %d: no plan from %s within %.1f s; it keeps its last plan",
                                cycle, vid, self.cfg.plan_timeout_s)
            for k in [k for k in self.cycle_plans if k[1] < cycle]:
                del self.cycle_plans[k]
            controls = self._controls() if not self.endpoints else None
            for _ in range(min(steps_per_cycle, n_steps - step)):
                if controls is not None:
                    self.world.step(controls)
                else:
                    self._step(lockstep=True)
                step += 1
                rec.sample()
            cycle += 1
            if progress:
                progress(self.world.t_s)

    def _await_joiner(self, agent: str) -> None:
        """Lockstep: mission time stands still until a late joiner is up (its process
        starts now), as it stands still for plans."""
        log.info("t=%.1f s: waiting for %s to join", self.world.t_s, agent)
        deadline = time.monotonic() + self.cfg.ready_timeout_s
        while agent not in self.ready and time.monotonic() < deadline and not self.stop_event.is_set():
            self._drain(0.05)
        if agent not in self.ready:
            log.warning("%s did not join within %.0f s; going on without it", agent, self.cfg.ready_timeout_s)

    def _run_realtime(self, rec: Recorder, progress: Callable[[float], None] | None) -> None:
        s = self.scenario
        n_steps = int(round(s.duration_s / s.step_s))
        wall0 = time.monotonic()
        self.publish_world()
        last_progress = 0.0
        for step in range(n_steps):
            if self.stop_event.is_set():
                break
            # wait for this step's wall instant while serving the inbox
            while True:
                remaining = wall0 + self.world.t_s / self.cfg.speed - time.monotonic()
                if remaining <= 0:
                    break
                self._drain(min(remaining, 0.01))
            self._drain(0.0)
            self._step(lockstep=False)
            rec.sample()
            self.publish_world()
            if progress and self.world.t_s - last_progress >= 1.0:
                progress(self.world.t_s)
                last_progress = self.world.t_s

    def run(self, progress: Callable[[float], None] | None = None) -> RunRecord:
        wall0 = time.perf_counter()
        self.wait_for_agents()
        start = time.perf_counter()
        rec = Recorder(self.world)
        rec.sample()
        for vid, ep in self.endpoints.items():  # the first telemetry, now that bridges listen
            ep.next_due_s = {mid: 0.0 for mid in ep.next_due_s}
            ep.update(self.world.vehicles[vid].x, self.world.t_s, self.world.wind_ne)
        if self.cfg.clock == "lockstep":
            self._run_lockstep(rec, progress)
        else:
            self._run_realtime(rec, progress)
        mission_wall = time.perf_counter() - start
        self.publish_tick(0, final=True)
        deadline = time.monotonic() + self.cfg.final_status_timeout_s
        while time.monotonic() < deadline:
            self._drain(0.02)
            if all(self.status.get(v) is not None and self.status[v].state == "final" for v in self.expected()):
                break
        stats = {}
        for vid in self.team:
            st = self.status.get(vid)
            if st is None or st.state != "final":
                log.warning("no final status from %s: its solve statistics are missing", vid)
                stats[vid] = SolveStats()
                continue
            stats[vid] = SolveStats(solve_times_s=[float(x) / 1e3 for x in st.solve_ms],
                                    iterations=[int(x) for x in st.iterations], replans=st.replans,
                                    failed_solves=st.failed_solves, fallbacks=st.fallbacks)
        record = rec.finish(self.first_plans, stats, mission_wall)
        for ep in self.endpoints.values():
            ep.close()
        if self.endpoints:
            record.extra["mavlink"] = {vid: vars(ep.counters) for vid, ep in self.endpoints.items()}
        observed = list(self.membership)
        for vid, st in self.status.items():
            observed += [{"observer": vid, "agent": a, "alive": al, "t_s": t, "wall_s": w} for a, al, t, w in st.events]
        record.extra["membership_observed"] = observed
        self.log.write("final", missing_plans=self.counters.missing_plans)
        self.log.close()
        record.extra.update({
            "clock": self.cfg.clock, "speed": self.cfg.speed, "startup_s": start - wall0,
            "sim_dropped_messages": self.counters.dropped_messages, "missing_plans": self.counters.missing_plans,
            "agent_dropped_messages": {v: (self.status[v].dropped_messages if v in self.status else None)
                                       for v in self.team},
        })
        return record

    def stop(self) -> None:
        self.stop_event.set()
