"""Hermite–Simpson transcription against RK4 integrations of the same controls."""

import itertools
import math

import numpy as np
import pytest

from cloverleaf.kernel.collocation import hermite_eval, segment_defect, simpson_weights
from cloverleaf.kernel.models import aircraft_rhs, rk4_step

WIND = np.array([1.0, 3.0])


def rhs(x, u):
    return aircraft_rhs(x, u, WIND)


def true_segment(x0, u0, u1, seg_s, substeps=400):
    """RK4 with the collocation's own control: linear from u0 to u1 over the segment."""
    u_of_t = lambda t: u0 + (u1 - u0) * (t / seg_s)  # noqa: E731
    x, dt = x0.copy(), seg_s / substeps
    for k in range(substeps):
        x = rk4_step(x, u_of_t, k * dt, dt, WIND)
    return x


def max_defect(seg_s):
    x0 = np.array([0.0, 0.0, 18.0, 0.3])
    # one smooth control history u(t) = u0 + rate * t, sampled at the segment's ends
    u0, rate = np.array([1.5, math.radians(25)]), np.array([-0.6, math.radians(-8)])
    u1 = u0 + rate * seg_s
    x1 = true_segment(x0, u0, u1, seg_s)
    return float(np.max(np.abs(segment_defect(rhs, x0, x1, u0, u1, seg_s))))


def test_defects_fall_at_fourth_order():
    lengths = [2.0, 1.0, 0.5, 0.25]
    defects = [max_defect(T) for T in lengths]
    orders = [math.log2(a / b) for a, b in itertools.pairwise(defects)]
    # O(T^4): the midpoint slope of the cubic is exact to fourth order by symmetry
    assert all(3.3 < p < 4.6 for p in orders), (defects, orders)
    assert 3.6 < orders[-1] < 4.4, orders


def test_defect_is_zero_for_straight_unaccelerated_flight():
    x0 = np.array([0.0, 0.0, 20.0, 1.0])
    u = np.zeros(2)
    x1 = true_segment(x0, u, u, 2.0)
    assert np.max(np.abs(segment_defect(rhs, x0, x1, u, u, 2.0))) < 1e-9


@pytest.mark.parametrize("samples", [2, 4, 6])
def test_simpson_weights_integrate_cubics_exactly(samples):
    n, T = 5, 0.7
    w = simpson_weights(n, T, samples)
    t = np.linspace(0.0, n * T, samples * n + 1)
    for f, exact in ((lambda s: s**3 - 2 * s, (n * T) ** 4 / 4 - (n * T) ** 2), (lambda s: np.ones_like(s), n * T)):
        assert w @ f(t) == pytest.approx(exact)


def test_finer_quadrature_integrates_a_narrow_pulse_better():
    """The reason for more samples: a 1 s camera pass is mostly missed by 1 s spacing."""
    n, T = 10, 2.0
    pulse = lambda s: np.exp(-(((s - 7.3) / 0.4) ** 2))  # noqa: E731
    exact = 0.4 * np.sqrt(np.pi)
    errors = []
    for samples in (2, 4, 8):
        t = np.linspace(0.0, n * T, samples * n + 1)
        errors.append(abs(simpson_weights(n, T, samples) @ pulse(t) - exact))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.01 * exact


@pytest.mark.parametrize("samples", [0, 1, 3])
def test_simpson_weights_refuse_odd_sample_counts(samples):
    with pytest.raises(ValueError, match="even"):
        simpson_weights(3, 1.0, samples)


def test_hermite_interpolates_ends_and_slopes():
    xi, xj, fi, fj = np.array([1.0]), np.array([3.0]), np.array([0.5]), np.array([-2.0])
    T = 2.0
    assert hermite_eval(xi, xj, fi, fj, T, np.array(0.0)) == pytest.approx(xi)
    assert hermite_eval(xi, xj, fi, fj, T, np.array(1.0)) == pytest.approx(xj)
    eps = 1e-6
    slope0 = (hermite_eval(xi, xj, fi, fj, T, np.array(eps)) - xi) / (eps * T)
    assert slope0 == pytest.approx(fi, rel=1e-4)
