"""Hermite–Simpson direct collocation (paper eq. 3–9, docs/design.md §5), as pure functions.

States are cubic Hermite polynomials between equally spaced nodes, controls are linear.
The same formulas serve the NLP (CasADi symbols) and plan evaluation (NumPy), so a peer
reconstructs exactly the trajectory the sender optimised.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

Rhs = Callable[[Any, Any], Any]


def midpoint_state(x_i: Any, x_j: Any, f_i: Any, f_j: Any, seg_s: float) -> Any:
    """x_c = (x_i + x_j)/2 + (T/8)(f_i - f_j)   (paper eq. 4)."""
    return 0.5 * (x_i + x_j) + (seg_s / 8.0) * (f_i - f_j)


def midpoint_control(u_i: Any, u_j: Any) -> Any:
    """u_c = (u_i + u_j)/2   (paper eq. 5)."""
    return 0.5 * (u_i + u_j)


def midpoint_slope(x_i: Any, x_j: Any, f_i: Any, f_j: Any, seg_s: float) -> Any:
    """ẋ_c = -(3/(2T))(x_i - x_j) - (f_i + f_j)/4   (paper eq. 7)."""
    return -(3.0 / (2.0 * seg_s)) * (x_i - x_j) - 0.25 * (f_i + f_j)


def segment_defect(rhs: Rhs, x_i: Any, x_j: Any, u_i: Any, u_j: Any, seg_s: float) -> Any:
    """d = f(x_c, u_c) - ẋ_c   (paper eq. 6); zero when the cubic satisfies the dynamics."""
    f_i, f_j = rhs(x_i, u_i), rhs(x_j, u_j)
    x_c = midpoint_state(x_i, x_j, f_i, f_j, seg_s)
    u_c = midpoint_control(u_i, u_j)
    return rhs(x_c, u_c) - midpoint_slope(x_i, x_j, f_i, f_j, seg_s)


def simpson_weights(n_segments: int, seg_s: float, samples: int = 2) -> np.ndarray:
    """Composite Simpson weights over `samples` equal steps per segment (samples even):
    node, …, mid, …, node, … (samples * n + 1 points).

    With two samples this is Simpson's rule per segment, T/6 (L_i + 4 L_c + L_j), on the
    nodes and collocation midpoints; more samples integrate the same cubic states and
    linear controls more finely (a narrow camera pass is then not missed between points).
    """
    if samples < 2 or samples % 2:
        raise ValueError(f"samples per segment must be even and >= 2, got {samples}")
    h = seg_s / samples
    pattern = np.array([1.0] + [4.0, 2.0] * (samples // 2 - 1) + [4.0, 1.0]) * h / 3.0
    w = np.zeros(samples * n_segments + 1)
    for k in range(n_segments):
        w[samples * k: samples * (k + 1) + 1] += pattern
    return w


def hermite_eval(x_i: Any, x_j: Any, f_i: Any, f_j: Any, seg_s: Any, tau: Any) -> Any:
    """Cubic Hermite state at fraction `tau` in [0, 1] of a segment (NumPy, broadcasting)."""
    h00 = 2 * tau**3 - 3 * tau**2 + 1
    h10 = tau**3 - 2 * tau**2 + tau
    h01 = -2 * tau**3 + 3 * tau**2
    h11 = tau**3 - tau**2
    return h00 * x_i + h10 * seg_s * f_i + h01 * x_j + h11 * seg_s * f_j
