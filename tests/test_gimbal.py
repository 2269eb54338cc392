"""The gimbal's maths against hand-worked cases: aim, rate-limited follow, the pointed image."""

import math

import numpy as np
import pytest

from cloverleaf.kernel.gimbal import (
    Gimbal,
    aim_choice,
    gimbal_aim,
    gimbal_follow,
    gimbal_line_of_sight,
    ground_reach_m,
    pointed_footprint_ne,
    pointed_in_view_cost,
)
from cloverleaf.kernel.models import Camera, target_in_view_cost

CAM = Camera()
H = 91.44
G = Gimbal(tilt_max_rad=math.radians(60.0), rate_max_rad_s=math.radians(60.0), gsd_max_m=0.25)
HERE = np.zeros(2)


def test_zero_angles_are_the_fixed_camera_of_a_level_aircraft():
    rng = np.random.default_rng(1000)
    for _ in range(50):
        tgt, yaw = rng.uniform(-150, 150, 2), rng.uniform(-np.pi, np.pi)
        fixed = target_in_view_cost(np.array([0.0, 0.0, 20.0, yaw]), 0.0, H, tgt, CAM)
        assert pointed_in_view_cost(HERE, H, yaw, 0.0, 0.0, tgt, CAM, G) == pytest.approx(float(fixed))


def test_aim_centres_a_target_within_reach():
    for tgt, yaw in (([100.0, 50.0], 0.3), ([-80.0, -20.0], 2.0), ([0.0, 150.0], -1.0)):
        tilt, pan = gimbal_aim(HERE, H, yaw, np.array(tgt), G)
        cx, cy, cz = gimbal_line_of_sight(HERE, H, yaw, tilt, pan, np.array(tgt))
        assert abs(cx) < 1e-9 and abs(cy) < 1e-9 and cz > 0
        assert pointed_in_view_cost(HERE, H, yaw, tilt, pan, np.array(tgt), CAM, G) == pytest.approx(0.0)


def test_ardupilot_convention_pan_right_tilt_from_nadir():
    tilt, pan = gimbal_aim(HERE, H, 0.0, np.array([0.0, H]), G)  # due east, nose north
    assert float(tilt) == pytest.approx(math.pi / 4) and float(pan) == pytest.approx(math.pi / 2)


def test_aim_clips_tilt_and_the_target_leaves_the_image_past_the_half_field():
    g = Gimbal(tilt_max_rad=math.radians(45.0), gsd_max_m=10.0)  # no resolution limit in reach
    tilt, _ = gimbal_aim(HERE, H, 0.0, np.array([3.0 * H, 0.0]), g)  # 71.6 deg from nadir
    assert float(tilt) == pytest.approx(g.tilt_max_rad)
    half_x = math.atan(CAM.width_px / (2 * CAM.focal_px))
    edge = H * math.tan(g.tilt_max_rad + half_x)
    assert pointed_in_view_cost(HERE, H, 0.0, tilt, 0.0, np.array([0.98 * edge, 0.0]), CAM, g) < 1.0
    assert pointed_in_view_cost(HERE, H, 0.0, tilt, 0.0, np.array([1.02 * edge, 0.0]), CAM, g) == 1.0


def test_target_beyond_the_resolution_limit_is_not_seen():
    rmax = G.range_max_m(CAM)
    assert rmax == pytest.approx(0.25 * CAM.focal_px)
    wide = Gimbal(tilt_max_rad=math.radians(85.0), gsd_max_m=0.25)
    for slant, seen in ((0.98 * rmax, True), (1.02 * rmax, False)):
        tgt = np.array([math.sqrt(slant**2 - H**2), 0.0])
        tilt, pan = gimbal_aim(HERE, H, 0.0, tgt, wide)
        assert bool(pointed_in_view_cost(HERE, H, 0.0, tilt, pan, tgt, CAM, wide) < 1.0) is seen


def test_limited_pan_stops_at_the_nearer_limit():
    g = Gimbal(pan_min_rad=math.radians(-90), pan_max_rad=math.radians(90))
    _, pan = gimbal_aim(HERE, H, 0.0, np.array([-100.0, 10.0]), g)  # behind, a little right
    assert float(pan) == pytest.approx(math.radians(90))
    _, pan = gimbal_aim(HERE, H, 0.0, np.array([-100.0, -10.0]), g)
    assert float(pan) == pytest.approx(math.radians(-90))


def test_follow_is_rate_limited_and_turns_the_short_way():
    step = G.rate_max_rad_s * 0.1
    tilt, pan = gimbal_follow(0.0, math.radians(170), 1.0, math.radians(-170), 0.1, G)
    assert float(tilt) == pytest.approx(step)
    assert float(pan) == pytest.approx(math.radians(170) + step)  # across the back, not 340 deg round
    tilt, pan = gimbal_follow(0.5, 0.2, 0.5 + 1e-3, 0.2 - 1e-3, 0.1, G)
    assert (float(tilt), float(pan)) == pytest.approx((0.5 + 1e-3, 0.2 - 1e-3))
    tilt, _ = gimbal_follow(G.tilt_max_rad, 0.0, 2.0, 0.0, 0.1, G)
    assert float(tilt) == pytest.approx(G.tilt_max_rad)


def test_limited_pan_cannot_pass_behind_its_stops():
    g = Gimbal(pan_min_rad=math.radians(-170), pan_max_rad=math.radians(170))
    _, pan = gimbal_follow(0.0, math.radians(160), 0.0, math.radians(-160), 0.1, g)
    assert float(pan) < math.radians(160)  # the long way, through the nose


def test_follow_converges_and_arrays_broadcast():
    tilt, pan = np.zeros(3), np.array([0.0, 1.0, -2.0])
    for _ in range(100):
        tilt, pan = gimbal_follow(tilt, pan, np.full(3, 0.7), np.full(3, 0.4), 0.1, G)
    assert np.allclose(tilt, 0.7) and np.allclose(pan, 0.4)


def test_pointed_footprint_contains_the_aimed_target():
    tgt = np.array([60.0, -80.0])
    tilt, pan = gimbal_aim(HERE, H, 0.4, tgt, G)
    corners = pointed_footprint_ne(HERE, H, 0.4, float(tilt), float(pan), CAM)
    # the target lies inside the quadrilateral: same sign of every edge's cross product
    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    signs = [np.sign(cross(corners[(i + 1) % 4] - corners[i], tgt - corners[i])) for i in range(4)]
    assert len(set(signs)) == 1


def test_aim_choice_is_the_assigned_target_else_the_nearest():
    targets = [np.array([500.0, 0.0]), np.array([50.0, 0.0])]
    assert aim_choice(HERE, targets) == 1
    assert aim_choice(HERE, targets, [1.0, 0.0]) == 0
    assert aim_choice(HERE, targets, [1.0, 1.0]) == 1


def test_ground_reach_is_the_nearer_of_the_resolution_range_and_the_cone():
    rmax = G.range_max_m(CAM)
    assert ground_reach_m(H, CAM, G) == pytest.approx(math.sqrt(rmax**2 - H**2))  # 60 deg + 26 deg: far
    narrow = Gimbal(tilt_max_rad=math.radians(20.0), gsd_max_m=0.25)
    half_x = math.atan(CAM.width_px / (2 * CAM.focal_px))
    assert ground_reach_m(H, CAM, narrow) == pytest.approx(H * math.tan(math.radians(20.0) + half_x))
    assert ground_reach_m(600.0, CAM, G) == 0.0  # higher than the resolution range


def test_the_pointed_camera_is_a_body_camera_at_its_equivalent_attitude():
    from cloverleaf.kernel.attitude_camera import in_view_cost
    from cloverleaf.kernel.gimbal import camera_attitude

    rng = np.random.default_rng(1001)
    for _ in range(50):
        yaw, tilt, pan = rng.uniform(-np.pi, np.pi), rng.uniform(0, 1.0), rng.uniform(-np.pi, np.pi)
        tgt = rng.uniform(-200, 200, 2)  # within the resolution range at this height
        att = camera_attitude(yaw, tilt, pan)
        assert float(in_view_cost(HERE, H, *att, tgt, CAM)) == pytest.approx(
            float(pointed_in_view_cost(HERE, H, yaw, tilt, pan, tgt, CAM, G)))
