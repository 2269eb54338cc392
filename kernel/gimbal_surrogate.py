"""The planner's smooth view of a gimballed camera (docs/design.md §14), CasADi or NumPy.

The planner plans the aircraft; the gimbal controller points the camera (`kernel.gimbal`).
So the planner's view of a pointed camera assumes the gimbal aims at the target as well as
its limits allow, and asks only whether that aim puts the target in a useful image:

- reach: the line of sight's angle from nadir, alpha, against the tilt limit. Past it the
  target sits (alpha - tilt_max) off the boresight along the image's long side, at the edge
  when that equals the half field of view; J_reach = (max(alpha - tilt_max, 0) / half_x)^2
  is 1 there exactly, as the exact J_tiv is.
- resolution: J_range = (slant / range_max)^8, 1 exactly at the resolution limit's slant
  range (gsd_max_m * focal_px) and small well inside it (0.17 at 80 %).
- pan limits (if not unlimited): the bearing from the nose past a pan stop, seen across the
  image's short side, J_pan = (sin(alpha) * excess / half_y)^2 (an approximation: the
  stops are rarely what limits a surveillance gimbal).

They are combined by the log-sum-exp maximum and clipped at 1 with the softplus, as the
fixed camera's J_tiv is (`kernel.models.target_in_view_surrogate_parts`). The guide term
is the line of sight's (1 - cos alpha) / 2: from anywhere, closer pays a little.
The rate limit is left out: 60 deg/s re-points the camera in well under one node.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from cloverleaf.kernel.gimbal import Gimbal
from cloverleaf.kernel.models import PSI, Camera, Surrogate, smooth_max2


def _is_symbolic(*values: Any) -> bool:
    return any(isinstance(v, (ca.SX, ca.MX, ca.DM)) for v in values)


def _softplus(z: Any, sym: bool) -> Any:
    """log(1 + exp(z)) without overflow (as `kernel.models`' own)."""
    if sym:
        return ca.fmax(z, 0.0) + ca.log1p(ca.exp(-ca.fabs(z)))
    return np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))


def gimbal_view_parts(x: Any, alt_m: Any, target_ne_m: Any, camera: Camera, g: Gimbal, sur: Surrogate,
                      pan_limited: bool | None = None) -> tuple[Any, Any]:
    """(smooth J_tiv of the pointed camera in [0, 1], guide measure in [0, 1]).

    `g`'s fields may be CasADi symbols (the NLP's parameters); `pan_limited` then says
    whether the pan stops enter (a structural choice; None: from `g`)."""
    sym = _is_symbolic(x, alt_m, target_ne_m, *_fields(g), camera.width_px, camera.focal_px)
    sqrt, atan2, cos, sin = (ca.sqrt, ca.atan2, ca.cos, ca.sin) if sym else (np.sqrt, np.arctan2, np.cos, np.sin)
    atan = ca.atan if sym else np.arctan
    d_n, d_e = target_ne_m[0] - x[0], target_ne_m[1] - x[1]
    ground = sqrt(d_n**2 + d_e**2 + sur.depth_eps_m2)
    slant2 = ground**2 + alt_m**2
    alpha = atan2(ground, alt_m)
    k = sur.clip_sharpness
    half_x = atan(camera.width_px / (2.0 * camera.focal_px))
    half_y = atan(camera.height_px / (2.0 * camera.focal_px))
    excess = _softplus(k * (alpha - g.tilt_max_rad), sym) / k
    j = smooth_max2((excess / half_x) ** 2, (slant2 / (g.gsd_max_m * camera.focal_px) ** 2) ** 4, sur.max_sharpness)
    limited = (not g.pan_unlimited) if pan_limited is None else pan_limited
    if limited:
        c, s = cos(x[PSI]), sin(x[PSI])
        bearing = atan2(-s * d_n + c * d_e, c * d_n + s * d_e)  # from the nose, right positive
        past = _softplus(k * (bearing - g.pan_max_rad), sym) / k + _softplus(k * (g.pan_min_rad - bearing), sym) / k
        j = smooth_max2(j, (sin(alpha) * past / half_y) ** 2, sur.max_sharpness)
    clipped = 1.0 - _softplus(k * (1.0 - j), sym) / k
    guide = 0.5 * (1.0 - alt_m / sqrt(slant2))
    return clipped, guide


def _fields(g: Gimbal) -> tuple[Any, ...]:
    return tuple(getattr(g, n) for n in Gimbal.names())


def gimbal_view_surrogate(x: Any, alt_m: Any, target_ne_m: Any, camera: Camera, g: Gimbal, sur: Surrogate,
                          pan_limited: bool | None = None) -> Any:
    """Smooth stand-in for the pointed camera's J_tiv, guide included (as `target_in_view_surrogate`)."""
    clipped, guide = gimbal_view_parts(x, alt_m, target_ne_m, camera, g, sur, pan_limited)
    return clipped + sur.guide * guide
