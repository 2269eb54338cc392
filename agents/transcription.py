"""Hermite–Simpson transcription of one aircraft's horizon, and the numbers around it.

Builds the CasADi pieces every planner needs from the pure formulas of
`kernel.collocation`: the defects, the collocation midpoints and the states and controls
on the quadrature grid; the variable bounds; the straight-line guess; the heading unwrap
that keeps a long run well scaled; and the unpacking of a solution into node arrays.
The per-agent planner and the central joint NLP both assemble from these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from cloverleaf.kernel.collocation import hermite_eval, midpoint_control, midpoint_slope, midpoint_state
from cloverleaf.kernel.models import ACC, BANK, NU, NX, PSI, Limits, V, aircraft_rhs


@dataclass(frozen=True)
class Transcription:
    """One aircraft's Hermite–Simpson defects, its collocation midpoints, and its states
    and controls on the quadrature grid (`samples` equal steps per segment)."""

    defects: list[Any]
    midpoints: list[Any]
    grid_x: list[Any]
    grid_u: list[Any]


def transcribe(X: ca.SX, U: ca.SX, wind: ca.SX, seg: Any, samples: int = 2) -> Transcription:
    """Transcription of node states X (4, n+1) and controls U (2, n+1)."""
    n = X.shape[1] - 1
    def rhs(x: Any, u: Any) -> Any:
        return aircraft_rhs(x, u, wind)

    F = [rhs(X[:, i], U[:, i]) for i in range(n + 1)]
    defects, mids, grid_x, grid_u = [], [], [], []
    for i in range(n):
        x_c = midpoint_state(X[:, i], X[:, i + 1], F[i], F[i + 1], seg)
        u_c = midpoint_control(U[:, i], U[:, i + 1])
        defects.append(rhs(x_c, u_c) - midpoint_slope(X[:, i], X[:, i + 1], F[i], F[i + 1], seg))
        mids.append(x_c)
        for k in range(samples):
            tau = k / samples
            if k == 0:
                grid_x.append(X[:, i])
            elif 2 * k == samples:
                grid_x.append(x_c)  # the cubic at tau = 1/2 is the collocation midpoint
            else:
                grid_x.append(hermite_eval(X[:, i], X[:, i + 1], F[i], F[i + 1], seg, tau))
            grid_u.append(u_c if 2 * k == samples else (1 - tau) * U[:, i] + tau * U[:, i + 1])
    grid_x.append(X[:, n])
    grid_u.append(U[:, n])
    return Transcription(defects, mids, grid_x, grid_u)


def midpoint_speed_limits(midpoints: list[Any], lim: Limits) -> tuple[list[Any], np.ndarray, np.ndarray]:
    """Constraint rows keeping the speed inside its limits at every segment midpoint.

    The node bounds alone let a linear acceleration take the cubic speed below stall
    between two nodes (decelerate early, accelerate late): a plan the aircraft cannot fly,
    which the simulator and the bridge then clip.
    """
    n = len(midpoints)
    rows = [x_c[V] for x_c in midpoints]
    return rows, np.full(n, lim.speed_min_m_s), np.full(n, lim.speed_max_m_s)


def segment_speed_limits(X: Any, U: Any, seg: Any, lim: Limits) -> tuple[list[Any], np.ndarray, np.ndarray]:
    """Constraint rows keeping the speed inside its limits over every whole segment.

    With a linear acceleration the speed between nodes i and i+1 is a quadratic whose
    Bernstein control points are V_i, V_i + a_i T/2 and V_{i+1}; the quadratic lies in
    their convex hull, so bounding the middle one (the nodes are bounded already) keeps
    the speed the aircraft is asked to fly in the band everywhere, not only at nodes and
    midpoints. The rows are linear; at the band's edge they say "no further acceleration".
    """
    n = X.shape[1] - 1
    rows = [X[V, i] + U[ACC, i] * seg / 2 for i in range(n)]
    return rows, np.full(n, lim.speed_min_m_s), np.full(n, lim.speed_max_m_s)


def bank_rate_limits(U: Any, seg: Any, lim: Limits) -> tuple[list[Any], np.ndarray, np.ndarray]:
    """Constraint rows keeping the bank's change over each segment within the roll rate
    the airframe has (the bank is linear between nodes); none for an unlimited rate."""
    if not math.isfinite(lim.bank_rate_max_rad_s):
        return [], np.zeros(0), np.zeros(0)
    n = U.shape[1] - 1
    rows = [(U[BANK, i + 1] - U[BANK, i]) / seg for i in range(n)]
    return rows, np.full(n, -lim.bank_rate_max_rad_s), np.full(n, lim.bank_rate_max_rad_s)


def state_bounds(lim: Limits, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    lb = np.tile([-np.inf, -np.inf, lim.speed_min_m_s, -np.inf], (n_nodes, 1)).ravel()
    ub = np.tile([np.inf, np.inf, lim.speed_max_m_s, np.inf], (n_nodes, 1)).ravel()
    return lb, ub


def control_bounds(lim: Limits, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    ub = np.tile([lim.accel_max_m_s2, lim.bank_max_rad], (n_nodes, 1)).ravel()
    return -ub, ub


def cold_guess(x0: np.ndarray, wind_ne: np.ndarray, n_nodes: int, seg_s: float) -> tuple[np.ndarray, np.ndarray]:
    """No information about the answer: straight, level, constant speed from x0."""
    tau = np.arange(n_nodes) * seg_s
    xs = np.tile(x0, (n_nodes, 1))
    xs[:, 0] += (x0[V] * math.cos(x0[PSI]) + wind_ne[0]) * tau
    xs[:, 1] += (x0[V] * math.sin(x0[PSI]) + wind_ne[1]) * tau
    return xs, np.zeros((n_nodes, NU))


def unwrap_heading(x0: np.ndarray) -> tuple[np.ndarray, int]:
    """Heading is unbounded in the NLP; keep it near zero so long runs stay well scaled.
    Returns the shifted state and the whole turns taken off (added back by `unpack`)."""
    x0 = np.asarray(x0, dtype=float).copy()
    turns = round(x0[PSI] / (2 * math.pi))
    x0[PSI] -= turns * 2 * math.pi
    return x0, turns


def align_guess(xs: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """The same unwrapping as x0 for a warm start, so the guess starts within a turn of it."""
    xs[:, PSI] -= 2 * math.pi * np.round((xs[0, PSI] - x0[PSI]) / (2 * math.pi))
    return xs


def unpack(w: np.ndarray, n_segments: int, x0: np.ndarray, turns: int) -> tuple[np.ndarray, np.ndarray]:
    """Node states (n+1, 4) and controls (n+1, 2) from one aircraft's slice of the
    variables (its free states, then its controls), the unwrapped turns put back."""
    n_x = NX * n_segments
    states = np.vstack([x0, w[:n_x].reshape(n_segments, NX)])
    controls = w[n_x:n_x + NU * (n_segments + 1)].reshape(n_segments + 1, NU)
    states[:, PSI] += turns * 2 * math.pi
    return states, controls


def variables_per_vehicle(n_segments: int) -> int:
    return NX * n_segments + NU * (n_segments + 1)
