"""A two-axis gimballed camera: its limits, its aim, its rate-limited motion and its exact view.

Angles (docs/design.md §12): tilt from nadir (0 looks straight down), pan relative to the
aircraft's nose (yaw), right positive. The mount is roll/pitch stabilised as ArduPilot's is:
the body's roll and pitch do not move the boresight, its yaw does. ArduPilot's mount pitch
(deg, negative down) is tilt - 90; its body-frame yaw is pan. The image is the same pinhole
camera as the fixed one (`kernel.models.Camera`), its long side along the direction the
gimbal tilts (at tilt 0, pan 0 it is the fixed camera of a level aircraft).

Every function takes NumPy arrays that broadcast (a run's samples at once); the line of sight
also takes CasADi symbols (the planner's smooth term is in `kernel.gimbal_surrogate`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from cloverleaf.kernel.models import Camera, Packed

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True, kw_only=True)
class Gimbal(Packed):
    """Limits of a two-axis stabilised mount and the resolution a view needs to count."""

    tilt_max_rad: float = float(np.deg2rad(60.0))  # furthest from nadir the boresight can point
    pan_min_rad: float = -np.pi  # relative to the nose, right positive; (-pi, pi): unlimited
    pan_max_rad: float = np.pi
    rate_max_rad_s: float = float(np.deg2rad(60.0))  # each axis
    # metres per pixel at the target (slant range / focal_px) beyond which a view is worthless
    gsd_max_m: float = 0.25

    @property
    def pan_unlimited(self) -> bool:
        return self.pan_max_rad - self.pan_min_rad >= TWO_PI - 1e-9

    def range_max_m(self, camera: Camera) -> float:
        """The slant range at which one pixel spans `gsd_max_m` on the target."""
        return float(self.gsd_max_m * camera.focal_px)


def ground_reach_m(alt_m: float, camera: Camera, g: Gimbal) -> float:
    """How far (ground distance) a target can be and still be held in view at `alt_m`: within
    the resolution range, and within the tilt limit plus the half field along the image's
    long side (0: at this height the resolution limit is never met)."""
    rmax = g.range_max_m(camera)
    if rmax <= alt_m:
        return 0.0
    cone = min(g.tilt_max_rad + float(np.arctan(camera.width_px / (2.0 * camera.focal_px))), np.deg2rad(89.0))
    return float(min(np.sqrt(rmax**2 - alt_m**2), alt_m * np.tan(cone)))


def wrap_pi(angle: Any) -> Any:
    """Angle into [-pi, pi)."""
    return (np.asarray(angle, dtype=float) + np.pi) % TWO_PI - np.pi


def _clip_pan(pan: Any, g: Gimbal) -> Any:
    """A wanted pan (wrapped) onto the pan limits: the nearer limit, measured round the circle."""
    pan = wrap_pi(pan)
    if g.pan_unlimited:
        return pan
    inside = (pan >= g.pan_min_rad) & (pan <= g.pan_max_rad)
    to_min = np.abs(wrap_pi(pan - g.pan_min_rad))
    to_max = np.abs(wrap_pi(pan - g.pan_max_rad))
    return np.where(inside, pan, np.where(to_min <= to_max, g.pan_min_rad, g.pan_max_rad))


def gimbal_aim(pos_ne: Any, alt_m: Any, yaw_rad: Any, target_ne: Any, g: Gimbal) -> tuple[Any, Any]:
    """(tilt, pan) that centre `target_ne` in the image, clipped to the limits.

    Straight above the target the pan is free; it is then kept at 0 (the nose)."""
    d_n = np.asarray(target_ne[0] - pos_ne[0], dtype=float)
    d_e = np.asarray(target_ne[1] - pos_ne[1], dtype=float)
    ground = np.hypot(d_n, d_e)
    tilt = np.minimum(np.arctan2(ground, alt_m), g.tilt_max_rad)
    pan = np.where(ground > 1e-9, np.arctan2(d_e, d_n) - yaw_rad, 0.0)
    return tilt, _clip_pan(pan, g)


def aim_choice(pos_ne: Any, targets_ne: Sequence[Any], pulls: Sequence[float] | None = None) -> int:
    """Which target one gimbal points at: the one the aircraft is assigned to (the largest
    distance pull, `coordinator.assignment`), without an assignment the nearest."""
    if pulls is not None and len(pulls) == len(targets_ne) and max(pulls) > min(pulls):
        return int(np.argmax(pulls))
    return int(np.argmin([np.hypot(t[0] - pos_ne[0], t[1] - pos_ne[1]) for t in targets_ne]))


def gimbal_follow(tilt: Any, pan: Any, want_tilt: Any, want_pan: Any, dt_s: float,
                  g: Gimbal) -> tuple[Any, Any]:
    """One step of at most `rate_max_rad_s * dt_s` per axis towards the wanted angles.

    An unlimited pan turns the short way round; a limited one cannot pass behind its stops,
    so it moves straight between them."""
    step = g.rate_max_rad_s * dt_s
    want_tilt = np.clip(want_tilt, 0.0, g.tilt_max_rad)
    new_tilt = np.clip(tilt + np.clip(want_tilt - tilt, -step, step), 0.0, g.tilt_max_rad)
    want_pan = _clip_pan(want_pan, g)
    if g.pan_unlimited:
        new_pan = wrap_pi(pan + np.clip(wrap_pi(want_pan - pan), -step, step))
    else:
        new_pan = np.clip(pan + np.clip(want_pan - pan, -step, step), g.pan_min_rad, g.pan_max_rad)
    return new_tilt, new_pan


def gimbal_line_of_sight(pos_ne: Any, alt_m: Any, yaw_rad: Any, tilt_rad: Any, pan_rad: Any,
                         target_ne: Any) -> tuple[Any, Any, Any]:
    """Aircraft-to-target vector in the pointed camera's axes (x: image long side, z: boresight).

    The camera frame is the level frame turned to yaw + pan, then tilted forward about its
    right axis: boresight (sin t, 0, cos t), image x (cos t, 0, -sin t) in that frame."""
    sym = isinstance(yaw_rad, (ca.SX, ca.MX)) or isinstance(pan_rad, (ca.SX, ca.MX)) \
        or isinstance(pos_ne[0], (ca.SX, ca.MX))
    cos, sin = (ca.cos, ca.sin) if sym else (np.cos, np.sin)
    d_n, d_e = target_ne[0] - pos_ne[0], target_ne[1] - pos_ne[1]
    heading = yaw_rad + pan_rad
    c_h, s_h, c_t, s_t = cos(heading), sin(heading), cos(tilt_rad), sin(tilt_rad)
    fwd = c_h * d_n + s_h * d_e
    right = -s_h * d_n + c_h * d_e
    return c_t * fwd - s_t * alt_m, right, s_t * fwd + c_t * alt_m


def camera_attitude(yaw_rad: Any, tilt_rad: Any, pan_rad: Any) -> tuple[Any, Any, Any]:
    """The pointed camera as a body-fixed camera's (roll, pitch, yaw) of `kernel.attitude_camera`:
    its frame is R_y(tilt) R_z(yaw + pan), so the detector's geometry (`kernel.detection_model`)
    sees through the gimbal unchanged."""
    return 0.0 * tilt_rad, tilt_rad, yaw_rad + pan_rad


def pointed_in_view_cost(pos_ne: Any, alt_m: Any, yaw_rad: Any, tilt_rad: Any, pan_rad: Any,
                         target_ne: Any, camera: Camera, g: Gimbal) -> np.ndarray:
    """Exact J_tiv (paper eq. 13) in the pointed camera's image: < 1 exactly when in view.

    1 also when the target is beyond the resolution limit (slant range / focal_px > gsd_max_m):
    the target is in the image but too few pixels cover it to count as seen."""
    cx, cy, cz = gimbal_line_of_sight(pos_ne, alt_m, yaw_rad, tilt_rad, pan_rad, target_ne)
    cz = np.asarray(cz, dtype=float)
    safe = np.where(cz > 0, cz, 1.0)
    jx = (2.0 * camera.focal_px * cx / (camera.width_px * safe)) ** 2
    jy = (2.0 * camera.focal_px * cy / (camera.height_px * safe)) ** 2
    slant = np.sqrt(np.asarray(cx, dtype=float) ** 2 + np.asarray(cy) ** 2 + cz**2)
    resolved = slant <= g.range_max_m(camera)
    return np.where((cz > 0) & resolved, np.minimum(np.maximum(jx, jy), 1.0), 1.0)


def pointed_footprint_ne(pos_ne: Any, alt_m: float, yaw_rad: float, tilt_rad: float, pan_rad: float,
                         camera: Camera, range_m: float | None = None) -> np.ndarray:
    """Ground corners (4, 2) of the pointed camera's footprint, for plots and maps (NumPy only).

    A corner ray is cut at the slant range `range_m` (a gimbal's resolution range: what lies
    beyond is not seen) and never beyond 20 altitudes (a ray near or above the horizon)."""
    half_x = camera.width_px / (2.0 * camera.focal_px)
    half_y = camera.height_px / (2.0 * camera.focal_px)
    h, t = yaw_rad + pan_rad, tilt_rad
    # camera axes in NED: x (cos t, 0, -sin t), y (0, 1, 0), z (sin t, 0, cos t) in the turned frame
    turn = np.array([[np.cos(h), -np.sin(h), 0.0], [np.sin(h), np.cos(h), 0.0], [0.0, 0.0, 1.0]])
    axes = turn @ np.array([[np.cos(t), 0.0, np.sin(t)], [0.0, 1.0, 0.0], [-np.sin(t), 0.0, np.cos(t)]])
    corners = []
    for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
        ray = axes @ np.array([sx * half_x, sy * half_y, 1.0])
        scale = min(alt_m / ray[2] if ray[2] > 1e-6 else np.inf, 20.0 * alt_m / max(np.hypot(ray[0], ray[1]), 1e-9))
        if range_m is not None:
            scale = min(scale, range_m / float(np.linalg.norm(ray)))
        corners.append([pos_ne[0] + scale * ray[0], pos_ne[1] + scale * ray[1]])
    return np.array(corners)
