"""Wire message types. Every message carries: sender, seq (per-sender counter) and t_s
(mission time it refers to). Arrays are NumPy; the codec checks shapes and finiteness.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cloverleaf.kernel.gimbal import Gimbal
from cloverleaf.kernel.models import Camera
from cloverleaf.kernel.plan import Plan, TargetTrack, VehicleState
from cloverleaf.kernel.target_filter import Fix

AGENT_STATES = ("starting", "ready", "planning", "final", "stopping", "released")


@dataclass(frozen=True, kw_only=True)
class PlanMsg:
    """A planned trajectory: what a peer needs to evaluate the sender's path and view.

    cycle/round identify the coordination step it answers (lockstep); `fallback` says the
    sender is flying an older plan because its solve failed."""

    sender: str
    seq: int
    t_s: float
    cycle: int
    round: int
    t_nodes_s: np.ndarray  # (n,)
    states: np.ndarray  # (n, 4) north_m, east_m, speed_m_s, heading_rad
    controls: np.ndarray  # (n, 2) accel_m_s2, bank_rad
    wind_ne_m_s: tuple[float, float]
    alt_m: float
    camera: tuple[float, ...]  # Camera.pack(): width_px, height_px, focal_px, pitch_rad
    fallback: bool = False
    sent_unix_s: float = 0.0  # the sender's wall clock when it published (0: not stamped)
    # the sender's target estimates this plan was made against, at its start: id -> (N, E, vN, vE)
    estimates: tuple[tuple[str, tuple[float, float, float, float]], ...] = ()
    # ... and their position covariances at the same time: id -> (P_NN, P_NE, P_EE) in m^2 (viewers' ellipses)
    estimate_cov: tuple[tuple[str, tuple[float, float, float]], ...] = ()
    # a gimballed camera: Gimbal.pack() (empty: fixed), and the estimate it points at,
    # (N, E, vN, vE) at the plan's start (empty: none)
    gimbal: tuple[float, ...] = ()
    aim: tuple[float, ...] = ()

    def to_plan(self) -> Plan:
        return Plan(self.t_nodes_s, self.states, self.controls, self.wind_ne_m_s, self.alt_m,
                    Camera.unpack(self.camera), gimbal=Gimbal.unpack(self.gimbal) if self.gimbal else None,
                    aim=(self.aim[0], self.aim[1], self.aim[2], self.aim[3]) if self.aim else None)

    @staticmethod
    def from_plan(plan: Plan, *, sender: str, seq: int, cycle: int, round: int, fallback: bool = False,
                  sent_unix_s: float = 0.0,
                  estimates: tuple[tuple[str, tuple[float, float, float, float]], ...] = (),
                  estimate_cov: tuple[tuple[str, tuple[float, float, float]], ...] = ()) -> PlanMsg:
        return PlanMsg(sender=sender, seq=seq, t_s=plan.start_s, cycle=cycle, round=round,
                       t_nodes_s=np.asarray(plan.t_s, dtype=float), states=np.asarray(plan.states, dtype=float),
                       controls=np.asarray(plan.controls, dtype=float),
                       wind_ne_m_s=(float(plan.wind_ne_m_s[0]), float(plan.wind_ne_m_s[1])), alt_m=float(plan.alt_m),
                       camera=plan.camera.pack(), fallback=fallback,
                       sent_unix_s=sent_unix_s, estimates=estimates, estimate_cov=estimate_cov,
                       gimbal=plan.gimbal.pack() if plan.gimbal is not None else (),
                       aim=tuple(plan.aim) if plan.aim is not None else ())


@dataclass(frozen=True, kw_only=True)
class StateMsg:
    """One vehicle's state at mission time t_s, and the wind the planner should assume."""

    sender: str
    seq: int
    t_s: float
    vehicle: str
    state: np.ndarray  # (4,) north_m, east_m, speed_m_s, heading_rad
    bank_rad: float
    wind_ne_m_s: tuple[float, float]

    def to_state(self) -> VehicleState:
        return VehicleState(self.t_s, self.state, self.bank_rad, self.wind_ne_m_s)


@dataclass(frozen=True, kw_only=True)
class TargetMsg:
    """A target fix: position and velocity (NED) at mission time t_s, with their
    uncertainty (1 sigma; 0: exact, as the simulator's truth; a negative velocity sigma:
    the source measures no velocity)."""

    sender: str
    seq: int
    t_s: float
    target: str
    pos_ne_m: tuple[float, float]
    vel_ne_m_s: tuple[float, float]
    sigma_m: float = 0.0
    vel_sigma_m_s: float = 0.0

    def to_track(self) -> TargetTrack:
        return TargetTrack(self.pos_ne_m, self.vel_ne_m_s, self.t_s)

    def to_fix(self) -> Fix:
        return Fix(t_s=self.t_s, pos_ne_m=self.pos_ne_m, vel_ne_m_s=self.vel_ne_m_s, sigma_m=self.sigma_m,
                   vel_sigma_m_s=self.vel_sigma_m_s)


@dataclass(frozen=True, kw_only=True)
class TickMsg:
    """Lockstep clock: the simulator is at a replan instant (cycle) and waits for plans.
    `final` ends the mission. `fixes`: the target fixes the simulator published since its
    previous tick (their seqs lie between the two ticks'): the mesh may deliver a tick
    before fixes published ahead of it, so a lockstep agent waits for them (bounded)."""

    sender: str
    seq: int
    t_s: float
    cycle: int
    final: bool = False
    fixes: int = 0


@dataclass(frozen=True, kw_only=True)
class StatusMsg:
    """An agent's health and counters; the final one carries its solve times."""

    sender: str
    seq: int
    t_s: float
    state: str
    replans: int = 0
    failed_solves: int = 0
    fallbacks: int = 0
    dropped_messages: int = 0
    late_peer_plans: int = 0
    solve_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    iterations: np.ndarray = field(default_factory=lambda: np.zeros(0))
    note: str = ""
    # membership changes this agent saw: (agent, alive, mission t_s, unix wall time)
    events: tuple[tuple[str, bool, float, float], ...] = ()
    safe_loiters: int = 0  # replans that gave up on the optimiser and flew the safe loiter
    unconverged: int = 0  # replans that flew a failed solve's iterate (no good plan left)
    refused: tuple[tuple[str, int], ...] = ()  # messages this agent dropped, by reason (protocol.inbox)
    # its autopilot link's commands: sent, acked, refused, unanswered (empty without an autopilot)
    commands: tuple[tuple[str, int], ...] = ()


Message = PlanMsg | StateMsg | TargetMsg | TickMsg | StatusMsg
