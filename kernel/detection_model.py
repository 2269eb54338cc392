"""A camera's detection of a ground target, geolocated through the camera geometry (NumPy only).

A detector finds the target at a pixel; the aircraft knows its own position, height and
attitude only to within their errors. The ground point is the noisy pixel's ray, turned
into NED by the *believed* attitude, from the *believed* position, cut at the *believed*
height (flat ground). Its 1-sigma error, to first order: the angular error
sqrt((σ_px/f)² + σ_att²) times the slant range, stretched by 1/cos of the off-nadir angle
(the ray meets the ground obliquely), the height error times tan(off-nadir), and the
aircraft's own position error, in quadrature. That sigma is what the detection reports,
so a filter fusing it is consistent when the errors are what the settings say.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cloverleaf.kernel.attitude_camera import body_line_of_sight
from cloverleaf.kernel.models import Camera


@dataclass(frozen=True, kw_only=True)
class DetectionSettings:
    """`[detection]` of a scenario: each aircraft's simulated detector."""

    frame_hz: float = 5.0  # frames the detector looks at per second
    p_detect: float = 0.9  # probability that a frame with the target in the image finds it
    pixel_sigma_px: float = 1.0
    attitude_sigma_rad: float = math.radians(0.5)  # roll, pitch and yaw, each
    height_sigma_m: float = 2.0
    position_sigma_m: float = 2.0  # the aircraft's own horizontal position (GNSS), each axis
    false_alarm: float = 0.0  # probability per frame of a detection of nothing, somewhere in the image
    dropout: float = 0.0  # probability a detection is lost before anyone fuses it (a lossy link)
    blind: tuple[tuple[float, float], ...] = ()  # (from, to) mission s: every detector sees nothing (cloud, a reboot)
    seed: int = 23


@dataclass(frozen=True, kw_only=True)
class Cue:
    """A target known only as a region: the truth lies within `radius_m` of the centre, and
    (if given) moves no faster than `vel_bound_m_s`."""

    north_m: float
    east_m: float
    radius_m: float
    vel_bound_m_s: float = 0.0  # 0: no bound given (the filter's default speed sigma)


def body_to_ned(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """The rotation taking body axes to NED: (R_x(φ) R_y(θ) R_z(ψ))ᵀ (kernel.attitude_camera)."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), \
        math.sin(yaw)
    rz = np.array([[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, -sp], [0.0, 1.0, 0.0], [sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, sr], [0.0, -sr, cr]])
    out: np.ndarray = (rx @ ry @ rz).T
    return out


def pixel_of(pos_ne: np.ndarray, height_m: float, attitude: tuple[float, float, float], target_ne: np.ndarray,
             camera: Camera) -> tuple[float, float] | None:
    """The target's image coordinates (focal-plane x, y in pixels from the centre), None behind."""
    bx, by, bz = (float(v) for v in body_line_of_sight(pos_ne, height_m, *attitude, target_ne))
    if bz <= 0:
        return None
    return camera.focal_px * bx / bz, camera.focal_px * by / bz


def ground_point(pixel: tuple[float, float], pos_ne: np.ndarray, height_m: float,
                 attitude: tuple[float, float, float], camera: Camera) -> np.ndarray | None:
    """Where the ray through `pixel` meets flat ground, None if it does not (above the horizon)."""
    ray = body_to_ned(*attitude) @ np.array([pixel[0] / camera.focal_px, pixel[1] / camera.focal_px, 1.0])
    if ray[2] <= 1e-6:
        return None
    out: np.ndarray = np.asarray(pos_ne, float) + height_m * ray[:2] / ray[2]
    return out


def geolocation_sigma_m(pos_ne: np.ndarray, height_m: float, point_ne: np.ndarray, camera: Camera,
                        s: DetectionSettings) -> float:
    """The first-order 1-sigma horizontal error of a ground point seen from this pose."""
    ground = float(np.hypot(*(np.asarray(point_ne) - np.asarray(pos_ne))))
    off = math.atan2(ground, max(height_m, 1.0))  # off-nadir angle of the ray
    slant = math.hypot(ground, height_m)
    angular = math.hypot(s.pixel_sigma_px / camera.focal_px, s.attitude_sigma_rad)
    return math.sqrt(s.position_sigma_m ** 2 + (slant * angular / math.cos(off)) ** 2
                     + (s.height_sigma_m * math.tan(off)) ** 2)


def geolocate(pixel: tuple[float, float], pos_ne: np.ndarray, height_m: float, attitude: tuple[float, float, float],
              camera: Camera, s: DetectionSettings, rng: np.random.Generator) -> tuple[np.ndarray, float] | None:
    """The detection a camera reports for a target seen at `pixel` (true pose given): the
    pixel, attitude, height and position each disturbed by their errors; (N, E), sigma."""
    px = (pixel[0] + rng.normal(0.0, s.pixel_sigma_px), pixel[1] + rng.normal(0.0, s.pixel_sigma_px))
    att = tuple(a + rng.normal(0.0, s.attitude_sigma_rad) for a in attitude)
    h = max(height_m + rng.normal(0.0, s.height_sigma_m), 1.0)
    pos = np.asarray(pos_ne, float) + rng.normal(0.0, s.position_sigma_m, 2)
    point = ground_point(px, pos, h, (att[0], att[1], att[2]), camera)
    if point is None:
        return None
    return point, geolocation_sigma_m(pos, h, point, camera, s)
