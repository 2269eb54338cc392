"""What an aircraft aims its camera at when the team does not know where the target is.

The planner's objective is the in-view of a point (docs/design.md §4). For a well-known
target the expected in-view over the estimate's distribution is, to within the footprint,
the in-view of its mean: the planner is given the estimate, as with fixes. Once the
estimate is wider than a footprint (a cue, or a target unseen for `search_after_s`) no
single point stands for it: the in-view of the mean over-promises and a team circling it
sees nothing. Then each aircraft's point sweeps the region the target can have reached —
for a cue, an Archimedean spiral out from its centre, each aircraft's rings its own
footprint across apart (so the first to arrive covers the disc on its own), the aircraft
phased evenly around it — so the team's cameras cover the region at the rate the
aircraft can fly; the first detection shrinks the estimate and the point is the estimate
again (docs/design.md §13).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from cloverleaf.kernel.plan import TargetTrack
from cloverleaf.kernel.scenario import Scenario
from cloverleaf.kernel.target_filter import FilterSettings, Fix, TargetFilter

HANDOVER_SIGMA_M, HANDOVER_VEL_SIGMA_M_S = 5.0, 0.5  # a target without a cue: told once, at the start


@dataclass(frozen=True, kw_only=True)
class SearchSettings:
    track_sigma_m: float = 40.0  # an estimate wider than this (1 sigma) is searched for
    spacing_m: float = 70.0  # the spiral's ring spacing: about one footprint across (68 m at 300 ft)
    aim_speed_m_s: float = 20.0  # the spiral's
    ring_speed_m_s: float = 16.0  # the ring's (an aim the aircraft keeps up with round the arc)
    max_radius_m: float = 600.0
    arrive_margin_m: float = 0.0  # an aircraft this far outside a cue has reached it: its sweep starts
    default_speed_m_s: float = 10.0  # the target's speed bound when nobody gave one
    # "cloverleaf": the sweeps below; "expanding_square": the standard pattern instead, for a
    # cued target never seen (benchmarks/search.py): legs 1, 1, 2, 2, 3, 3, ... spacings long,
    # turning right, flown by the aim at `square_speed_m_s`, aircraft i's rotated 360/n i degrees
    pattern: str = "cloverleaf"
    square_speed_m_s: float = 20.0
    # each aircraft's own spiral spacing, in team order (its footprint across, `team_search`);
    # () or a team of another size: `spacing_m` for every aircraft
    spacings_m: tuple[float, ...] = ()
    # False: each aircraft's spiral covers the disc on its own (rings one own spacing apart), the
    # aircraft phased evenly; True: the arms interleave (rings the sum of the spacings apart), which
    # covers the disc n times faster once every aircraft sweeps, but while the first to arrive sweeps
    # alone it leaves (n - 1) / n of each ring to aircraft still on their way
    interleave: bool = False


SPACING_ALT_M = 91.44  # `spacing_m` is one footprint across at 300 ft; it scales with height


def team_search(s: SearchSettings, scenario: Scenario) -> SearchSettings:
    """The settings for this team: unless given, each aircraft's spiral spacing is its own
    footprint across (`spacing_m` scaled from 300 ft to its height: a camera twice as high
    sees a strip twice as wide, so its arm may be twice as far from its neighbours')."""
    if s.spacings_m:
        return s
    return replace(s, spacings_m=tuple(s.spacing_m * v.alt_m / SPACING_ALT_M for v in scenario.vehicles))


DEFAULT_GATE_SIGMA = 5.0  # camera detections are gated (false alarms); fixes from the truth never are


def camera_filter(settings: FilterSettings) -> FilterSettings:
    """The filter settings for camera detections: the scenario's, with a gate."""
    return settings if settings.gate_sigma > 0 else replace(settings, gate_sigma=DEFAULT_GATE_SIGMA)


@dataclass(frozen=True, kw_only=True)
class TargetStart:
    """What the team knows of a target at the start when only cameras find it: a cue
    (`radius_m` > 0) or, without one, one handover fix of its initial position and velocity
    (whoever designated it), HANDOVER_SIGMA_M and HANDOVER_VEL_SIGMA_M_S."""

    id: str
    north_m: float
    east_m: float
    vel_north_m_s: float = 0.0
    vel_east_m_s: float = 0.0
    radius_m: float = 0.0
    vel_bound_m_s: float = 0.0


def target_starts(scenario: Scenario) -> tuple[TargetStart, ...]:
    out = []
    for t in scenario.targets:
        if t.cue is not None:
            out.append(TargetStart(id=t.id, north_m=t.cue.north_m, east_m=t.cue.east_m, radius_m=t.cue.radius_m,
                                   vel_bound_m_s=t.cue.vel_bound_m_s))
        else:
            out.append(TargetStart(id=t.id, north_m=t.north_m, east_m=t.east_m, vel_north_m_s=t.vel_north_m_s,
                                   vel_east_m_s=t.vel_east_m_s))
    return tuple(out)


def start_filter(f: TargetFilter, st: TargetStart) -> None:
    if st.radius_m > 0:
        f.start_from(st.north_m, st.east_m, st.radius_m, st.vel_bound_m_s, 0.0)
    else:
        f.update(Fix(t_s=0.0, pos_ne_m=(st.north_m, st.east_m), vel_ne_m_s=(st.vel_north_m_s, st.vel_east_m_s),
                     sigma_m=HANDOVER_SIGMA_M, vel_sigma_m_s=HANDOVER_VEL_SIGMA_M_S))


def spiral_arm(index: int, n: int, s: SearchSettings) -> tuple[float, float]:
    """(k, phase) of aircraft `index` of `n`'s arm, rho = k (angle - phase): its rings one of
    its own spacings apart, the arms phased evenly; interleaved (`s.interleave`), the rings
    the sum of the spacings apart, each arm phased so that neighbours lie the mean of their
    two spacings apart (equal spacings: phased evenly, one spacing apart)."""
    n = max(n, 1)
    w = s.spacings_m if len(s.spacings_m) == n else (s.spacing_m,) * n
    total = sum(w)
    if not s.interleave:
        return w[index] / (2.0 * math.pi), 2.0 * math.pi * index / n
    centre = sum(w[:index]) + (w[index] - w[0]) / 2.0  # arm 0 at phase 0
    return total / (2.0 * math.pi), 2.0 * math.pi * centre / total


def spiral_point(tau_s: float, phase_rad: float, s: SearchSettings, radius_m: float,
                 arms: int = 1, k_m: float | None = None) -> tuple[float, float]:
    """The aim's offset (N, E) from the centre tau_s into the sweep; rings restart past radius_m.
    With `arms` aircraft phased evenly each arm's rings are `arms` spacings apart, so the arms
    interleave one spacing apart (`k_m`: the arm's own rho = k theta, `spiral_arm`)."""
    k = s.spacing_m * max(arms, 1) / (2.0 * math.pi) if k_m is None else k_m  # rho = k theta
    arc = s.aim_speed_m_s * max(tau_s, 0.0)
    full = radius_m ** 2 / (2.0 * k) if radius_m > 0 else 0.0  # arc length to reach radius_m (approx.)
    if full > 0:
        arc = arc % full
    theta = math.sqrt(2.0 * arc / k) if k > 0 else 0.0
    rho = k * theta
    a = theta + phase_rad
    return rho * math.cos(a), rho * math.sin(a)


def searching(f: TargetFilter, t_s: float, s: SearchSettings) -> bool:
    """Is this estimate to be searched for at t_s rather than tracked?"""
    if f.x is None:
        return False
    _, P = f.position_cov(t_s)
    return math.sqrt(max(float(np.linalg.eigvalsh(P).max()), 0.0)) > s.track_sigma_m


def expanding_square_point(tau_s: float, index: int, n: int, s: SearchSettings) -> tuple[float, float]:
    """The expanding square's point (N, E offset from the datum) tau_s after its start (IAMSAR
    Manual Vol. II: first leg along the rotated north, legs growing by one spacing every two)."""
    dist = s.square_speed_m_s * max(tau_s, 0.0)
    pos = np.zeros(2)
    heading = 2.0 * math.pi * index / max(n, 1)
    k = 0
    while True:
        leg = s.spacing_m * (k // 2 + 1)
        step = min(leg, dist)
        pos = pos + step * np.array([math.cos(heading), math.sin(heading)])
        dist -= step
        if dist <= 0:
            return float(pos[0]), float(pos[1])
        heading += math.pi / 2.0  # turn right
        k += 1


def _speed_bound(f: TargetFilter, s: SearchSettings) -> float:
    """How fast the target can be: the cue's bound, or its estimated speed plus two sigmas."""
    assert f.x is not None
    if f.cue is not None and f.cue[3] > 0:
        return f.cue[3]
    if f.last_fix_s is not None:
        return float(np.hypot(f.x[2], f.x[3])) + 2.0 * math.sqrt(max(float(f.P[2, 2] + f.P[3, 3]) / 2.0, 0.0))
    return s.default_speed_m_s


def search_region(f: TargetFilter, t_s: float, s: SearchSettings) -> tuple[np.ndarray, float, float]:
    """(centre, radius, since): where the target can be at t_s and since when it is searched.

    The centre is the estimate predicted to t_s, the radius the larger of its 2-sigma
    circle and the distance the target can have gone since it was last seen at its bound
    speed (the cue's, or its estimated speed plus two sigmas)."""
    assert f.x is not None
    mean, P = f.position_cov(t_s)
    two_sigma = 2.0 * math.sqrt(max(float(np.linalg.eigvalsh(P).max()), 0.0))
    since = f.last_fix_s if f.last_fix_s is not None else (f.cue[4] if f.cue is not None else f.t_s)
    reach = _speed_bound(f, s) * max(t_s - since, 0.0)
    return mean, min(max(two_sigma, reach), s.max_radius_m), since


def ring_point(tau_s: float, index: int, n: int, heading_rad: float, span_rad: float, radius_m: float,
               s: SearchSettings) -> tuple[float, float]:
    """The aim's offset (N, E) from the last-seen point tau_s into a ring sweep: aircraft
    `index` of `n` sweeps its share of the arc heading ± span back and forth, at the
    aim speed, on the circle of `radius_m`."""
    r = max(radius_m, s.spacing_m / 2.0)
    share = 2.0 * span_rad / max(n, 1)
    lo = heading_rad - span_rad + share * index
    swept = s.ring_speed_m_s * max(tau_s, 0.0) / r  # radians travelled
    u = (swept / share) % 2.0 if share > 0 else 0.0
    a = lo + share * (u if u <= 1.0 else 2.0 - u)  # there and back
    return radius_m * math.cos(a), radius_m * math.sin(a)


TURN_SPAN_RAD = math.radians(120.0)
RING_FRACTION = 0.85  # a target that turned once lies between 0.71 and 1 of its reach from where it was seen


def search_aim(f: TargetFilter, t_s: float, index: int, n_aircraft: int, s: SearchSettings,
               sweep_from_s: float | None = None) -> TargetTrack:
    """Aircraft `index` of `n_aircraft`'s aim at t_s, as a constant-velocity track (the
    planner's target model). A target seen before (or handed over) has driven at most its
    bound speed since: it is on or inside the circle of that reach round where it was last
    seen, near its rim if it drove on (turned or not), so the aims go round the ring at
    RING_FRACTION of the reach, starting where it was heading. A cued target never seen is
    anywhere in the disc: the aims spiral out over it, from `sweep_from_s` (when this
    aircraft reached the cue: before, its aim is the centre)."""
    if f.last_fix_s is not None and f.x is not None:
        _, reach, since = search_region(f, t_s, s)
        base = f.x[:2]
        heading = math.atan2(float(f.x[3]), float(f.x[2]))
        # a target going somewhere turned at most TURN_SPAN_RAD off its heading; a standing one, anywhere
        span = TURN_SPAN_RAD if float(np.hypot(f.x[2], f.x[3])) > 1.0 else math.pi
        radius = min(RING_FRACTION * reach, s.max_radius_m)
        later = min(RING_FRACTION * (reach + _speed_bound(f, s)), s.max_radius_m)
        a = np.asarray(ring_point(t_s - since, index, n_aircraft, heading, span, radius, s))
        b = np.asarray(ring_point(t_s + 1.0 - since, index, n_aircraft, heading, span, later, s))
    elif s.pattern == "expanding_square" and f.cue is not None:
        base, since = np.asarray(f.cue[:2]), f.cue[4]
        a = np.asarray(expanding_square_point(t_s - since, index, n_aircraft, s))
        b = np.asarray(expanding_square_point(t_s - since + 1.0, index, n_aircraft, s))
    else:
        base, radius, since = search_region(f, t_s, s)
        since = since if sweep_from_s is None else sweep_from_s
        k, phase = spiral_arm(index, n_aircraft, s)
        a = np.asarray(spiral_point(t_s - since, phase, s, radius, n_aircraft, k))
        b = np.asarray(spiral_point(t_s - since + 1.0, phase, s, radius, n_aircraft, k))
    vel = b - a if float(np.hypot(*(b - a))) < 3.0 * s.aim_speed_m_s else np.zeros(2)  # not across a restart
    return TargetTrack((float(base[0] + a[0]), float(base[1] + a[1])), (float(vel[0]), float(vel[1])), t_s)
