"""When an agent plans: the clock policies on the agent's side (`sim.clock` is the
simulator's).

- `Lockstep`: on the simulator's tick for cycle k, round by round as the scheme says
  (`coordinator`): whom to wait for (bounded), against which round's plans, whether to
  re-plan or carry the previous round's plan.
- `Realtime`: on its own schedule in mission time, read from the link's state time
  stamps, offset within the replan period as the scheme says. Nothing waits.

The configuration's name maps to a policy in `make_clock`, and only there.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Protocol

from cloverleaf.agents.config import AgentConfig
from cloverleaf.agents.peers import PeerBook
from cloverleaf.agents.targets import TargetBook
from cloverleaf.coordinator import Scheme
from cloverleaf.kernel.plan import Plan, VehicleState
from cloverleaf.protocol.messages import TickMsg

log = logging.getLogger(__name__)


class AgentNode(Protocol):
    """What a clock asks of the agent it paces (`agents.node.AgentNode`)."""

    cfg: AgentConfig
    scheme: Scheme
    state: VehicleState | None  # the vehicle's latest state, from its link
    targets: TargetBook
    peers: PeerBook
    own_plans: dict[tuple[int, int], Plan]  # (cycle, round) -> the plan published

    def have_inputs(self, t_s: float) -> bool: ...

    def plan_and_publish(self, t0_s: float, peers: list[Plan], cycle: int, round_: int) -> None: ...

    def publish_plan(self, plan: Plan, cycle: int, round_: int, fallback: bool = False) -> None: ...


@dataclass
class Round:
    cycle: int
    t_s: float
    round: int
    since: float  # wall time this round started waiting
    fixes: int = 0  # round 0: the target fixes published since the previous tick, to be waited for
    after_seq: int = -1  # ...whose seqs lie between the previous tick's and this one's
    tick_seq: int = 0


class Lockstep:
    name = "lockstep"
    shares_mission_time = False  # mission time stands still between ticks: peers' plans say nothing of our clock

    def __init__(self) -> None:
        self.pending: Round | None = None  # the round to plan next, once its inputs are in
        self.last_tick_seq = -1

    def on_tick(self, node: AgentNode, msg: TickMsg) -> None:
        if self.pending is None or msg.cycle > self.pending.cycle:
            self.pending = Round(msg.cycle, msg.t_s, 0, time.monotonic(), msg.fixes, self.last_tick_seq, msg.seq)
            self.last_tick_seq = msg.seq

    def release(self) -> None:
        self.pending = None  # a released vehicle takes no part in the rounds

    def step(self, node: AgentNode) -> None:
        r = self.pending
        if r is None:
            return
        cfg = node.cfg
        waited = time.monotonic() - r.since
        if not node.have_inputs(r.t_s):
            if waited > cfg.peer_wait_s and node.state is not None and node.targets.any_ready():
                log.warning("%s cycle %d: no state for t=%.1f s after %.1f s; using t=%.1f s", cfg.vehicle_id,
                            r.cycle, r.t_s, waited, node.state.t_s)
            else:
                return
        if r.fixes:  # the fixes published ahead of the tick: plans from the same fixes, however delivered
            missing = r.fixes - node.targets.fixes_between(r.after_seq, r.tick_seq)
            if missing > 0 and waited < cfg.peer_wait_s:
                return
            if missing > 0:
                log.warning("%s cycle %d: %d of the %d target fixes published before the tick not in after %.1f s; "
                            "planning without them", cfg.vehicle_id, r.cycle, missing, r.fixes, waited)
            r.fixes = 0
        step = node.scheme.round(cfg.team, cfg.position, r.round)
        waiting_for = node.peers.missing(step.waits_for, r.cycle, step.against)
        if waiting_for and waited < cfg.peer_wait_s:
            return
        if waiting_for:
            log.warning("%s cycle %d round %d: no plan from %s after %.1f s; planning without it",
                        cfg.vehicle_id, r.cycle, r.round, ",".join(waiting_for), waited)
        if step.replans:
            peers = node.peers.plans(r.t_s, r.cycle, step.against, cfg.planner.n_peer_slots)
            node.plan_and_publish(r.t_s, peers, r.cycle, r.round)
        else:
            carried = node.own_plans[(r.cycle, r.round - 1)]
            node.publish_plan(carried, r.cycle, r.round)
            node.own_plans[(r.cycle, r.round)] = carried
        done = r.round + 1 >= node.scheme.n_rounds
        self.pending = None if done else Round(r.cycle, r.t_s, r.round + 1, time.monotonic())
        for k in [k for k in node.own_plans if k[0] < r.cycle - 1]:
            del node.own_plans[k]


class Realtime:
    name = "realtime"
    shares_mission_time = True  # mission time is the team's wall clock: a peer's plan stamps its clock

    def __init__(self) -> None:
        self.cycle = 0  # this agent's own count of its replans
        self.next_plan_t: float | None = None

    def on_tick(self, node: AgentNode, msg: TickMsg) -> None:
        pass  # ticks pace lockstep only

    def release(self) -> None:
        pass

    def step(self, node: AgentNode) -> None:
        if node.state is None or not node.targets.ready():
            return
        cfg = node.cfg
        t, period = node.state.t_s, cfg.replan_s
        if self.next_plan_t is None:
            offset = node.scheme.schedule_offset_s(cfg.position, len(cfg.team), period)
            self.next_plan_t = offset + period * math.floor(max(t - offset, 0.0) / period)
        if t + 1e-9 < self.next_plan_t:
            return
        self.cycle += 1
        # every plan a peer has published counts: in realtime nothing is tied to a cycle
        peers = node.peers.plans(t, 1 << 60, None, cfg.planner.n_peer_slots)
        node.plan_and_publish(t, peers, self.cycle, 0)
        while self.next_plan_t <= t + 1e-9:
            self.next_plan_t += period


Clock = Lockstep | Realtime


def make_clock(name: str) -> Clock:
    """The policy a configuration's `clock` names."""
    if name == "lockstep":
        return Lockstep()
    if name == "realtime":
        return Realtime()
    raise ValueError(f"unknown clock {name!r}; known: lockstep, realtime")
