"""The gimbal's scenario keys (`camera = { mount = "gimbal", ... }`): read, defaulted, refused by name."""

import math
import tomllib

import pytest

from cloverleaf.coordinator import scheme_names
from cloverleaf.kernel.gimbal import Gimbal
from cloverleaf.kernel.models import Camera
from cloverleaf.kernel.scenario import ScenarioError, load_scenario, parse_scenario

BASE = """
duration_s = 10.0
[[vehicles]]
id = "uav1"
initial = { north_m = 0.0, east_m = 0.0, speed_m_s = 20.0 }
CAMERA
[[targets]]
id = "tgt1"
"""


def parse(camera: str):
    return parse_scenario(tomllib.loads(BASE.replace("CAMERA", camera)), "g.toml", scheme_names())


def test_fixed_is_the_default_and_keeps_the_camera():
    v = parse("").vehicles[0]
    assert v.gimbal is None and v.camera == Camera()
    assert parse('camera = { mount = "fixed", pitch_deg = 5.0 }').vehicles[0].gimbal is None


def test_gimbal_keys_are_read_in_degrees():
    v = parse('camera = { mount = "gimbal", tilt_max_deg = 45.0, pan_limits_deg = [-90, 120], '
              'rate_max_deg_s = 30.0, gsd_max_m = 0.1 }').vehicles[0]
    g = v.gimbal
    assert g is not None and v.camera == Camera()
    assert g.tilt_max_rad == pytest.approx(math.radians(45)) and g.rate_max_rad_s == pytest.approx(math.radians(30))
    assert (g.pan_min_rad, g.pan_max_rad) == pytest.approx((math.radians(-90), math.radians(120)))
    assert g.gsd_max_m == 0.1 and not g.pan_unlimited


def test_gimbal_defaults_and_the_planner_gets_it():
    s = parse('camera = { mount = "gimbal" }')
    assert s.vehicles[0].gimbal == Gimbal() and Gimbal().pan_unlimited
    assert s.planner_config("uav1").gimbal == Gimbal()
    assert parse("").planner_config("uav1").gimbal is None


@pytest.mark.parametrize("camera, field, problem", [
    ('camera = { mount = "ball" }', "camera.mount", "must be one of"),
    ('camera = { tilt_max_deg = 60.0 }', "camera.tilt_max_deg", 'needs mount = "gimbal"'),
    ('camera = { mount = "fixed", gsd_max_m = 1.0 }', "camera.gsd_max_m", 'needs mount = "gimbal"'),
    ('camera = { mount = "gimbal", pitch_deg = 3.0 }', "camera.pitch_deg", "stabilised"),
    ('camera = { mount = "gimbal", tilt_max_deg = 100.0 }', "camera.tilt_max_deg", "within"),
    ('camera = { mount = "gimbal", pan_limits_deg = [90, -90] }', "camera.pan_limits_deg", "min < max"),
    ('camera = { mount = "gimbal", pan_limits_deg = [-200, 0] }', "camera.pan_limits_deg", "-180"),
    ('camera = { mount = "gimbal", pan_limits_deg = 90 }', "camera.pan_limits_deg", "two numbers"),
    ('camera = { mount = "gimbal", pan_limits_deg = [1, 2, 3] }', "camera.pan_limits_deg", "two numbers"),
    ('camera = { mount = "gimbal", rate_max_deg_s = 0.0 }', "camera.rate_max_deg_s", "within"),
    ('camera = { mount = "gimbal", gsd_max_m = -1.0 }', "camera.gsd_max_m", "> 0"),
    ('camera = { mount = "gimbal", zoom = 2.0 }', "camera.zoom", "unknown key"),
])
def test_bad_gimbal_keys_name_the_field(camera, field, problem):
    with pytest.raises(ScenarioError) as err:
        parse(camera)
    assert f"vehicles[0].{field}" in str(err.value) and problem in str(err.value)


@pytest.mark.parametrize("name", ["case2_gimbal", "three_uav_two_targets_gimbal"])
def test_shipped_gimbal_scenarios(scenario_dir, name):
    s = load_scenario(scenario_dir / f"{name}.toml", scheme_names())
    assert s.name == name
    assert all(v.gimbal is not None and v.gimbal.tilt_max_rad == pytest.approx(math.radians(60)) for v in s.vehicles)
