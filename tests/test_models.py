"""Camera and dynamics against hand-worked cases and closed forms."""

import math

import casadi as ca
import numpy as np
import pytest

from cloverleaf.kernel.models import (
    Camera,
    Surrogate,
    aircraft_rhs,
    footprint_ne,
    line_of_sight_body,
    rk4_step,
    smooth_min,
    target_in_view_cost,
    target_in_view_surrogate,
)

CAM = Camera()
H = 91.44


def level(north=0.0, east=0.0, heading=0.0, speed=20.0):
    return np.array([north, east, speed, heading])


def test_target_under_level_aircraft_costs_zero():
    assert target_in_view_cost(level(), 0.0, H, np.array([0.0, 0.0]), CAM) == pytest.approx(0.0)


def test_target_at_forward_image_edge_costs_one():
    # P_x = W/2 exactly when the target is h * (W/2) / f ahead.
    ahead = H * (CAM.width_px / 2) / CAM.focal_px
    assert target_in_view_cost(level(), 0.0, H, np.array([ahead, 0.0]), CAM) == pytest.approx(1.0)
    assert target_in_view_cost(level(), 0.0, H, np.array([0.99 * ahead, 0.0]), CAM) < 1.0


def test_target_at_lateral_image_edge_costs_one():
    side = H * (CAM.height_px / 2) / CAM.focal_px
    assert target_in_view_cost(level(), 0.0, H, np.array([0.0, side]), CAM) == pytest.approx(1.0)
    half = target_in_view_cost(level(), 0.0, H, np.array([0.0, side / 2]), CAM)
    assert half == pytest.approx(0.25)  # parabolic inside the image


def test_target_above_horizon_costs_one():
    # Banked 60 deg right, a target far to the right lies above the image plane (r_bz <= 0).
    x = level()
    _, _, r_bz = line_of_sight_body(x, math.radians(60), H, np.array([0.0, 1000.0]))
    assert r_bz < 0
    assert target_in_view_cost(x, math.radians(60), H, np.array([0.0, 1000.0]), CAM) == 1.0


def test_right_bank_moves_footprint_left():
    x = level(heading=0.0)  # flying north: left is west (negative east)
    fp_level = footprint_ne(x, 0.0, H, CAM)
    fp_right = footprint_ne(x, math.radians(20), H, CAM)
    assert fp_right[:, 1].mean() < fp_level[:, 1].mean() - 20.0
    # and a target to the left comes into view only when banking right
    left = np.array([0.0, -H * math.tan(math.radians(20))])
    assert target_in_view_cost(x, math.radians(20), H, left, CAM) == pytest.approx(0.0, abs=1e-12)
    assert target_in_view_cost(x, math.radians(-20), H, left, CAM) == 1.0


def test_heading_rotates_the_image_axes():
    # Flying east, a target due east is ahead: along the long image axis.
    ahead = 0.5 * H * (CAM.width_px / 2) / CAM.focal_px
    j = target_in_view_cost(level(heading=math.pi / 2), 0.0, H, np.array([0.0, ahead]), CAM)
    assert j == pytest.approx(0.25)


def test_numpy_and_casadi_agree():
    rng = np.random.default_rng(1)
    xs, bs, ts = ca.SX.sym("x", 4), ca.SX.sym("b"), ca.SX.sym("t", 2)
    f_exact = ca.Function("e", [xs, bs, ts], [target_in_view_cost(xs, bs, H, ts, CAM)])
    f_sur = ca.Function("s", [xs, bs, ts], [target_in_view_surrogate(xs, bs, H, ts, CAM, Surrogate())])
    for _ in range(50):
        x = np.array([*rng.uniform(-100, 100, 2), rng.uniform(12, 26), rng.uniform(-3, 3)])
        b, t = rng.uniform(-0.5, 0.5), rng.uniform(-100, 100, 2)
        assert float(f_exact(x, b, t)) == pytest.approx(float(target_in_view_cost(x, b, H, t, CAM)))
        assert float(f_sur(x, b, t)) == pytest.approx(float(target_in_view_surrogate(x, b, H, t, CAM, Surrogate())))


def test_surrogate_within_stated_bound_away_from_edges():
    sur = Surrogate()
    margin = 0.15
    bound = sur.error_bound(margin)
    assert bound < 0.1
    rng = np.random.default_rng(7)
    n = 20000
    x = np.stack([rng.uniform(-150, 150, n), rng.uniform(-150, 150, n), rng.uniform(11, 27, n),
                  rng.uniform(-np.pi, np.pi, n)])
    bank = rng.uniform(-math.radians(30), math.radians(30), n)
    tgt = np.zeros((2, n))
    exact = target_in_view_cost(x, bank, H, tgt, CAM)
    approx = target_in_view_surrogate(x, bank, H, tgt, CAM, sur)
    away = np.abs(exact - 1.0) >= margin
    assert away.sum() > 1000 and (exact[away] < 1).sum() > 100
    assert np.max(np.abs(approx[away] - exact[away])) <= bound
    # Out of view (exact = 1) the bound holds too where the target is clearly outside the
    # image: the unclipped projection at least `margin` beyond the edge.
    r_bx, r_by, r_bz = line_of_sight_body(x, bank, H, tgt)
    depth = np.where(r_bz > 0, r_bz, 1.0)
    raw = np.maximum((2 * CAM.focal_px * r_bx / (CAM.width_px * depth)) ** 2,
                     (2 * CAM.focal_px * r_by / (CAM.height_px * depth)) ** 2)
    outside = (r_bz > 0) & (raw >= 1.0 + margin)
    assert outside.sum() > 1000 and np.all(exact[outside] == 1.0)
    assert np.max(np.abs(approx[outside] - 1.0)) <= bound
    assert np.all(np.isfinite(approx))


def test_smooth_min_tracks_min():
    a, b = np.array([0.2, 0.9, 1.0]), np.array([1.0, 0.1, 1.0])
    k = 30.0
    sm = smooth_min([a, b], k)
    assert np.all(sm <= np.minimum(a, b) + 1e-12)
    assert np.all(sm >= np.minimum(a, b) - math.log(2) / k)


def test_straight_flight_with_wind_is_exact():
    x = np.array([0.0, 0.0, 20.0, 0.0])
    wind = np.array([0.0, 7.717])
    for _ in range(10):
        x = rk4_step(x, lambda t: np.zeros(2), 0.0, 0.1, wind)
    assert x[:2] == pytest.approx([20.0, 7.717], rel=1e-12)


def test_coordinated_turn_closes_a_circle():
    v, bank = 15.0, math.radians(30)
    rate = 9.80665 * math.tan(bank) / v
    period = 2 * math.pi / rate
    n = 1000
    x = np.array([0.0, 0.0, v, 0.0])
    for _ in range(n):
        x = rk4_step(x, lambda t: np.array([0.0, bank]), 0.0, period / n, np.zeros(2))
    assert np.hypot(x[0], x[1]) < 1e-6
    assert x[3] == pytest.approx(2 * math.pi)


def test_rhs_vectorises_over_columns():
    xs = np.array([[0.0, 1.0], [0.0, 2.0], [20.0, 15.0], [0.0, 1.0]])
    us = np.array([[1.0, 0.0], [0.1, -0.2]])
    out = aircraft_rhs(xs, us, np.zeros(2))
    for i in range(2):
        assert out[:, i] == pytest.approx(aircraft_rhs(xs[:, i], us[:, i], np.zeros(2)))
