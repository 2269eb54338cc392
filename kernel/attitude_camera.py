"""The camera seen through the full attitude (NumPy only): the simulator's truth.

The planner's camera (`kernel.models`) turns by heading then roll, pitch zero (docs/design.md §3).
A real airframe also pitches, and its nose points along its body, not along the air
velocity. Here the line of sight goes into the body frame by yaw, pitch and roll
(r_b = R_x(φ) R_y(θ) R_z(ψ) r_n), with the camera fixed to the body as docs/design.md §3 says, at
the aircraft's actual height. With θ = 0 and ψ the heading this is the planner's model.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cloverleaf.kernel.models import Camera


def body_line_of_sight(pos_ne: Any, alt_m: Any, roll: Any, pitch: Any, yaw: Any,
                       target_ne: Any) -> tuple[Any, Any, Any]:
    """Aircraft-to-target vector in body axes; arrays broadcast (e.g. over a run's samples)."""
    d_n, d_e, d_d = target_ne[0] - pos_ne[0], target_ne[1] - pos_ne[1], alt_m
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    # R_z(yaw): heading frame; R_y(pitch): nose up; R_x(roll): right wing down
    x1, y1 = cy * d_n + sy * d_e, -sy * d_n + cy * d_e
    x2, z2 = cp * x1 - sp * d_d, sp * x1 + cp * d_d
    return x2, cr * y1 + sr * z2, -sr * y1 + cr * z2


def in_view_cost(pos_ne: Any, alt_m: Any, roll: Any, pitch: Any, yaw: Any, target_ne: Any,
                 camera: Camera) -> np.ndarray:
    """Exact J_tiv (paper eq. 13) through the full attitude: < 1 exactly when in view."""
    bx, by, bz = body_line_of_sight(pos_ne, alt_m, roll, pitch, yaw, target_ne)
    bz = np.asarray(bz, dtype=float)
    safe = np.where(bz > 0, bz, 1.0)
    jx = (2.0 * camera.focal_px * bx / (camera.width_px * safe)) ** 2
    jy = (2.0 * camera.focal_px * by / (camera.height_px * safe)) ** 2
    return np.where(bz > 0, np.minimum(np.maximum(jx, jy), 1.0), 1.0)


def footprint_centre_ne(pos_ne: Any, alt_m: Any, roll: Any, pitch: Any, yaw: Any) -> np.ndarray:
    """Where the camera's axis (body z) meets flat ground, (2, ...) north/east metres."""
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    # body z in NED: R_z^T R_y^T R_x^T (0, 0, 1)
    d_n = cy * sp * cr + sy * sr
    d_e = sy * sp * cr - cy * sr
    d_d = cp * cr
    return np.array([pos_ne[0] + alt_m * d_n / d_d, pos_ne[1] + alt_m * d_e / d_d])
