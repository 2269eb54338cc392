"""What an aircraft aims its camera at when the team does not know where the target is.

The planner's objective is the in-view of a point (docs/design.md §4). For a well-known
target the expected in-view over the estimate's distribution is, to within the footprint,
the in-view of its mean: the planner is given the estimate, as with fixes. Once the
estimate is wider than a footprint (a cue, or a target unseen for `search_after_s`) no
single point stands for it: the in-view of the mean over-promises and a team circling it
sees nothing. Then each aircraft's point sweeps the region the target can have reached —
an Archimedean spiral out from the estimate, ring spacing one footprint, the aircraft
phased evenly around it — so the team's cameras cover the region at the rate the
aircraft can fly; the first detection shrinks the estimate and the point is the estimate
again (docs/design.md §12).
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
    spacing_m: float = 60.0  # the spiral's ring spacing: about one footprint across
    aim_speed_m_s: float = 12.0  # how fast the aim point moves along the spiral
    max_radius_m: float = 600.0
    default_speed_m_s: float = 10.0  # the target's speed bound when nobody gave one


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


def spiral_point(tau_s: float, phase_rad: float, s: SearchSettings, radius_m: float) -> tuple[float, float]:
    """The aim's offset (N, E) from the centre tau_s into the sweep; rings restart past radius_m."""
    k = s.spacing_m / (2.0 * math.pi)  # rho = k theta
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


def search_region(f: TargetFilter, t_s: float, s: SearchSettings) -> tuple[np.ndarray, float, float]:
    """(centre, radius, since): where the target can be at t_s and since when it is searched.

    The centre is the estimate predicted to t_s, the radius the larger of its 2-sigma
    circle and the distance the target can have gone since it was last seen at its bound
    speed (the cue's, or its estimated speed plus two sigmas)."""
    assert f.x is not None
    mean, P = f.position_cov(t_s)
    two_sigma = 2.0 * math.sqrt(max(float(np.linalg.eigvalsh(P).max()), 0.0))
    since = f.last_fix_s if f.last_fix_s is not None else (f.cue[4] if f.cue is not None else f.t_s)
    if f.cue is not None and f.cue[3] > 0:
        bound = f.cue[3]
    elif f.last_fix_s is not None:
        bound = float(np.hypot(f.x[2], f.x[3])) + 2.0 * math.sqrt(max(float(f.P[2, 2]), 0.0))
    else:
        bound = s.default_speed_m_s
    reach = bound * max(t_s - since, 0.0)
    return mean, min(max(two_sigma, reach), s.max_radius_m), since


def search_aim(f: TargetFilter, t_s: float, index: int, n_aircraft: int, s: SearchSettings) -> TargetTrack:
    """Aircraft `index` of `n_aircraft`'s aim at t_s, as a constant-velocity track (the
    planner's target model), moving along its spiral."""
    centre, radius, since = search_region(f, t_s, s)
    phase = 2.0 * math.pi * index / max(n_aircraft, 1)
    tau = t_s - since
    a = np.asarray(spiral_point(tau, phase, s, radius))
    b = np.asarray(spiral_point(tau + 1.0, phase, s, radius))
    vel = b - a if float(np.hypot(*(b - a))) < 3.0 * s.aim_speed_m_s else np.zeros(2)  # not across a restart
    return TargetTrack((float(centre[0] + a[0]), float(centre[1] + a[1])), (float(vel[0]), float(vel[1])), t_s)
