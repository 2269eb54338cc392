"""The simulator's gimbal: it follows the aim within its rate and limits, and every figure
counts the view from its actual angles, within the resolution limit."""

import math
import tomllib

import numpy as np
import pytest

from cloverleaf.coordinator import scheme_names
from cloverleaf.kernel.gimbal import Gimbal, gimbal_aim
from cloverleaf.kernel.models import Camera
from cloverleaf.kernel.plan import Plan, TargetTrack
from cloverleaf.kernel.scenario import parse_scenario
from cloverleaf.sim.fleet import DirectFleet, FleetOptions
from cloverleaf.sim.mission import Mission
from cloverleaf.sim.reporting.metrics import Track, in_view
from cloverleaf.sim.reporting.record import load_record, save_record
from cloverleaf.sim.truth.world import World

H = 91.44
CAM = Camera()

SCENARIO = """
duration_s = 10.0
[[vehicles]]
id = "uav1"
initial = { north_m = -300.0, east_m = 0.0, speed_m_s = 20.0, heading_deg = 0.0 }
camera = { mount = "gimbal", tilt_max_deg = 70.0, rate_max_deg_s = 20.0 }
[[vehicles]]
id = "uav2"
initial = { north_m = 0.0, east_m = 0.0, speed_m_s = 20.0 }
[[targets]]
id = "tgt1"
east_m = 100.0
"""


def scenario():
    return parse_scenario(tomllib.loads(SCENARIO), "g.toml", scheme_names())


def test_a_target_beyond_the_resolution_limit_is_not_counted_as_seen():
    g = Gimbal(tilt_max_rad=math.radians(85.0), gsd_max_m=0.25)
    rmax = g.range_max_m(CAM)  # 515.6 m slant
    ground = np.sqrt(np.array([0.9, 0.99, 1.01, 1.2]) ** 2 * rmax**2 - H**2)
    states = np.array([-ground, np.zeros(4), np.full(4, 20.0), np.zeros(4)])  # due south of the target
    tgt = np.zeros((2, 4))
    tilt, pan = gimbal_aim(states[:2], H, 0.0, tgt, g)  # pointed at it exactly
    track = Track(np.arange(4.0), states, np.zeros(4), H, CAM, gimbal=g, gimbal_rad=np.array([tilt, pan]))
    assert in_view(track, tgt).tolist() == [True, True, False, False]
    coarse = Track(np.arange(4.0), states, np.zeros(4), H, CAM, gimbal=Gimbal(tilt_max_rad=g.tilt_max_rad,
                   gsd_max_m=1.0), gimbal_rad=np.array([tilt, pan]))
    assert in_view(coarse, tgt).all()  # the same images at a coarser limit all count


def test_the_view_is_counted_from_the_actual_angles_not_the_aim():
    g = Gimbal()
    states = np.array([[-200.0], [0.0], [20.0], [0.0]])
    tgt = np.zeros((2, 1))
    tilt, pan = gimbal_aim(states[:2], H, 0.0, tgt, g)
    seen = Track(np.zeros(1), states, np.zeros(1), H, CAM, gimbal=g, gimbal_rad=np.array([tilt, pan]))
    away = Track(np.zeros(1), states, np.zeros(1), H, CAM, gimbal=g, gimbal_rad=np.array([tilt, pan + math.pi]))
    assert in_view(seen, tgt).all() and not in_view(away, tgt).any()


def test_world_gimbal_follows_within_rate_and_only_gimballed_vehicles_have_one():
    w = World(scenario())
    veh = w.vehicles["uav1"]
    g = veh.spec.gimbal
    assert g is not None and w.vehicles["uav2"].spec.gimbal is None
    steps = []
    for _ in range(50):  # 20 deg/s: 3.5 s to 70 deg
        before = (veh.tilt_rad, veh.pan_rad)
        w.point_gimbals({}, 0.1)  # no aim: the nearest true target
        steps.append(max(abs(veh.tilt_rad - before[0]), abs(veh.pan_rad - before[1])))
        assert 0.0 <= veh.tilt_rad <= g.tilt_max_rad
    assert max(steps) <= g.rate_max_rad_s * 0.1 + 1e-12
    want = gimbal_aim(veh.x[:2], veh.alt_m, veh.yaw_rad, np.array([0.0, 100.0]), g)
    assert (veh.tilt_rad, veh.pan_rad) == pytest.approx((float(want[0]), float(want[1])))
    assert (w.vehicles["uav2"].tilt_rad, w.vehicles["uav2"].pan_rad) == (0.0, 0.0)


def test_the_gimbal_points_at_the_estimate_the_plan_flies_on():
    sc = scenario()
    mission = Mission(sc, DirectFleet(sc, FleetOptions()))
    t = np.arange(11) * 2.0
    states = np.array([[-300.0 + 20.0 * ti, 0.0, 20.0, 0.0] for ti in t])
    wrong = TargetTrack((0.0, -150.0), (0.0, 0.0), 0.0)  # the agent believes the target is west
    plan = Plan(t, states, np.zeros((11, 2)), (0.0, 0.0), H, CAM, gimbal=sc.vehicles[0].gimbal)
    mission.adopt({"uav1": plan.aimed(states[0, :2], 0.0, [wrong])})
    for _ in range(40):
        mission.step(lockstep=True)
    veh = mission.world.vehicles["uav1"]
    want = gimbal_aim(veh.x[:2], veh.alt_m, veh.yaw_rad, np.array([0.0, -150.0]), veh.spec.gimbal)
    assert (veh.tilt_rad, veh.pan_rad) == pytest.approx((float(want[0]), float(want[1])), abs=1e-6)
    assert veh.pan_rad < 0  # to the left: the estimate, not the truth (east)


def test_run_record_keeps_the_gimbal_angles(tmp_path):
    sc = scenario()
    mission = Mission(sc, DirectFleet(sc, FleetOptions()))
    mission.start()
    for _ in range(20):
        mission.step(lockstep=True)
    rec = mission.finish({}, 0.0)
    assert rec.tracks["uav1"].gimbal_rad.shape == (2, 21) and rec.tracks["uav2"].gimbal_rad is None
    save_record(rec, tmp_path / "r.json")
    back = load_record(tmp_path / "r.json", sc)
    assert np.allclose(back.tracks["uav1"].gimbal_rad, rec.tracks["uav1"].gimbal_rad)
    assert back.tracks["uav1"].gimbal == sc.vehicles[0].gimbal


def _camera_scenario(east_m: float):
    text = f"""
duration_s = 20.0
[detection]
p_detect = 1.0
[[vehicles]]
id = "uav1"
initial = {{ north_m = 0.0, east_m = 0.0, speed_m_s = 20.0, heading_deg = 0.0 }}
camera = {{ mount = "gimbal", tilt_max_deg = 80.0, rate_max_deg_s = 90.0 }}
[[targets]]
id = "tgt1"
east_m = {east_m}
"""
    return parse_scenario(tomllib.loads(text), "c.toml", scheme_names())


def test_the_camera_detector_sees_through_the_gimbal_within_its_resolution_limit():
    from cloverleaf.sim.truth.cameras import Cameras

    for east, seen in ((300.0, True), (600.0, False)):  # 600 m: beyond 0.25 m/px (516 m slant)
        sc = _camera_scenario(east)
        w, cams = World(sc), Cameras(sc)
        cams.look(w)
        assert cams.made == 0  # looking straight down: the target 300 m to the right is not in the image
        for _ in range(20):
            w.point_gimbals({}, 0.1)  # 2 s at 90 deg/s: on the target
        cams.next_s = 0.0
        cams.look(w)
        got = cams.take()
        assert bool(got) is seen
        if seen:
            n, e = got[0].fix.pos_ne_m
            assert math.hypot(n, e - east) < 5 * got[0].fix.sigma_m  # geolocated through the pointed camera


def test_maps_and_plots_draw_the_pointed_footprint():
    from cloverleaf.sim.reporting.geo_export import run_geojson
    from cloverleaf.sim.reporting.metrics import footprint_at

    sc = scenario()
    mission = Mission(sc, DirectFleet(sc, FleetOptions()))
    mission.start()
    for _ in range(100):
        mission.step(lockstep=True)
    rec = mission.finish({}, 0.0)
    tr, k = rec.tracks["uav1"], 100
    fp = footprint_at(tr, k)
    tgt = rec.target_ne[0][:, k]

    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    assert len({np.sign(cross(fp[(i + 1) % 4] - fp[i], tgt - fp[i])) for i in range(4)}) == 1  # around the target
    assert np.all(np.hypot(*(fp - tr.states[:2, k]).T) <= tr.gimbal.range_max_m(CAM))  # cut at the resolution range
    polys = [f for f in run_geojson(rec)["features"] if f["properties"]["kind"] == "footprint"
             and f["properties"]["vehicle"] == "uav1"]
    assert len(polys) == 2  # the marks at 0 and 10 s


def test_a_fleet_with_its_own_gimbal_devices_sets_the_angles_itself():
    sc = scenario()

    class DeviceFleet(DirectFleet):
        owns_gimbals = True  # e.g. a simulated autopilot's gimbal device, commanded over MAVLink

    mission = Mission(sc, DeviceFleet(sc, FleetOptions()))
    mission.world.vehicles["uav1"].pan_rad = 0.3
    for _ in range(10):
        mission.step(lockstep=True)
    assert (mission.world.vehicles["uav1"].tilt_rad, mission.world.vehicles["uav1"].pan_rad) == (0.0, 0.3)
