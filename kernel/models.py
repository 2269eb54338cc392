"""Pure model functions shared by the planner (CasADi SX) and the simulator (NumPy).

Every function here takes either CasADi symbols or NumPy arrays and returns the same
kind. NumPy inputs may carry extra trailing axes (e.g. a state of shape (4, n)), so the
metrics can evaluate whole runs at once. Frames and units follow docs/design.md §1: NED about the
home point, metres, seconds, radians; heading from North clockwise; bank right-wing-down.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any, TypeVar

import casadi as ca
import numpy as np

GRAVITY_M_S2 = 9.80665

# State and control layout, used by every module that slices vectors.
N, E, V, PSI = 0, 1, 2, 3  # state x = (north_m, east_m, airspeed_m_s, heading_rad)
ACC, BANK = 0, 1  # control u = (accel_m_s2, bank_rad)
NX, NU = 4, 2


def _is_symbolic(*values: Any) -> bool:
    return any(isinstance(v, (ca.SX, ca.MX, ca.DM)) for v in values)


def _stack(rows: Sequence[Any], symbolic: bool) -> Any:
    return ca.vertcat(*rows) if symbolic else np.stack(np.broadcast_arrays(*rows))


_P = TypeVar("_P", bound="Packed")


class Packed:
    """Model data that packs itself into a flat vector of numbers and back, in field order.

    The one place the NLP's parameter vector, the wire messages and the run record get a
    camera's (or the weights', the surrogate's) numbers from: add a field to the class and
    all three follow. `unpack` also takes CasADi symbols, so the NLP reads its parameters
    with the same field names.
    """

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))  # type: ignore[arg-type]

    @classmethod
    def size(cls) -> int:
        return len(cls.names())

    def pack(self) -> tuple[float, ...]:
        return tuple(float(getattr(self, n)) for n in self.names())

    @classmethod
    def unpack(cls: type[_P], values: Sequence[Any]) -> _P:
        if len(values) != cls.size():
            raise ValueError(f"{cls.__name__} packs {cls.size()} numbers, got {len(values)}")
        return cls(**dict(zip(cls.names(), values, strict=True)))


@dataclass(frozen=True, kw_only=True)
class Limits(Packed):
    """Per-vehicle flight envelope (paper Table 1, converted to SI)."""

    speed_min_m_s: float = 11.176
    speed_max_m_s: float = 26.822
    accel_max_m_s2: float = 3.048
    bank_max_rad: float = float(np.deg2rad(30.0))
    # how fast the airframe can roll; the plan's bank changes no faster between nodes
    # (inf: the paper's model, bank is a free control)
    bank_rate_max_rad_s: float = float("inf")


@dataclass(frozen=True, kw_only=True)
class Camera(Packed):
    """Down-looking, body-fixed pinhole camera; the long image side lies along body x."""

    width_px: float = 2048.0
    height_px: float = 1536.0
    focal_px: float = 2048.0 * 5.8 / 5.76
    # The body pitch the planner assumes (nose up > 0): 0 is the level model of docs/design.md §3; a real
    # airframe flies at its trim angle of attack, which tilts a body-fixed camera back.
    pitch_rad: float = 0.0


# --------------------------------------------------------------------------- dynamics


def aircraft_rhs(x: Any, u: Any, wind_ne: Any) -> Any:
    """Constant-altitude kinematics with wind (docs/design.md §2, paper eq. 10/14)."""
    sym = _is_symbolic(x, u, wind_ne)
    cos, sin, tan = (ca.cos, ca.sin, ca.tan) if sym else (np.cos, np.sin, np.tan)
    speed, heading, bank = x[V], x[PSI], u[BANK]
    return _stack(
        [
            speed * cos(heading) + wind_ne[0],
            speed * sin(heading) + wind_ne[1],
            u[ACC],
            GRAVITY_M_S2 * tan(bank) / speed,
        ],
        sym,
    )


def target_position(pos_ne_m: Any, vel_ne_m_s: Any, dt_s: Any) -> Any:
    """Constant-velocity ground target `dt_s` after a fix at `pos_ne_m`."""
    sym = _is_symbolic(pos_ne_m, vel_ne_m_s, dt_s)
    return _stack(
        [pos_ne_m[0] + vel_ne_m_s[0] * dt_s, pos_ne_m[1] + vel_ne_m_s[1] * dt_s], sym
    )


def rk4_step(x: np.ndarray, u_of_t: Any, t_s: float, dt_s: float, wind_ne: np.ndarray) -> np.ndarray:
    """One classical RK4 step of `aircraft_rhs`; `u_of_t(t)` gives the control at time t."""
    u0, um, u1 = u_of_t(t_s), u_of_t(t_s + 0.5 * dt_s), u_of_t(t_s + dt_s)
    k1 = aircraft_rhs(x, u0, wind_ne)
    k2 = aircraft_rhs(x + 0.5 * dt_s * k1, um, wind_ne)
    k3 = aircraft_rhs(x + 0.5 * dt_s * k2, um, wind_ne)
    k4 = aircraft_rhs(x + dt_s * k3, u1, wind_ne)
    out: np.ndarray = x + dt_s / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return out


# ----------------------------------------------------------------------------- camera


def line_of_sight_body(x: Any, bank_rad: Any, alt_m: Any, target_ne_m: Any,
                       pitch_rad: Any = 0.0) -> tuple[Any, Any, Any]:
    """Aircraft-to-target vector in the body frame: R_x(bank) R_z(heading) r_ned (docs/design.md §3),
    or R_x(bank) R_y(pitch) R_z(heading) r_ned with a pitch (a literal 0 keeps the form of docs/design.md §3)."""
    sym = _is_symbolic(x, bank_rad, alt_m, target_ne_m, pitch_rad)
    cos, sin = (ca.cos, ca.sin) if sym else (np.cos, np.sin)
    d_n = target_ne_m[0] - x[N]
    d_e = target_ne_m[1] - x[E]
    c_psi, s_psi = cos(x[PSI]), sin(x[PSI])
    c_phi, s_phi = cos(bank_rad), sin(bank_rad)
    fwd = c_psi * d_n + s_psi * d_e
    right = -s_psi * d_n + c_psi * d_e
    down = alt_m
    if not (isinstance(pitch_rad, (int, float)) and pitch_rad == 0):
        c_th, s_th = cos(pitch_rad), sin(pitch_rad)
        fwd, down = c_th * fwd - s_th * alt_m, s_th * fwd + c_th * alt_m
    r_bx = fwd
    r_by = c_phi * right + s_phi * down
    r_bz = -s_phi * right + c_phi * down
    return r_bx, r_by, r_bz


def target_in_view_cost(x: Any, bank_rad: Any, alt_m: Any, target_ne_m: Any, camera: Camera) -> Any:
    """Exact J_tiv of paper eq. 13: 0 at the image centre, 1 at the edge and beyond.

    The target is in view exactly when the result is < 1. Not differentiable: the
    optimiser uses `target_in_view_surrogate`; every reported figure uses this one.
    """
    sym = _is_symbolic(x, bank_rad, alt_m, target_ne_m)
    r_bx, r_by, r_bz = line_of_sight_body(x, bank_rad, alt_m, target_ne_m, camera.pitch_rad)
    if sym:
        safe_z = ca.if_else(r_bz > 0, r_bz, 1.0)
        jx = (2.0 * camera.focal_px * r_bx / (camera.width_px * safe_z)) ** 2
        jy = (2.0 * camera.focal_px * r_by / (camera.height_px * safe_z)) ** 2
        return ca.if_else(r_bz > 0, ca.fmin(ca.fmax(jx, jy), 1.0), 1.0)
    r_bz = np.asarray(r_bz, dtype=float)
    safe_z = np.where(r_bz > 0, r_bz, 1.0)
    jx = (2.0 * camera.focal_px * r_bx / (camera.width_px * safe_z)) ** 2
    jy = (2.0 * camera.focal_px * r_by / (camera.height_px * safe_z)) ** 2
    return np.where(r_bz > 0, np.minimum(np.maximum(jx, jy), 1.0), 1.0)


@dataclass(frozen=True, kw_only=True)
class Surrogate(Packed):
    """Sharpness of the smooth J_tiv used inside the NLP.

    `max_sharpness` sets the log-sum-exp max of the two image axes (bias <= ln2/k),
    `clip_sharpness` the softplus clip at 1 (error <= exp(-k*|1-J|)/k), and
    `team_sharpness` the soft minimum over aircraft (bias <= ln(n)/k).
    """

    max_sharpness: float = 30.0
    clip_sharpness: float = 30.0
    team_sharpness: float = 30.0
    depth_eps_m2: float = 1.0
    guide: float = 0.05

    def error_bound(self, margin: float) -> float:
        """Bound on |surrogate - exact| where the exact value is >= `margin` from 1."""
        return float(
            np.log(2.0) / self.max_sharpness
            + np.exp(-self.clip_sharpness * margin) / self.clip_sharpness
            + self.guide
        )


def _softplus(z: Any, sym: bool) -> Any:
    if sym:
        return ca.fmax(z, 0.0) + ca.log1p(ca.exp(-ca.fabs(z)))
    return np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))


def smooth_max2(a: Any, b: Any, k: float) -> Any:
    """log(exp(k a) + exp(k b)) / k, written so it never overflows."""
    sym = _is_symbolic(a, b)
    return (ca.fmax(a, b) if sym else np.maximum(a, b)) + _softplus(-k * abs(a - b), sym) / k


def smooth_min(values: Sequence[Any], k: float) -> Any:
    """Soft minimum -log(sum exp(-k v)) / k, shifted by the hard minimum for stability."""
    sym = _is_symbolic(*values)
    if sym:
        m = values[0]
        for v in values[1:]:
            m = ca.fmin(m, v)
        total = 0
        for v in values:
            total = total + ca.exp(-k * (v - m))
        return m - ca.log(total) / k
    arr = np.stack(np.broadcast_arrays(*values))
    m = arr.min(axis=0)
    return m - np.log(np.exp(-k * (arr - m)).sum(axis=0)) / k


def target_in_view_surrogate_parts(
    x: Any, bank_rad: Any, alt_m: Any, target_ne_m: Any, camera: Camera, sur: Surrogate
) -> tuple[Any, Any]:
    """(smooth J_tiv in [0, 1], camera off-axis measure (1 - cos)/2 in [0, 1]).

    Squared projections over (r_bz^2 + eps) replace the division, so the expression is
    finite everywhere. Targets behind the image plane (r_bz <= 0) still come out >= 1
    because for |bank| < ~69 deg the lateral ratio there exceeds the image half-height.
    """
    sym = _is_symbolic(x, bank_rad, alt_m, target_ne_m)
    r_bx, r_by, r_bz = line_of_sight_body(x, bank_rad, alt_m, target_ne_m, camera.pitch_rad)
    depth2 = r_bz**2 + sur.depth_eps_m2
    jx = (2.0 * camera.focal_px / camera.width_px) ** 2 * r_bx**2 / depth2
    jy = (2.0 * camera.focal_px / camera.height_px) ** 2 * r_by**2 / depth2
    j = smooth_max2(jx, jy, sur.max_sharpness)
    k = sur.clip_sharpness
    clipped = 1.0 - _softplus(k * (1.0 - j), sym) / k
    sqrt = ca.sqrt if sym else np.sqrt
    off_axis = 0.5 * (1.0 - r_bz / sqrt(r_bx**2 + r_by**2 + r_bz**2 + sur.depth_eps_m2))
    return clipped, off_axis


def target_in_view_surrogate(
    x: Any, bank_rad: Any, alt_m: Any, target_ne_m: Any, camera: Camera, sur: Surrogate
) -> Any:
    """Smooth stand-in for `target_in_view_cost` used by the optimiser.

    The exact cost is flat outside the image, which leaves a gradient solver no hint that
    a fly-over would pay; a small term in the camera's off-axis angle (weight `guide`)
    points the camera at the target from anywhere.
    """
    clipped, off_axis = target_in_view_surrogate_parts(x, bank_rad, alt_m, target_ne_m, camera, sur)
    return clipped + sur.guide * off_axis


def footprint_ne(x: np.ndarray, bank_rad: float, alt_m: float, camera: Camera) -> np.ndarray:
    """Ground corners (4, 2) of the camera footprint, for plots (NumPy only)."""
    half_x = camera.width_px / (2.0 * camera.focal_px)
    half_y = camera.height_px / (2.0 * camera.focal_px)
    c_psi, s_psi = np.cos(x[PSI]), np.sin(x[PSI])
    c_phi, s_phi = np.cos(bank_rad), np.sin(bank_rad)
    c_th, s_th = np.cos(camera.pitch_rad), np.sin(camera.pitch_rad)
    # body -> NED is the transpose of R_x(phi) R_y(theta) R_z(psi)
    r_body_to_ned = (
        np.array([[c_psi, s_psi, 0.0], [-s_psi, c_psi, 0.0], [0.0, 0.0, 1.0]]).T
        @ np.array([[c_th, 0.0, -s_th], [0.0, 1.0, 0.0], [s_th, 0.0, c_th]]).T
        @ np.array([[1.0, 0.0, 0.0], [0.0, c_phi, s_phi], [0.0, -s_phi, c_phi]]).T
    )
    corners = []
    for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
        ray = r_body_to_ned @ np.array([sx * half_x, sy * half_y, 1.0])
        scale = alt_m / ray[2]
        corners.append([x[N] + scale * ray[0], x[E] + scale * ray[1]])
    return np.array(corners)
