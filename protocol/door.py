"""Plausibility at the door: a well-formed message that says the impossible for this
mission is refused here, with a reason that is counted, before any handler trusts it.

The codec already refuses what is malformed (wrong types, shapes, NaN, oversized). This is
the next check, one place per message type, against the mission's own bounds: positions
within the distance anything can have travelled from home, speeds within the airframes' and
the targets' plausible range, times within a window of the receiver's mission clock,
sequence numbers no larger than a sender could have counted to, and a lockstep cycle
consistent with its time. Without TLS a forger can still send a plausible lie; it can no
longer send one that moves the team across the planet, to the year 2001, or to the end.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cloverleaf.kernel.scenario import Scenario
from cloverleaf.protocol.messages import Message, PlanMsg, StateMsg, StatusMsg, TargetMsg, TickMsg

AHEAD_S = 30.0  # a message may refer to this far after the receiver's mission time (a tick is one replan ahead)
BEHIND_S = 600.0  # ... and this far before it (a slow link, a late status)
# A receiver whose clock stood still (a frozen process, a link that came back) sees every
# message far ahead: after this many in a row with nothing in the window between, it
# follows them (a forger's one message cannot move its clock; a stream it cannot stop can).
RESYNC_AFTER = 3
SEQ_PER_S = 1000.0  # no sender publishes faster than this, so its counter cannot be larger
SEQ_SLACK = 1_000_000  # start-up: agents count status messages while they wait for the mission
WIND_MAX_M_S = 100.0
MAX_COMMANDS_PER_S = 100.0  # a bridge confirms a few commands a second; far more is no link
PLAN_SPAN_MAX_S = 600.0  # no plan looks further ahead than this


@dataclass(frozen=True, kw_only=True)
class Bounds:
    """What a message of one mission can plausibly say (`for_scenario` derives it)."""

    team: tuple[str, ...]
    targets: tuple[str, ...]
    duration_s: float
    replan_s: float
    step_s: float
    radius_m: float  # nothing is farther from home than this
    airspeed_max_m_s: float
    target_speed_max_m_s: float
    bank_max_rad: float = math.pi / 2
    alt_max_m: float = 20_000.0
    # each vehicle's camera and gimbal as its plans carry them (Camera.pack(), Gimbal.pack() or
    # () for a fixed camera); empty: not checked
    cameras: tuple[tuple[str, tuple[float, ...], tuple[float, ...]], ...] = ()

    @staticmethod
    def for_scenario(scenario: Scenario) -> Bounds:
        vmax = max(v.limits.speed_max_m_s for v in scenario.vehicles)
        wind = math.hypot(*scenario.wind_ne_m_s)
        starts = [math.hypot(v.north_m, v.east_m) for v in scenario.vehicles]
        starts += [math.hypot(t.north_m, t.east_m) for t in scenario.targets]
        tspeed = [math.hypot(t.vel_north_m_s, t.vel_east_m_s) for t in scenario.targets]
        for t in scenario.targets:
            if t.track is not None and len(t.track.t_s) > 1:
                dt = np.maximum(np.diff(t.track.t_s), 1e-9)
                tspeed.append(float(np.max(np.hypot(np.diff(t.track.north_m), np.diff(t.track.east_m)) / dt)))
                starts.append(float(np.max(np.hypot(t.track.north_m, t.track.east_m))))
        target_max = max(60.0, 3.0 * max(tspeed, default=0.0))  # noisy fixes and detectors exaggerate speed
        # the farthest anything can be: its start plus flying flat out downwind the whole mission
        radius = max(starts, default=0.0) + (max(vmax, target_max) + wind) * (scenario.duration_s + BEHIND_S) + 5000.0
        return Bounds(team=tuple(v.id for v in scenario.vehicles), targets=tuple(t.id for t in scenario.targets),
                      duration_s=scenario.duration_s, replan_s=scenario.planner.replan_s, step_s=scenario.step_s,
                      radius_m=radius, airspeed_max_m_s=2.0 * vmax + wind, target_speed_max_m_s=target_max,
                      cameras=tuple((v.id, v.camera.pack(), v.gimbal.pack() if v.gimbal is not None else ())
                                    for v in scenario.vehicles))


class Door:
    """Checks each decoded message; `refused` counts the refusals by reason."""

    def __init__(self, bounds: Bounds, now_s: Callable[[], float | None] = lambda: None) -> None:
        self.bounds = bounds
        self.now_s = now_s  # the receiver's mission time (None: not known yet)
        self.refused: Counter[str] = Counter()
        self.last_reason = ""
        self.resyncs = 0  # times the clock followed a run of messages far ahead of it
        self._ahead_run = 0
        self._last_cycle: int | None = None

    def admit(self, msg: Message) -> bool:
        reason = self.check(msg)
        if reason is not None:
            self.refused[reason] += 1
            self.last_reason = reason
            return False
        if isinstance(msg, TickMsg) and not msg.final:
            self._last_cycle = msg.cycle
        return True

    def check(self, msg: Message) -> str | None:
        """None if plausible, else the reason (a short fixed phrase: it is a counter's key)."""
        b = self.bounds
        reason = self._time(msg.t_s) or self._seq(msg.seq)
        if reason:
            return reason
        if isinstance(msg, PlanMsg):
            return self._plan(msg)
        if isinstance(msg, StateMsg):
            if msg.vehicle not in b.team:
                return "state of a vehicle not in the team"
            return (self._where(msg.state[0], msg.state[1]) or self._airspeed(msg.state[2])
                    or self._angle(msg.state[3]) or self._bank(msg.bank_rad) or self._wind(msg.wind_ne_m_s))
        if isinstance(msg, TargetMsg):
            if math.hypot(*msg.vel_ne_m_s) > b.target_speed_max_m_s:
                return "target faster than any target"
            if msg.sigma_m > b.radius_m or msg.vel_sigma_m_s > b.target_speed_max_m_s:
                return "uncertainty larger than the mission"
            return self._where(*msg.pos_ne_m)
        if isinstance(msg, TickMsg):
            return self._tick(msg)
        if isinstance(msg, StatusMsg):
            counts = (msg.replans, msg.failed_solves, msg.fallbacks, msg.safe_loiters, msg.unconverged)
            if max(counts) > b.duration_s / b.replan_s * 10 + 100:
                return "status counts more replans than the mission has"
            if any(n < 0 or n > (b.duration_s + BEHIND_S) * MAX_COMMANDS_PER_S for _k, n in msg.commands):
                return "status counts more commands than a link can send"
        return None

    # -- one fact each --------------------------------------------------------------
    def _time(self, t_s: float) -> str | None:
        b = self.bounds
        if not -BEHIND_S <= t_s <= b.duration_s + AHEAD_S:
            return "time outside the mission"
        now = self.now_s()
        if now is None:
            return None
        if t_s < now - BEHIND_S:
            return "time far behind the mission clock"
        if t_s > now + max(AHEAD_S, 2 * b.replan_s):
            self._ahead_run += 1
            if self._ahead_run <= RESYNC_AFTER:
                return "time far ahead of the mission clock"
            self.resyncs += 1
        self._ahead_run = 0
        return None

    def _seq(self, seq: int) -> str | None:
        now = self.now_s() or 0.0
        limit = SEQ_SLACK + SEQ_PER_S * (max(now, 0.0) + BEHIND_S)
        return "sequence number beyond any sender's count" if not 0 <= seq <= limit else None

    def _where(self, north_m: float, east_m: float) -> str | None:
        return "position beyond the mission's reach" if math.hypot(north_m, east_m) > self.bounds.radius_m else None

    def _airspeed(self, v: float) -> str | None:
        return "airspeed beyond the airframes'" if not 0.0 < v <= self.bounds.airspeed_max_m_s else None

    def _angle(self, psi: float) -> str | None:
        return "heading beyond any number of turns" if abs(psi) > 1e4 else None

    def _bank(self, bank: float) -> str | None:
        return "bank beyond a knife edge" if abs(bank) > self.bounds.bank_max_rad else None

    def _wind(self, wind: tuple[float, float]) -> str | None:
        return "wind beyond a hurricane" if math.hypot(*wind) > WIND_MAX_M_S else None

    def _plan(self, msg: PlanMsg) -> str | None:
        b = self.bounds
        if msg.sender not in b.team:
            return "plan from a vehicle not in the team"
        t = msg.t_nodes_s
        if abs(t[0] - msg.t_s) > b.step_s + 1e-6 or t[-1] - t[0] > PLAN_SPAN_MAX_S:
            return "plan times inconsistent"
        now = self.now_s()
        if now is not None and msg.t_s > now + b.replan_s + b.step_s + 1.0:
            return "plan starts after the mission clock"  # a plan starts from a state already published
        s, u = msg.states, msg.controls
        if float(np.max(np.hypot(s[:, 0], s[:, 1]))) > b.radius_m:
            return "position beyond the mission's reach"
        if float(np.min(s[:, 2])) <= 0 or float(np.max(s[:, 2])) > b.airspeed_max_m_s:
            return "airspeed beyond the airframes'"
        if float(np.max(np.abs(s[:, 3]))) > 1e4 or float(np.max(np.abs(u[:, 1]))) > b.bank_max_rad:
            return "bank beyond a knife edge"
        if float(np.max(np.abs(u[:, 0]))) > 10 * 9.81:
            return "acceleration beyond the airframes'"
        if not 0 < msg.alt_m <= b.alt_max_m:
            return "altitude beyond the mission's"
        if msg.cycle > b.duration_s / b.replan_s + 1 or msg.round > 1000:
            return "cycle beyond the mission's"
        if self._camera(msg):
            return "camera not the sender's"  # peers would credit it with another camera's view
        if msg.aim and (self._where(msg.aim[0], msg.aim[1]) or math.hypot(msg.aim[2], msg.aim[3]) > WIND_MAX_M_S):
            return "gimbal aim beyond the mission's reach"  # the simulated gimbal would point there
        return self._wind(msg.wind_ne_m_s) or self._covariances(msg.estimate_cov)

    def _camera(self, msg: PlanMsg) -> bool:
        """Whether the plan's camera or gimbal differs from the sender's in the scenario."""
        for vid, camera, gimbal in self.bounds.cameras:
            if vid == msg.sender:
                return not (_same(msg.camera, camera) and _same(msg.gimbal, gimbal))
        return False

    def _covariances(self, covs: tuple[tuple[str, tuple[float, float, float]], ...]) -> str | None:
        """An estimate's covariance is of a target of the mission, a covariance (symmetric,
        positive semi-definite), and no wider than the mission's reach."""
        for tid, (nn, ne, ee) in covs:
            if tid not in self.bounds.targets:
                return "estimate of a target not in the mission"
            if nn < 0 or ee < 0 or ne * ne > nn * ee * (1 + 1e-9) + 1e-12:
                return "estimate covariance not a covariance"
            if max(nn, ee) > self.bounds.radius_m ** 2:
                return "uncertainty larger than the mission"
        return None

    def _tick(self, msg: TickMsg) -> str | None:
        b = self.bounds
        if msg.sender != "sim":
            return "tick from someone other than the simulator"
        if msg.final:
            # the simulator ends the mission at its end; an earlier final would stop everyone
            return "final tick before the mission's end" if msg.t_s < b.duration_s - b.replan_s - 1e-6 else None
        if msg.cycle > b.duration_s / b.replan_s + 1 or abs(msg.t_s - msg.cycle * b.replan_s) > b.step_s + 1e-6:
            return "tick cycle inconsistent with its time"
        last = self._last_cycle
        if last is not None and not last <= msg.cycle <= last + 1:
            return "tick cycle not the next one"
        return None


def _same(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return len(a) == len(b) and all(math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12) for x, y in zip(a, b, strict=True))
