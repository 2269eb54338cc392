"""The simulator process: owns the truth, publishes states and target fixes, flies plans.

- lockstep: at each replan instant publish states, fixes, then a tick; wait (bounded by
  `plan_timeout_s` of wall time) for every agent's plan of the scheme's final round;
  fly the replan period; repeat. Runs as fast as the solves allow and is reproducible.
- realtime: mission clock = wall clock x `speed`; states go out every step; each plan
  takes effect when it arrives. Nobody waits.

Plans become controls as the fleet says (`sim.fleet`), fixes go where `sim.truth.fixes` says.
A vehicle whose agent sent nothing keeps flying its last plan (or straight and level).
At the end: a final tick, the agents' final status, a run record for the launcher.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from cloverleaf.coordinator import make_scheme
from cloverleaf.kernel.eventlog import EventLog
from cloverleaf.kernel.plan import Plan
from cloverleaf.kernel.scenario import Scenario
from cloverleaf.protocol.codec import encode
from cloverleaf.protocol.inbox import Inbox
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.messages import Message, PlanMsg, StateMsg, StatusMsg, TickMsg
from cloverleaf.protocol.transport import Transport
from cloverleaf.sim.fleet import FleetOptions
from cloverleaf.sim.fleets import make_fleet
from cloverleaf.sim.reporting.extra import latency_ms
from cloverleaf.sim.reporting.record import Recorder, RunRecord
from cloverleaf.sim.status import AgentsNotReady, collect_stats, observed_membership
from cloverleaf.sim.truth.fixes import FixOptions, TargetFixes
from cloverleaf.sim.truth.world import World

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
    link: str = "direct"  # the fleet (sim.fleets): "direct" flies the plans; "mavlink" obeys MAVLink commands
    fleet: FleetOptions = field(default_factory=FleetOptions)
    late: tuple[tuple[str, float], ...] = ()  # (agent, mission s): joins then; lockstep waits for it there
    event_log: str | None = None
    fixes: FixOptions = field(default_factory=FixOptions)  # where target fixes go (sim.truth.fixes)


@dataclass
class SimCounters:
    missing_plans: int = 0
    plans_received: int = 0
    plan_latency_s: list[float] = field(default_factory=list)


class SimNode:
    def __init__(self, scenario: Scenario, cfg: SimConfig, transport: Transport) -> None:
        self.scenario, self.cfg, self.transport = scenario, cfg, transport
        self.keys = Keys(cfg.mission)
        self.team = tuple(v.id for v in scenario.vehicles)
        self.final_round = make_scheme(cfg.scheme, cfg.consensus_rounds).final_round
        self.world = World(scenario)
        self.fleet = make_fleet(cfg.link, scenario, cfg.fleet)
        self.fixes = TargetFixes(scenario, cfg.fixes)
        self.agent_states: list[tuple[float, str, str]] = []  # (mission s, agent, new state)
        self.stop_event = threading.Event()
        self.counters = SimCounters()
        self.status: dict[str, StatusMsg] = {}
        self.plans: dict[str, Plan] = {}
        self.plan_msgs: dict[str, PlanMsg] = {}
        self.first_plans: dict[str, Plan] = {}
        self.cycle_plans: dict[tuple[str, int, int], Plan] = {}
        self.seq = 0
        self.alive: set[str] = set()
        self.ready: set[str] = set()  # alive agents that have reported since they (re)appeared
        self.membership: list[dict[str, Any]] = []
        self.log = EventLog(cfg.event_log, "sim")
        self.inbox = Inbox(self.keys, self._on_message, self._membership, maxsize=100000)
        self.inbox.watch(transport, self.keys.alive())
        self.inbox.listen(transport, self.keys.plan(), self.keys.status())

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
    def _on_message(self, key: str, msg: Message) -> bool:
        if isinstance(msg, PlanMsg) and msg.sender in self.team:
            plan = msg.to_plan()
            self.counters.plans_received += 1
            if msg.sent_unix_s > 0:  # publish to intake, on the two hosts' wall clocks
                self.counters.plan_latency_s.append(time.time() - msg.sent_unix_s)
            self.cycle_plans[(msg.sender, msg.cycle, msg.round)] = plan
            if self.cfg.clock == "realtime":
                prev = self.plan_msgs.get(msg.sender)
                if prev is None or msg.seq > prev.seq:
                    self._adopt(msg.sender, plan, msg)
            return True
        if isinstance(msg, StatusMsg) and msg.sender in self.team:
            last = self.status.get(msg.sender)
            if last is None or last.state != msg.state:
                self.agent_states.append((round(self.world.t_s, 3), msg.sender, msg.state))
            self.status[msg.sender] = msg
            if msg.state == "released":  # its pilot has the vehicle: not waited for
                self.ready.discard(msg.sender)
            elif msg.sender in self.alive and msg.state != "final":
                self.ready.add(msg.sender)
            return True
        return False  # well formed, but not for us

    def _adopt(self, vid: str, plan: Plan, msg: PlanMsg | None = None) -> None:
        self.plans[vid] = plan
        self.first_plans.setdefault(vid, plan)
        if msg is not None:
            self.plan_msgs[vid] = msg
        self.fleet.fly(self.plans)

    def _drain(self, timeout: float) -> None:
        self.fleet.service()
        self.fixes.service()
        self.inbox.drain(timeout)

    def publish_world(self) -> None:
        w = self.world
        for vid, veh in w.vehicles.items():
            msg = StateMsg(sender="sim", seq=self._next_seq(), t_s=w.t_s, vehicle=vid, state=veh.x.copy(),
                           bank_rad=veh.bank_rad, wind_ne_m_s=(float(w.wind_ne[0]), float(w.wind_ne[1])))
            self.transport.publish(self.keys.state(vid), encode(msg))
        self.seq = self.fixes.publish(w, self.transport, self.keys, self.seq)

    def publish_tick(self, cycle: int, final: bool = False) -> None:
        msg = TickMsg(sender="sim", seq=self._next_seq(), t_s=self.world.t_s, cycle=cycle, final=final)
        self.transport.publish(self.keys.tick(), encode(msg))

    # -- phases ---------------------------------------------------------------------
    def wait_for_agents(self) -> None:
        """Wait until every agent reports ready (saying so every 15 s: a first run compiles
        the NLPs); raise `AgentsNotReady` naming the ones that never did."""
        if not self.cfg.wait_for_agents:
            return
        late = {a for a, _ in self.cfg.late}
        start = said = time.monotonic()
        while time.monotonic() - start < self.cfg.ready_timeout_s and not self.stop_event.is_set():
            self._drain(0.05)
            missing = [v for v in self.team if v not in late and v not in self.ready] + self.fixes.waiting_for()
            if not missing:
                return
            if time.monotonic() - said >= 15.0:
                said = time.monotonic()
                log.warning("waiting for agents %s to be ready (%.0f s; a first run on a machine compiles "
                            "their NLPs, `cloverleaf prepare` does it ahead)", ", ".join(missing), said - start)
        missing = [v for v in self.team if v not in late and v not in self.ready] + self.fixes.waiting_for()
        if missing and not self.stop_event.is_set():
            raise AgentsNotReady(missing, self.cfg.ready_timeout_s)

    def _step(self, lockstep: bool) -> None:
        """One simulator step under the fleet's controls, then the fleet reports it."""
        self.world.step(self.fleet.controls(self.world), setpoints=self.fleet.setpoints(self.world))
        self.fleet.after_step(self.world, lockstep)
        self.fixes.update(self.world)

    def _collect_cycle(self, cycle: int) -> None:
        """Lockstep: wait for the cycle's final-round plans, then adopt them."""
        def key(vid: str) -> tuple[str, int, int]:
            return vid, cycle, self.final_round

        deadline = time.monotonic() + (self.cfg.plan_timeout_s if self.cfg.wait_for_agents else 0.0)
        while time.monotonic() < deadline and not self.stop_event.is_set():
            if all(key(v) in self.cycle_plans for v in self.expected()):
                break
            self._drain(0.01)
        for vid in self.team if self.cfg.wait_for_agents else ():
            plan = self.cycle_plans.get(key(vid))
            if plan is not None:
                self._adopt(vid, plan)
            elif vid in self.expected():
                self.counters.missing_plans += 1
                self.log.write("missing_plan", agent=vid, cycle=cycle)
                log.warning("cycle %d: no plan from %s within %.1f s; it keeps its last plan",
                            cycle, vid, self.cfg.plan_timeout_s)
        for k in [k for k in self.cycle_plans if k[1] < cycle]:
            del self.cycle_plans[k]

    def _run_lockstep(self, rec: Recorder, progress: Callable[[float], None] | None) -> None:
        s = self.scenario
        steps_per_cycle = round(s.planner.replan_s / s.step_s)
        n_steps = round(s.duration_s / s.step_s)
        step, cycle = 0, 0
        joins = sorted(self.cfg.late, key=lambda j: j[1])
        while step < n_steps and not self.stop_event.is_set():
            while joins and joins[0][1] <= self.world.t_s + 1e-9:
                self._await_joiner(joins.pop(0)[0])
            self.publish_world()
            self.publish_tick(cycle)
            self._collect_cycle(cycle)
            for _ in range(min(steps_per_cycle, n_steps - step)):
                self._step(lockstep=True)
                step += 1
                rec.sample(self.plans)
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
        n_steps = round(s.duration_s / s.step_s)
        wall0 = time.monotonic()
        self.publish_world()
        last_progress = 0.0
        for _ in range(n_steps):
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
            rec.sample(self.plans)
            self.publish_world()
            if progress and self.world.t_s - last_progress >= 1.0:
                progress(self.world.t_s)
                last_progress = self.world.t_s

    def run(self, progress: Callable[[float], None] | None = None) -> RunRecord:
        wall0 = time.perf_counter()
        self.wait_for_agents()
        start = time.perf_counter()
        rec = Recorder(self.world)
        rec.sample(self.plans)
        self.fleet.start(self.world)  # the first telemetry, now that bridges listen
        self.fixes.update(self.world)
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
        record = rec.finish(self.first_plans, collect_stats(self.team, self.status), mission_wall)
        self.fleet.close()
        self.fixes.close()
        x = record.extra
        x.target_fixes, x.agent_states = self.fixes.counters(), self.agent_states
        x.mavlink, x.vehicle_events = self.fleet.counters() or None, self.fleet.events() or None
        x.membership_observed = observed_membership(self.membership, self.status)
        self.log.write("final", missing_plans=self.counters.missing_plans)
        self.log.close()
        x.clock, x.speed, x.startup_s = self.cfg.clock, self.cfg.speed, start - wall0
        x.sim_dropped_messages, x.missing_plans = self.inbox.dropped, self.counters.missing_plans
        x.plan_latency_ms = latency_ms(self.counters.plan_latency_s)
        x.agent_dropped_messages = {v: (self.status[v].dropped_messages if v in self.status else None)
                                    for v in self.team}
        return record

    def stop(self) -> None:
        self.stop_event.set()
