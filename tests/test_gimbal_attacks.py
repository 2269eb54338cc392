"""Wrong-but-well-formed inputs to the gimbal (docs/design.md §14): scenario keys, forged
plans on the mesh, and what a MAVLink mount or ground station may say. Each is refused by
name, counted and dropped, or has a documented meaning; none crashes or points a camera
where it must not."""

import math
import tomllib

import numpy as np
import pytest

from cloverleaf.coordinator import scheme_names
from cloverleaf.kernel.gimbal import Gimbal, gimbal_aim, gimbal_follow, ground_reach_m
from cloverleaf.kernel.gimbal_surrogate import gimbal_view_surrogate
from cloverleaf.kernel.models import Camera, Surrogate
from cloverleaf.kernel.scenario import ScenarioError, parse_scenario

BASE = """
duration_s = 10.0
[[vehicles]]
id = "uav1"
ALT
initial = { north_m = 0.0, east_m = 0.0, speed_m_s = 20.0 }
CAMERA
[[targets]]
id = "tgt1"
"""


def parse(camera: str, alt: str = ""):
    text = BASE.replace("CAMERA", camera).replace("ALT", alt)
    return parse_scenario(tomllib.loads(text), "g.toml", scheme_names())


# -- scenario keys ----------------------------------------------------------------------
@pytest.mark.parametrize("camera, field, problem", [
    ('camera = { mount = "gimbal", tilt_max_deg = nan }', "tilt_max_deg", "finite"),
    ('camera = { mount = "gimbal", tilt_max_deg = -5.0 }', "tilt_max_deg", "within"),
    ('camera = { mount = "gimbal", tilt_max_deg = 90.5 }', "tilt_max_deg", "within"),
    ('camera = { mount = "gimbal", pan_limits_deg = [-190, 190] }', "pan_limits_deg", "-180"),
    ('camera = { mount = "gimbal", pan_limits_deg = [10, 10] }', "pan_limits_deg", "min < max"),
    ('camera = { mount = "gimbal", pan_limits_deg = [0, nan] }', "pan_limits_deg", "two numbers"),
    ('camera = { mount = "gimbal", rate_max_deg_s = -30.0 }', "rate_max_deg_s", "within"),
    ('camera = { mount = "gimbal", gsd_max_m = 0.0 }', "gsd_max_m", "> 0"),
    # a resolution range (gsd x focal) below the altitude: the camera could never see the target
    ('camera = { mount = "gimbal", gsd_max_m = 1e-300 }', "gsd_max_m", "never see"),
    ('camera = { mount = "gimbal", gsd_max_m = 0.04 }', "gsd_max_m", "altitude 91.44"),
    ('camera = { mount = "Gimbal" }', "mount", "must be one of"),
    ('camera = { mount = "fixed", rate_max_deg_s = 30.0 }', "rate_max_deg_s", 'needs mount = "gimbal"'),
    ('camera = { mount = "fixed", pan_limits_deg = [-90, 90] }', "pan_limits_deg", 'needs mount = "gimbal"'),
])
def test_wrong_gimbal_keys_are_refused_by_name(camera, field, problem):
    with pytest.raises(ScenarioError) as err:
        parse(camera)
    assert f"vehicles[0].camera.{field}" in str(err.value) and problem in str(err.value)


def test_the_resolution_range_is_checked_at_the_vehicles_own_altitude():
    # 0.05 m/px resolves 103 m: above 91.44 m (the default altitude), not above 150 m
    assert parse('camera = { mount = "gimbal", gsd_max_m = 0.05 }').vehicles[0].gimbal.gsd_max_m == 0.05
    with pytest.raises(ScenarioError, match=r"gsd_max_m.*altitude 150"):
        parse('camera = { mount = "gimbal", gsd_max_m = 0.05 }', alt="alt_m = 150.0")


@pytest.mark.parametrize("tilt_deg", [0.0, 90.0])
def test_tilt_limits_at_the_ends_have_a_meaning(tilt_deg):
    """0: a stabilised camera that only looks straight down; 90: one that reaches the horizon.
    Both plan with finite costs and aim within their limits."""
    g = parse(f'camera = {{ mount = "gimbal", tilt_max_deg = {tilt_deg} }}').vehicles[0].gimbal
    assert g.tilt_max_rad == pytest.approx(math.radians(tilt_deg))
    x = np.array([300.0, 40.0, 20.0, 0.3])
    j = gimbal_view_surrogate(x, 91.44, np.array([0.0, 0.0]), Camera(), g, Surrogate())
    assert np.isfinite(j)
    tilt, pan = gimbal_aim(x[:2], 91.44, 0.3, np.array([0.0, 0.0]), g)
    assert 0.0 <= float(tilt) <= g.tilt_max_rad + 1e-12 and np.isfinite(pan)
    tilt2, _ = gimbal_follow(0.0, 0.0, tilt, pan, 0.1, g)
    assert 0.0 <= float(tilt2) <= g.tilt_max_rad + 1e-12
    assert ground_reach_m(91.44, Camera(), g) > 0.0


# -- forged plans on the mesh -----------------------------------------------------------
def _plan_and_door(scenario_dir, name):
    import dataclasses

    from _messages import samples

    from cloverleaf.kernel.scenario import load_scenario
    from cloverleaf.protocol.door import Bounds, Door

    s = load_scenario(scenario_dir / f"{name}.toml", scheme_names())
    v = s.vehicles[0]
    plan = dataclasses.replace(samples()["plan"], sender=v.id, camera=v.camera.pack(),
                               gimbal=v.gimbal.pack() if v.gimbal is not None else ())
    return plan, Door(Bounds.for_scenario(s), lambda: 10.0)


def test_a_gimbal_claimed_for_a_fixed_camera_is_refused(scenario_dir):
    """Peers would credit the aircraft with a pointed camera's reach and leave it the target."""
    import dataclasses

    plan, door = _plan_and_door(scenario_dir, "case4")
    assert door.admit(plan)
    assert not door.admit(dataclasses.replace(plan, gimbal=Gimbal().pack(), aim=(0.0, 0.0, 0.0, 0.0)))
    assert door.refused["camera not the sender's"] == 1


def test_another_vehicles_gimbal_limits_or_camera_are_refused(scenario_dir):
    import dataclasses

    plan, door = _plan_and_door(scenario_dir, "case4_gimbal")
    assert door.admit(plan)
    wide = dataclasses.replace(Gimbal.unpack(plan.gimbal), tilt_max_rad=math.radians(89.0), gsd_max_m=5.0)
    for forged in (dataclasses.replace(plan, gimbal=wide.pack()),  # a wider gimbal than its own
                   dataclasses.replace(plan, gimbal=()),  # a gimballed vehicle claiming a fixed camera
                   dataclasses.replace(plan, camera=(2048.0, 1536.0, 500.0, 0.0))):  # a wide-angle lens
        assert not door.admit(forged)
    assert door.refused["camera not the sender's"] == 3


def test_an_aim_at_the_far_edge_of_the_mission_points_no_further_than_the_limits(scenario_dir):
    """A plausible lie (as a forged position is): admitted; the simulator points the sender's
    own gimbal (the scenario's, not the message's) there, within its tilt limit, and peers
    credit it with the target nearest that aim only."""
    import dataclasses

    from cloverleaf.kernel.plan import TargetTrack

    plan, door = _plan_and_door(scenario_dir, "case4_gimbal")
    far = 0.99 * door.bounds.radius_m
    forged = dataclasses.replace(plan, aim=(far, 0.0, 0.0, 0.0))
    assert door.admit(forged)
    p = forged.to_plan()
    g = Gimbal.unpack(plan.gimbal)
    tilt, _ = gimbal_aim(np.array([0.0, 0.0]), 91.44, 0.0, np.array(p.aim_at(12.0)), g)
    assert float(tilt) == pytest.approx(g.tilt_max_rad)
    near, away = TargetTrack((0.0, 0.0), (0.0, 0.0), 0.0), TargetTrack((far - 100.0, 0.0), (0.0, 0.0), 0.0)
    assert [p.watches(j, [near, away]) for j in (0, 1)] == [False, True]


# -- what the MAVLink mount reports -------------------------------------------------------
def _pointer():
    from cloverleaf.agents.mavlink_gimbal import GimbalPointer
    from cloverleaf.kernel.config import Fence

    class Cmds:
        def __init__(self):
            self.sent = []

        def command_int(self, *a):
            self.sent.append(("int", *a))

        def command_long(self, *a):
            self.sent.append(("long", *a))

    return GimbalPointer("uav1", Cmds(), 40.0, -77.0, Fence(), 10.0)


def _status(q, flags=32, device=1, t_ms=1000):
    from pymavlink.dialects.v20 import ardupilotmega as M2

    nan = float("nan")
    return M2.MAVLink(None).gimbal_device_attitude_status_encode(0, 0, t_ms, flags, list(q), nan, nan, nan, 0,
                                                                 nan, nan, device)


def test_a_status_of_another_mount_or_with_contradictory_frames_is_dropped_and_counted():
    from cloverleaf.protocol.mavlink.units import mount_quaternion

    g = _pointer()
    q = mount_quaternion(0.7, -0.4)
    g.on_status(_status(q), 1.0, 0.3)
    assert g.reports == 1 and g.report.tilt_rad == pytest.approx(0.7)
    g.on_status(_status(mount_quaternion(1.2, 1.0), device=2), 1.1, 0.3)  # MNT2's: not the camera pointed
    g.on_status(_status(mount_quaternion(1.2, 1.0), flags=32 | 64), 1.2, 0.3)  # vehicle and earth frame at once
    g.on_status(_status(mount_quaternion(1.2, 1.0), flags=64), 1.3, None)  # earth frame, no vehicle yaw yet
    assert g.bad == 3 and g.reports == 1 and g.report.tilt_rad == pytest.approx(0.7)  # was: taken, or not counted
    # neither frame flag: the message's legacy rule, YAW_LOCK means earth frame
    g.on_status(_status(mount_quaternion(0.7, 1.0), flags=16), 1.4, 0.3)
    assert g.report.pan_rad == pytest.approx(0.7)
    g.on_status(_status(mount_quaternion(0.7, 1.0), flags=0), 1.5, 0.3)
    assert g.report.pan_rad == pytest.approx(1.0)


def test_a_slightly_non_unit_quaternion_is_normalised_a_far_one_dropped():
    from cloverleaf.protocol.mavlink.units import mount_quaternion, quaternion_to_mount

    q = np.array(mount_quaternion(0.9, 0.5))
    assert quaternion_to_mount(tuple(1.04 * q)) == (pytest.approx(0.9), pytest.approx(0.5))  # was: 0.83, 0.55
    for bad in (2.0 * q, 0.5 * q, (float("nan"), 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0)):
        assert quaternion_to_mount(tuple(bad)) is None


def test_mount_limits_are_judged_only_once_all_have_answered():
    g = _pointer()
    g.on_param("MNT1_PITCH_MAX", -30.0)  # MIN not yet known: nothing to say
    assert not g.limits_wrong() and g.note(0.0) == ""
    for name, value in (("MNT1_PITCH_MIN", -90.0), ("MNT1_YAW_MIN", -180.0), ("MNT1_YAW_MAX", 180.0)):
        g.on_param(name, value)
    assert not g.limits_wrong()
    g.on_param("MNT1_YAW_MIN", 190.0)
    assert g.limits_wrong() and "wrong way round" in g.note(0.0)
