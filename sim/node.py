"""The simulator process: owns the truth, publishes states and target fixes, flies plans.

The mission (`sim.mission`) is stepped by the clock policy (`sim.clock`); this node is
its driver on the mesh:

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

from cloverleaf.coordinator import make_scheme
from cloverleaf.kernel.eventlog import EventLog
from cloverleaf.kernel.plan import Plan
from cloverleaf.kernel.scenario import Scenario
from cloverleaf.protocol.codec import encode
from cloverleaf.protocol.door import Bounds, Door
from cloverleaf.protocol.inbox import Inbox
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.messages import Message, PlanMsg, StateMsg, StatusMsg, TickMsg
from cloverleaf.protocol.transport import Transport
from cloverleaf.sim.clock import make_clock
from cloverleaf.sim.fleet import FleetOptions
from cloverleaf.sim.fleets import make_fleet
from cloverleaf.sim.mission import Mission
from cloverleaf.sim.reporting.extra import latency_ms
from cloverleaf.sim.reporting.record import RunRecord
from cloverleaf.sim.status import AgentsNotReady, TeamStatus
from cloverleaf.sim.truth.fixes import FixOptions, TargetFixes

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
    # the agents' final statuses carry their counts; a busy machine can take seconds to send
    # them (3 s was once too short in CI). Costs nothing when they come: the wait ends then.
    final_status_timeout_s: float = 20.0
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
    stop_reason = ""  # why `stop()` was called, for the record

    def __init__(self, scenario: Scenario, cfg: SimConfig, transport: Transport) -> None:
        self.scenario, self.cfg, self.transport = scenario, cfg, transport
        self.keys = Keys(cfg.mission)
        self.team = tuple(v.id for v in scenario.vehicles)
        self.final_round = make_scheme(cfg.scheme, cfg.consensus_rounds).final_round
        self.clock = make_clock(cfg.clock, cfg.speed)
        self.fleet = make_fleet(cfg.link, scenario, cfg.fleet)
        self.fixes = TargetFixes(scenario, cfg.fixes)
        self._fixes_told = 0  # fixes published before the last tick
        self.mission = Mission(scenario, self.fleet, self.fixes, self.fixes.cameras)
        self.world = self.mission.world
        self.stop_event = threading.Event()
        self.counters = SimCounters()
        self.plan_msgs: dict[str, PlanMsg] = {}
        self.cycle_plans: dict[tuple[str, int, int], Plan] = {}
        self.seq = 0
        self.log = EventLog(cfg.event_log, "sim")
        self.agents = TeamStatus(self.team, self.log)
        self.joins = sorted(cfg.late, key=lambda j: j[1])  # lockstep: the late joiners still to wait for
        self.door = Door(Bounds.for_scenario(scenario), lambda: self.world.t_s)
        self.inbox = Inbox(self.keys, self._on_message, self._membership, maxsize=100000, door=self.door)
        self.inbox.watch(transport, self.keys.alive())
        self.inbox.listen(transport, self.keys.plan(), self.keys.status())

    def _membership(self, agent: str, alive: bool) -> None:
        self.agents.membership_change(agent, alive, self.world.t_s)

    def expected(self) -> list[str]:
        """The agents whose plans a lockstep cycle waits for: alive and reporting."""
        return self.agents.expected()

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
            self.agents.on_plan(msg.sender, msg.t_s)
            if self.clock.adopts_on_arrival:
                prev = self.plan_msgs.get(msg.sender)
                if prev is None or (msg.t_s, msg.seq) > (prev.t_s, prev.seq):  # a forged huge seq wins nothing
                    self.plan_msgs[msg.sender] = msg
                    self.mission.adopt({msg.sender: plan})
            return True
        if isinstance(msg, StatusMsg) and msg.sender in self.team:
            self.agents.on_status(msg, self.world.t_s)
            return True
        return False  # well formed, but not for us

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
        fixes, self._fixes_told = self.fixes.published - self._fixes_told, self.fixes.published
        msg = TickMsg(sender="sim", seq=self._next_seq(), t_s=self.world.t_s, cycle=cycle, final=final, fixes=fixes)
        self.transport.publish(self.keys.tick(), encode(msg))

    # -- the clock's driver (sim.clock.Driver) ----------------------------------------
    def stopped(self) -> bool:
        return self.stop_event.is_set()

    def begin_cycle(self, cycle: int) -> None:
        """Lockstep: late joiners due now, the world and a tick out, the cycle's plans in."""
        while self.joins and self.joins[0][1] <= self.world.t_s + 1e-9:
            self._await_joiner(self.joins.pop(0)[0])
        self.publish_world()
        self.publish_tick(cycle)
        self._collect_cycle(cycle)

    def serve(self, timeout_s: float) -> None:
        self._drain(timeout_s)

    def publish(self) -> None:
        self.publish_world()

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
            missing = self.agents.not_ready(late) + self.fixes.waiting_for()
            if not missing:
                return
            if time.monotonic() - said >= 15.0:
                said = time.monotonic()
                log.warning("waiting for agents %s to be ready (%.0f s; a first run on a machine compiles "
                            "their NLPs, `cloverleaf prepare` does it ahead)", ", ".join(missing), said - start)
        missing = self.agents.not_ready(late) + self.fixes.waiting_for()
        if missing and not self.stop_event.is_set():
            raise AgentsNotReady(missing, self.cfg.ready_timeout_s)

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
                self.mission.adopt({vid: plan})
            elif vid in self.expected():
                self.counters.missing_plans += 1
                self.log.write("missing_plan", agent=vid, cycle=cycle)
                log.warning("cycle %d: no plan from %s within %.1f s; it keeps its last plan",
                            cycle, vid, self.cfg.plan_timeout_s)
        for k in [k for k in self.cycle_plans if k[1] < cycle]:
            del self.cycle_plans[k]

    def _await_joiner(self, agent: str) -> None:
        """Lockstep: mission time stands still until a late joiner is up (its process
        starts now), as it stands still for plans."""
        log.info("t=%.1f s: waiting for %s to join", self.world.t_s, agent)
        deadline = time.monotonic() + self.cfg.ready_timeout_s
        while agent not in self.agents.ready and time.monotonic() < deadline and not self.stop_event.is_set():
            self._drain(0.05)
        if agent not in self.agents.ready:
            log.warning("%s did not join within %.0f s; going on without it", agent, self.cfg.ready_timeout_s)

    def run(self, progress: Callable[[float], None] | None = None) -> RunRecord:
        wall0 = time.perf_counter()
        self.wait_for_agents()
        start = time.perf_counter()
        self.mission.start()  # the first telemetry, now that bridges listen
        self.clock.fly(self.mission, self, progress)
        mission_wall = time.perf_counter() - start
        self.publish_tick(0, final=True)
        # the agents in the team at the end: one that leaves at once may be seen gone before its
        # final status comes (the mesh does not order a token's loss after its last message)
        at_end = self.agents.expected()
        deadline = time.monotonic() + self.cfg.final_status_timeout_s
        while time.monotonic() < deadline:
            self._drain(0.02)
            if self.agents.all_final(at_end):
                break
        else:
            late = [v for v in at_end if getattr(self.agents.status.get(v), "state", None) != "final"]
            log.warning("no final status within %.0f s from %s", self.cfg.final_status_timeout_s, ", ".join(late))
        record = self.mission.finish(self.agents.solve_stats(), mission_wall)
        self.fleet.close()
        self.fixes.close()
        self.log.write("final", missing_plans=self.counters.missing_plans)
        self.log.close()
        x = record.extra
        x.target_fixes, x.agent_states = self.fixes.counters(), self.agents.agent_states
        x.mavlink, x.vehicle_events = self.fleet.counters() or None, self.fleet.events() or None
        x.membership_observed = self.agents.observed_membership()
        x.clock, x.speed, x.startup_s = self.clock.name, self.cfg.speed, start - wall0
        x.sim_dropped_messages, x.missing_plans = self.inbox.dropped, self.counters.missing_plans
        x.plan_latency_ms = latency_ms(self.counters.plan_latency_s)
        x.agent_dropped_messages = self.agents.dropped_messages()
        refused = dict(self.inbox.refused)
        if self.agents.contradicted_releases:
            refused["release contradicted by a later plan"] = self.agents.contradicted_releases
        x.sim_refused = dict(sorted(refused.items()))
        x.agent_refused = {v: dict(st.refused) for v, st in self.agents.status.items()}
        x.commands = {v: dict(st.commands) for v, st in self.agents.status.items() if st.commands} or None
        if self.world.t_s < self.scenario.duration_s - 0.5 * self.scenario.step_s:  # stopped before its duration
            x.completed, x.ended_at_s = False, round(self.world.t_s, 3)
            x.stop_reason = self.stop_reason or "stopped early"
            log.warning("the mission stopped at %.1f s of %g s (%s)", self.world.t_s, self.scenario.duration_s,
                        x.stop_reason)
        return record

    def stop(self, reason: str = "") -> None:
        if reason and not self.stop_event.is_set():
            self.stop_reason = reason
        self.stop_event.set()
