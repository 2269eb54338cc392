"""Who watches which target: one assignment of the team's aircraft to the targets.

Every agent computes it for itself, from data every agent holds alike — each aircraft's
position at the cycle start as its own last plan predicts it (the scenario's start for
an aircraft that has not planned yet), the targets' tracks, the aircraft's top speeds and
footprints from the mission file — so the team agrees without a message of its own. It
is a Hungarian assignment (scipy's `linear_sum_assignment`) that minimises the time to
reach the targets at top speed less what each aircraft is worth where it goes (a target's
lone watcher should be the aircraft with the widest footprint): every target gets ⌊n/m⌋
or ⌈n/m⌉ aircraft, an aircraft keeps its target unless another assignment is better by
`keep_bonus_s` of flying time (so the team does not flip back and forth), and the
assignment changes by itself when the team changes (a lost aircraft drops out) or a
target speeds off (its intercept time grows). The planner then pulls each aircraft
towards its own target only.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from cloverleaf.kernel.gimbal import ground_reach_m
from cloverleaf.kernel.models import GRAVITY_M_S2
from cloverleaf.kernel.plan import Plan, TargetTrack
from cloverleaf.kernel.scenario import Scenario

UNREACHABLE_S = 1e6  # a target faster than the aircraft: reachable only in the cost's sense
# What a second of flying is worth against coverage: one more tenth of a mission watched
# weighs as much as six seconds more in transit.
COVERAGE_WEIGHT_S = 60.0
REFERENCE_FOOTPRINT_M = 90.8  # image width on the ground of the paper's camera at 300 ft


@dataclass(frozen=True)
class Aircraft:
    """What the assignment needs to know of one aircraft."""

    pos_ne_m: tuple[float, float]
    speed_max_m_s: float
    footprint_m: float = REFERENCE_FOOTPRINT_M  # image width on the ground (altitude x width/focal)
    lone: float | None = None  # its predicted coverage alone (None: `lone_coverage` of the footprint)


def lone_coverage(footprint_m: float) -> float:
    """Predicted coverage of one aircraft alone over a stationary target: 0.5 at the paper's
    300 ft, growing with the footprint (measured with `cloverleaf run` on case 2 at 300, 400
    and 500 ft: 0.495, 0.577, 0.669; the fit is 0.5 (w / 90.8 m)^0.6)."""
    return min(1.0, 0.5 * math.pow(footprint_m / REFERENCE_FOOTPRINT_M, 0.6))


def gimbal_lone_coverage(reach_m: float, orbit_m: float) -> float:
    """Predicted coverage of a gimballed aircraft alone over a stationary target: it holds
    the target all the time when its tightest orbit (`orbit_m`, radius at stall and full
    bank) fits inside the ground reach of its pointed camera (`kernel.gimbal.ground_reach_m`;
    measured with `cloverleaf run scenarios/case2_gimbal.toml`: 1.000); otherwise it sees the
    target on passes through that reach, as a fixed camera with a footprint that wide does."""
    if reach_m <= 0.0:
        return 0.0
    return 1.0 if orbit_m <= reach_m else lone_coverage(2.0 * reach_m)


def intercept_time_s(pos_ne_m: tuple[float, float], speed_m_s: float, track: TargetTrack, t_s: float) -> float:
    """Earliest time at `speed_m_s` to reach a constant-velocity target (a straight line)."""
    p = np.asarray(track.position_at(t_s), dtype=float) - np.asarray(pos_ne_m, dtype=float)
    v = np.asarray(track.vel_ne_m_s, dtype=float)
    # |p + v t| = s t  ->  (v.v - s^2) t^2 + 2 p.v t + p.p = 0
    a, b, c = float(v @ v - speed_m_s**2), 2.0 * float(p @ v), float(p @ p)
    if abs(a) < 1e-9:
        return c / -b if b < 0 else (0.0 if c == 0 else UNREACHABLE_S)
    disc = b * b - 4 * a * c
    if disc < 0:
        return UNREACHABLE_S
    roots = [(-b - math.sqrt(disc)) / (2 * a), (-b + math.sqrt(disc)) / (2 * a)]
    ahead = [r for r in roots if r >= 0]
    return min(ahead) if ahead else UNREACHABLE_S


def assign_targets(aircraft: Mapping[str, Aircraft], tracks: Sequence[TargetTrack], t_s: float,
                   previous: Mapping[str, int] | None = None, keep_bonus_s: float = 10.0) -> dict[str, int]:
    """Target index per aircraft id.

    Every target gets ⌊n/m⌋ or ⌈n/m⌉ aircraft; each way of placing the ⌈n/m⌉s is tried.
    For each, a Hungarian assignment minimises the time to reach the targets less what the
    aircraft are worth there: a target's lone aircraft is worth its predicted lone coverage
    (`lone_coverage`; a gimbal's `gimbal_lone_coverage`), a target shared by k aircraft 1/k
    each. The cheapest placement wins; ties go to the first placement tried and the first aircraft.
    """
    ids = list(aircraft)
    if not ids or not tracks:
        return {}
    n, m = len(ids), len(tracks)
    base, extra = divmod(n, m)
    times = np.array([[intercept_time_s(aircraft[a].pos_ne_m, aircraft[a].speed_max_m_s, tr, t_s) for tr in tracks]
                      for a in ids])
    for i, aid in enumerate(ids):
        kept = None if previous is None else previous.get(aid)
        if kept is not None and 0 <= kept < m:
            times[i, kept] -= keep_bonus_s
    lone = np.array([lone_coverage(aircraft[a].footprint_m) if aircraft[a].lone is None else aircraft[a].lone
                     for a in ids])
    best: tuple[float, dict[str, int]] | None = None
    for more in itertools.combinations(range(m), extra):
        counts = [base + (j in more) for j in range(m)]
        cols = [j for j in range(m) for _ in range(counts[j])]
        cost = np.empty((n, len(cols)))
        for c, j in enumerate(cols):
            worth = lone if counts[j] == 1 else np.full(n, 1.0 / counts[j])
            cost[:, c] = times[:, j] - COVERAGE_WEIGHT_S * worth
        rows, chosen = linear_sum_assignment(cost)
        total = float(cost[rows, chosen].sum())
        if best is None or total < best[0] - 1e-9:
            best = (total, {ids[int(r)]: cols[int(c)] for r, c in zip(rows, chosen, strict=True)})
    assert best is not None
    return best[1]


def positions_at(t_s: float, plans: Mapping[str, Plan]) -> dict[str, tuple[float, float]]:
    """Each aircraft's position at t_s as its plan predicts it (held at the plan's ends)."""
    out = {}
    for aid, plan in plans.items():
        x, _ = plan.sample(t_s)
        out[aid] = (float(x[0, 0]), float(x[1, 0]))
    return out


def pull_weights(target: int | None, n_targets: int) -> tuple[float, ...]:
    """The planner's distance pull per target: towards the assigned one only (all alike
    when there is no assignment)."""
    if target is None:
        return (1.0,) * n_targets
    return tuple(1.0 if j == target else 0.0 for j in range(n_targets))


class TargetAssigner:
    """The team's assignment from cycle to cycle, as one agent (or the one-process loop)
    computes it; it keeps the last assignment for the hysteresis.

    `starts` are the aircraft's positions before anyone has planned (the scenario's), used
    for an aircraft in the team that has no plan yet; an aircraft not in `members` (left
    the team) is not assigned.
    """

    def __init__(self, starts: Mapping[str, tuple[float, float]], speed_max_m_s: Mapping[str, float],
                 footprint_m: Mapping[str, float], keep_bonus_s: float = 10.0,
                 lone: Mapping[str, float] | None = None) -> None:
        self.starts, self.speed_max, self.keep_bonus_s = dict(starts), dict(speed_max_m_s), keep_bonus_s
        self.footprint, self.lone = dict(footprint_m), dict(lone or {})
        self.current: dict[str, int] = {}

    def update(self, t_s: float, plans: Mapping[str, Plan], tracks: Sequence[TargetTrack],
               members: Sequence[str] | None = None) -> dict[str, int]:
        team = [a for a in self.starts if members is None or a in members]
        planned = positions_at(t_s, {a: p for a, p in plans.items() if a in team})
        aircraft = {a: Aircraft(planned.get(a, self.starts[a]), self.speed_max[a], self.footprint[a], self.lone.get(a))
                    for a in team}
        self.current = assign_targets(aircraft, tracks, t_s, self.current or None, self.keep_bonus_s)
        return self.current


def team_assigner(scenario: Scenario) -> TargetAssigner:
    """The target assignment of a scenario's team: starts, top speeds and footprints from
    the mission file, which every agent holds; a gimballed aircraft's lone worth from its
    reach and its tightest orbit."""
    lone = {v.id: gimbal_lone_coverage(ground_reach_m(v.alt_m, v.camera, v.gimbal),
                                       v.limits.speed_min_m_s**2 / (GRAVITY_M_S2 * math.tan(v.limits.bank_max_rad)))
            for v in scenario.vehicles if v.gimbal is not None}
    return TargetAssigner({v.id: (v.north_m, v.east_m) for v in scenario.vehicles},
                          {v.id: v.limits.speed_max_m_s for v in scenario.vehicles},
                          {v.id: v.alt_m * v.camera.width_px / v.camera.focal_px for v in scenario.vehicles}, lone=lone)
