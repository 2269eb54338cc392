"""The k-sigma ellipse of a 2-D position covariance, as points to draw (a viewer's)."""

from __future__ import annotations

import math

import numpy as np


def sigma_ellipse(centre_ne: tuple[float, float], cov_ne: tuple[float, float, float], k: float = 2.0,
                  points: int = 36) -> list[tuple[float, float]]:
    """`points` (N, E) on the ellipse x' P^-1 x = k^2 round `centre_ne`, P = [[P_NN, P_NE],
    [P_NE, P_EE]]: its axes are the eigenvectors, k sqrt(eigenvalue) long (a negative
    eigenvalue of rounding counts as zero)."""
    nn, ne, ee = cov_ne
    w, v = np.linalg.eigh(np.array([[nn, ne], [ne, ee]], dtype=float))
    axes = v * (k * np.sqrt(np.maximum(w, 0.0)))  # column j: semi-axis j
    out = []
    for i in range(points):
        a = 2.0 * math.pi * i / points
        d = axes @ np.array([math.cos(a), math.sin(a)])
        out.append((centre_ne[0] + float(d[0]), centre_ne[1] + float(d[1])))
    return out
