"""docs/design.md §7 figures from a recorded run, always with the exact J_tiv indicator."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cloverleaf.kernel.attitude_camera import in_view_cost
from cloverleaf.kernel.gimbal import Gimbal, pointed_footprint_ne, pointed_in_view_cost
from cloverleaf.kernel.models import PSI, Camera, footprint_ne, target_in_view_cost


@dataclass(frozen=True)
class Track:
    """One vehicle's sampled truth: times (m,), states (4, m), bank (m,). A flight-model
    vehicle also has its attitude (roll, pitch, yaw: (3, m)) and true height (m,); its
    camera is then seen through them (kernel.attitude_camera). A gimballed camera has its
    gimbal and its angles (tilt, pan: (2, m)); only its yaw and height then matter."""

    t_s: np.ndarray
    states: np.ndarray
    bank_rad: np.ndarray
    alt_m: float
    camera: Camera
    attitude: np.ndarray | None = None
    height_m: np.ndarray | None = None
    gimbal: Gimbal | None = None
    gimbal_rad: np.ndarray | None = None


def in_view(track: Track, target_ne: np.ndarray) -> np.ndarray:
    """Boolean (m,): target (2, m) inside the image at each sample (J_tiv < 1); a gimballed
    camera's from its actual angles, and only within its resolution limit."""
    if track.gimbal is not None and track.gimbal_rad is not None:
        yaw = track.attitude[2] if track.attitude is not None else track.states[PSI]
        height = track.height_m if track.height_m is not None else track.alt_m
        tilt, pan = track.gimbal_rad
        return pointed_in_view_cost(track.states[:2], height, yaw, tilt, pan, target_ne, track.camera,
                                    track.gimbal) < 1.0
    if track.attitude is not None and track.height_m is not None:
        roll, pitch, yaw = track.attitude
        return in_view_cost(track.states[:2], track.height_m, roll, pitch, yaw, target_ne, track.camera) < 1.0
    return np.asarray(target_in_view_cost(track.states, track.bank_rad, track.alt_m, target_ne, track.camera)) < 1.0


def footprint_at(track: Track, k: int) -> np.ndarray:
    """Ground corners (4, 2) of the camera's footprint at sample k, for plots and maps: a
    gimbal's pointed one from its actual angles (cut at its resolution range), else the
    roll-and-heading camera's."""
    if track.gimbal is not None and track.gimbal_rad is not None:
        yaw = track.attitude[2, k] if track.attitude is not None else track.states[PSI, k]
        height = track.height_m[k] if track.height_m is not None else track.alt_m
        return pointed_footprint_ne(track.states[:2, k], float(height), float(yaw), float(track.gimbal_rad[0, k]),
                                    float(track.gimbal_rad[1, k]), track.camera, track.gimbal.range_max_m(track.camera))
    return footprint_ne(track.states[:, k], float(track.bank_rad[k]), track.alt_m, track.camera)


def first_sight_index(views: np.ndarray) -> int | None:
    """First sample at which any vehicle sees the target; views is (n_vehicles, m)."""
    any_view = views.any(axis=0)
    idx = np.flatnonzero(any_view)
    return int(idx[0]) if idx.size else None


def coverage_overlap(views: np.ndarray, start: int | None, stop: int | None = None) -> tuple[float, float]:
    """Fractions of samples [start, stop) seen by >= 1 and by >= 2 vehicles."""
    if start is None:
        return 0.0, 0.0
    window = views[:, start:stop]
    if window.shape[1] == 0:
        return 0.0, 0.0
    count = window.sum(axis=0)
    return float(np.mean(count >= 1)), float(np.mean(count >= 2))


def ranges_m(track: Track, target_ne: np.ndarray) -> np.ndarray:
    out: np.ndarray = np.hypot(track.states[0] - target_ne[0], track.states[1] - target_ne[1])
    return out


def percentiles_ms(times_s: list[float]) -> dict[str, float]:
    if not times_s:
        return {"median": float("nan"), "p95": float("nan"), "max": float("nan")}
    arr = np.asarray(times_s) * 1e3
    return {"median": float(np.median(arr)), "p95": float(np.percentile(arr, 95)), "max": float(arr.max())}
