"""The objective (docs/design.md §4), written once: the stage cost of one aircraft against its peers
(the per-agent planner) and of the whole team (the central joint NLP), from the same terms.

    L = accel (a/a_max)^2 + bank (phi/phi_max)^2 + distance (d/distance_scale_m)^2
        + view * J_tiv,team + overlap * I(J_own) I(J_others)      (per target)

J_tiv,team is the soft minimum over the aircraft of their smooth views; I is the smooth
in-view indicator of `in_view_indicator`. The overlap term is the paper's "simultaneous
coverage is not advantageous" made an incentive; it is on only where two or more other
aircraft fly (with one, the team minimum already staggers the passes, paper case 4).
All functions take CasADi symbols; the order of operations is part of the contract
(the compiled NLP's cache key is its C source).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from cloverleaf.kernel.config import Weights
from cloverleaf.kernel.gimbal import Gimbal
from cloverleaf.kernel.gimbal_surrogate import gimbal_view_parts
from cloverleaf.kernel.models import ACC, BANK, Camera, Surrogate, smooth_min, target_in_view_surrogate_parts
from cloverleaf.kernel.plan import TargetTrack


def in_view_indicator(j: Any) -> Any:
    """Smooth 'in view' from a smooth J_tiv in [0, 1]: 0 outside the image (J = 1), ~1 near
    its centre (0.76 at J = 0.8).

    The parabolic J itself is almost 1 near the image edge, where the target still counts.
    An indicator that stays well above 0 outside the image (the logistic used before read
    0.5 there) also charges an aircraft for seeing the target alone, so the overlap weight
    trades coverage away.
    """
    return ca.tanh(5.0 * (1.0 - j))


def holdability(tracks: Sequence[TargetTrack], wind_ne: np.ndarray, speed_min_m_s: float) -> float:
    """How nearly one aircraft can hold a target in view by flying along with it: the
    target's speed through the air mass against stall, squared, capped at 1 (0 for a
    stationary target in calm air; 0.85 in a 20 kt wind at the paper's stall speed)."""
    if not tracks:
        return 0.0
    air = [math.hypot(t.vel_ne_m_s[0] - wind_ne[0], t.vel_ne_m_s[1] - wind_ne[1]) for t in tracks]
    return float(min(1.0, max(air) / speed_min_m_s) ** 2)


def target_at(tracks: Any, j: int, offset_s: Any) -> Any:
    """Target j's predicted position `offset_s` into the horizon; tracks is (4, n_targets):
    north, east, v_north, v_east at the plan start."""
    return tracks[0:2, j] + tracks[2:4, j] * offset_s


def effort_cost(u: Any, accel_max: Any, bank_max: Any, w: Weights) -> Any:
    return w.accel * (u[ACC] / accel_max) ** 2 + w.bank * (u[BANK] / bank_max) ** 2


def distance_cost(x: Any, tgt: Any, w: Weights) -> Any:
    d2 = (x[0] - tgt[0]) ** 2 + (x[1] - tgt[1]) ** 2
    return w.distance * d2 / w.distance_scale_m**2


def own_view(x: Any, u: Any, alt: Any, tgt: Any, cam: Camera, sur: Surrogate,
             gimbal: Gimbal | None = None, pan_limited: bool = False) -> tuple[Any, Any]:
    """(clipped smooth J_tiv, guided view = clipped + guide * off-axis) of one aircraft; with
    a gimbal, of its pointed camera (`kernel.gimbal_surrogate`, docs/design.md §14)."""
    if gimbal is not None:
        clipped, off_axis = gimbal_view_parts(x, alt, tgt, cam, gimbal, sur, pan_limited)
    else:
        clipped, off_axis = target_in_view_surrogate_parts(x, u[BANK], alt, tgt, cam, sur)
    return clipped, clipped + sur.guide * off_axis


def overlap_cost(clipped: Any, others: Any, w: Weights) -> Any:
    """Charge for watching while the others (their soft-minimum view) watch too."""
    return w.overlap * in_view_indicator(clipped) * in_view_indicator(others)


def agent_stage(x: Any, u: Any, targets: Sequence[Any], peers: Sequence[Any], *, alt: Any, accel_max: Any,
                bank_max: Any, cam: Camera, w: Weights, sur: Surrogate, pulls: Sequence[Any] | None = None,
                gimbal: Gimbal | None = None, pan_limited: bool = False) -> Any:
    """One aircraft's stage cost at one grid point; `peers[j]` is the peers' soft-minimum
    view of target j there (1: nobody sees it). The overlap weight is a parameter, zero
    when fewer than two peers fly.

    The peers' soft minimum reads ln(slots)/k below 1 when nobody sees the target (0.12 of
    the indicator for two slots): a small charge for watching alone that, measured over
    eight three-UAV starts, lowered the overlap further than the hard minimum did.

    `pulls[j]` scales the distance pull towards target j (several targets: 1 towards the
    target this aircraft is assigned to, 0 towards the others, `coordinator.assignment`);
    None: every target pulls alike (one target). `gimbal`: the camera is pointed (its
    numbers may be the NLP's parameters; `pan_limited` whether its pan stops enter); it
    points at the assigned target (`kernel.gimbal.aim_choice`), so its view of the others,
    pull 0, reads 1 (unseen).
    """
    stage = effort_cost(u, accel_max, bank_max, w)
    for j, (tgt, team_peers) in enumerate(zip(targets, peers, strict=True)):
        stage += distance_cost(x, tgt, w) if pulls is None else pulls[j] * distance_cost(x, tgt, w)
        clipped, view = own_view(x, u, alt, tgt, cam, sur, gimbal, pan_limited)
        if gimbal is not None and pulls is not None:  # one gimbal points at its own target only
            clipped, view = pulls[j] * clipped + (1 - pulls[j]), pulls[j] * view + (1 - pulls[j])
        stage += w.view * smooth_min([view, team_peers], sur.team_sharpness)
        stage += overlap_cost(clipped, team_peers, w)
    return stage


def team_stage(xs: Sequence[Any], us: Sequence[Any], targets: Sequence[Any], *, alts: Sequence[Any],
               accel_maxes: Sequence[Any], bank_maxes: Sequence[Any], cams: Sequence[Camera], w: Weights,
               sur: Surrogate, gimbals: Sequence[Gimbal | None] | None = None) -> Any:
    """The whole team's stage cost at one grid point (the paper's case-4 team cost): every
    aircraft's effort and distance, the team view once per target, and, with three or more
    aircraft, each aircraft's overlap with the soft minimum of the others, as its agent
    would be charged."""
    stage: Any = 0
    views: list[list[Any]] = [[] for _ in targets]
    clips: list[list[Any]] = [[] for _ in targets]
    for v, (x, u) in enumerate(zip(xs, us, strict=True)):
        stage += effort_cost(u, accel_maxes[v], bank_maxes[v], w)
        for j, tgt in enumerate(targets):
            stage += distance_cost(x, tgt, w)
            g = None if gimbals is None else gimbals[v]
            clipped, view = own_view(x, u, alts[v], tgt, cams[v], sur, g, g is not None and not g.pan_unlimited)
            views[j].append(view)
            clips[j].append(clipped)
    for j in range(len(targets)):
        stage += w.view * smooth_min(views[j], sur.team_sharpness)
        if len(xs) > 2:
            for v in range(len(xs)):
                others = smooth_min(views[j][:v] + views[j][v + 1:], sur.team_sharpness)
                stage += overlap_cost(clips[j][v], others, w)
    return stage
