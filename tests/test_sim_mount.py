"""The simulated ArduPlane's gimbal (sim.ardupilot.mount), over real UDP with pymavlink as the
ground station: what ArduPilot's mount accepts and refuses, what it reports, its limits and rate."""

import math
import time

import numpy as np
import pytest
from _vehicle import Vehicle, ack, gcs, make_bridge, recv, wait
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from test_mavlink_gimbal import turning_plan

from cloverleaf.kernel.gimbal import Gimbal
from cloverleaf.protocol.mavlink import units as mu
from cloverleaf.sim.ardupilot.mount import GPS_POINT, MAVLINK_TARGETING, NEUTRAL

M = mavlink2  # (mavutil.mavlink is the MAVLink 1 dialect here: no gimbal ids)
G = Gimbal(tilt_max_rad=math.radians(60.0), pan_min_rad=-math.pi, pan_max_rad=math.pi,
           rate_max_rad_s=math.radians(30.0))


@pytest.fixture
def gimballed(scenario_dir):
    v = Vehicle(scenario_dir, gimbal=G)
    yield v
    v.close()


def roi_int(m, lat_e7, lon_e7, alt_m=0.0, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, p1=0.0,
            cmd=M.MAV_CMD_DO_SET_ROI_LOCATION):
    m.mav.command_int_send(1, 1, frame, cmd, 0, 0, p1, 0, 0, 0, lat_e7, lon_e7, alt_m)
    return ack(m, cmd)


def target_e7(v, north, east):
    return mu.ned_to_global_e7(north, east, v.scenario.home_lat_deg, v.scenario.home_lon_deg)


def attitude(m):
    s = recv(m, "GIMBAL_DEVICE_ATTITUDE_STATUS", timeout=4)
    assert s is not None
    return s, mu.quaternion_to_mount(tuple(s.q))


def test_roi_location_as_command_int_is_accepted_and_the_reported_attitude_points_at_it(gimballed):
    v, m = gimballed, gcs(gimballed)
    s, (tilt, pan) = attitude(m)  # EXTRA3's 1 Hz, before any command: the neutral angle, straight down
    assert tilt == pytest.approx(0.0, abs=1e-3) and s.gimbal_device_id == 1
    assert s.flags == M.GIMBAL_DEVICE_FLAGS_ROLL_LOCK | M.GIMBAL_DEVICE_FLAGS_PITCH_LOCK | \
        M.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
    lat, lon = target_e7(v, 300.0, 200.0)
    assert roi_int(m, lat, lon).result == M.MAV_RESULT_ACCEPTED
    assert v.ep.mount.mode == GPS_POINT
    dev = v.ep.mount
    def settled():
        want = dev.wanted(v.x[:2], v.ap.alt_m, v.x[3], v.t)
        return abs(min(want[0], G.tilt_max_rad) - dev.tilt_rad) < 0.01 and abs(mu.wrap_pi(dev.pan_rad - want[1])) < 0.01

    assert wait(settled)
    v.paused.set()  # hold the vehicle still: the geometry and the report of one instant
    time.sleep(0.1)
    d_n, d_e = 300.0 - v.x[0], 200.0 - v.x[1]
    assert dev.tilt_rad == pytest.approx(min(math.atan2(math.hypot(d_n, d_e), v.ap.alt_m), G.tilt_max_rad), abs=0.02)
    assert mu.wrap_pi(dev.pan_rad + v.x[3] - math.atan2(d_e, d_n)) == pytest.approx(0.0, abs=0.03)
    m.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS,
                            0, 0, 0, 0, 0, 0)
    assert ack(m, M.MAV_CMD_REQUEST_MESSAGE).result == M.MAV_RESULT_ACCEPTED
    s = recv(m, "GIMBAL_DEVICE_ATTITUDE_STATUS", cond=lambda s: s.flags & M.GIMBAL_DEVICE_FLAGS_YAW_LOCK)
    assert s is not None  # GPS_POINT: yaw locked to the scenery
    tilt, pan = mu.quaternion_to_mount(tuple(s.q))  # the device's own angles, as reported
    assert (tilt, pan) == (pytest.approx(dev.tilt_rad, abs=1e-5), pytest.approx(dev.pan_rad, abs=1e-5))
    v.paused.clear()
    assert roi_int(m, 0, 0, cmd=M.MAV_CMD_DO_SET_ROI_NONE).result == M.MAV_RESULT_ACCEPTED
    assert v.ep.mount.mode == NEUTRAL and wait(lambda: v.ep.mount.tilt_rad < 1e-3)


def test_the_roi_as_command_long_is_in_degrees_and_relative_altitude(gimballed):
    v, m = gimballed, gcs(gimballed)
    lat, lon = target_e7(v, -400.0, 50.0)
    m.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0, 0, lat / 1e7, lon / 1e7, 0)
    assert ack(m, M.MAV_CMD_DO_SET_ROI_LOCATION).result == M.MAV_RESULT_ACCEPTED
    n, e, alt = v.ep.mount.roi
    # COMMAND_LONG carries float32 degrees: about 0.5 m at this latitude (ArduPilot loses the same)
    assert (n, e, alt) == (pytest.approx(-400.0, abs=1.0), pytest.approx(50.0, abs=1.0), 0.0)


def test_wrong_but_well_formed_roi_commands_are_refused_as_arduplane_refuses_them(gimballed):
    v, m = gimballed, gcs(gimballed)
    lat, lon = target_e7(v, 100.0, 100.0)
    # a local frame is no location (location_from_command_t): DENIED; so are NaN and absurd altitudes,
    # an infinite or fractional gimbal id; a gimbal that is not there: FAILED
    assert roi_int(m, lat, lon, frame=M.MAV_FRAME_LOCAL_NED).result == M.MAV_RESULT_DENIED
    assert roi_int(m, lat, lon, alt_m=float("nan")).result == M.MAV_RESULT_DENIED
    assert roi_int(m, lat, lon, alt_m=1e6).result == M.MAV_RESULT_DENIED
    assert roi_int(m, 950_000_000, lon).result == M.MAV_RESULT_DENIED
    assert roi_int(m, lat, lon, p1=float("inf")).result == M.MAV_RESULT_DENIED
    assert roi_int(m, lat, lon, p1=1.5).result == M.MAV_RESULT_DENIED
    assert roi_int(m, lat, lon, p1=3.0).result == M.MAV_RESULT_FAILED
    assert v.ep.mount.mode == NEUTRAL and v.ep.mount.roi is None  # none of them changed anything
    assert v.ep.counters.mount_refused == 7
    # an ROI 50 km away is not refused: ArduPilot has no such check (the bridge has: test_mavlink_gimbal.py)
    far_lat, far_lon = target_e7(v, 50_000.0, 0.0)
    assert roi_int(m, far_lat, far_lon, p1=1.0).result == M.MAV_RESULT_ACCEPTED
    assert wait(lambda: v.ep.mount.tilt_rad == pytest.approx(G.tilt_max_rad))  # as far out as it can look


def test_pitch_yaw_commands_follow_the_mnt1_limits_and_the_device_rate(gimballed):
    v, m = gimballed, gcs(gimballed)
    # DO_GIMBAL_MANAGER_PITCHYAW: pitch -10° asks for tilt 80°, beyond MNT1_PITCH_MAX -30 (tilt 60°)
    m.mav.command_long_send(1, 1, M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, -10, 90, float("nan"), float("nan"),
                            0, 0, 0)
    assert ack(m, M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW).result == M.MAV_RESULT_ACCEPTED
    dev = v.ep.mount
    assert dev.mode == MAVLINK_TARGETING and dev.angle.pitch_deg == -30.0
    t0, tilt0 = v.t, dev.tilt_rad
    assert wait(lambda: v.t - t0 > 0.5)
    moved = dev.tilt_rad - tilt0
    assert 0 < moved <= G.rate_max_rad_s * (v.t - t0) + 1e-6  # no faster than the device's rate
    assert wait(lambda: dev.tilt_rad == pytest.approx(G.tilt_max_rad) and dev.pan_rad == pytest.approx(math.pi / 2))
    # one angle NaN: FAILED (neither angles nor rates, not all NaN); a wrong device id: FAILED
    m.mav.command_long_send(1, 1, M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, float("nan"), 10, float("nan"),
                            float("nan"), 0, 0, 0)
    assert ack(m, M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW).result == M.MAV_RESULT_FAILED
    m.mav.command_long_send(1, 1, M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, -60, 0, float("nan"), float("nan"),
                            0, 0, 4)
    assert ack(m, M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW).result == M.MAV_RESULT_FAILED
    # DO_MOUNT_CONTROL MAVLINK_TARGETING with centidegrees by mistake: FAILED, "invalid angle targets"
    m.mav.command_long_send(1, 1, M.MAV_CMD_DO_MOUNT_CONTROL, 0, -4500, 0, 0, 0, 0, 0, MAVLINK_TARGETING)
    assert ack(m, M.MAV_CMD_DO_MOUNT_CONTROL).result == M.MAV_RESULT_FAILED
    # a narrower yaw limit set as ArduPilot's are (PARAM_SET, whole degrees) holds the pan inside it
    m.mav.param_set_send(1, 1, b"MNT1_YAW_MAX", 45.4, M.MAV_PARAM_TYPE_INT16)
    assert recv(m, "PARAM_VALUE", cond=lambda p: p.param_id == "MNT1_YAW_MAX").param_value == 45.0
    assert wait(lambda: dev.pan_rad == pytest.approx(math.radians(45.0), abs=1e-6))
    assert dev.pan_rad <= math.radians(45.0) + 1e-9


def test_gimbal_manager_messages_on_request_and_no_mount_status(gimballed):
    m = gcs(gimballed)
    m.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION,
                            0, 0, 0, 0, 0, 0)
    info = recv(m, "GIMBAL_MANAGER_INFORMATION")
    assert info is not None and info.gimbal_device_id == 1
    assert (math.degrees(info.pitch_min), math.degrees(info.pitch_max)) == (pytest.approx(-90), pytest.approx(-30))
    assert not info.cap_flags & M.GIMBAL_MANAGER_CAP_FLAGS_HAS_ROLL_AXIS
    m.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS, 0, 0, 0, 0,
                            0, 0)
    assert recv(m, "GIMBAL_MANAGER_STATUS") is not None
    m.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_MOUNT_STATUS, 0, 0, 0, 0, 0, 0)
    assert ack(m, M.MAV_CMD_REQUEST_MESSAGE).result == M.MAV_RESULT_FAILED  # ArduPilot 4.3+ sends none
    m.mav.command_long_send(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, M.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS,
                            100_000, 0, 0, 0, 0, 0)
    assert ack(m, M.MAV_CMD_SET_MESSAGE_INTERVAL).result == M.MAV_RESULT_ACCEPTED
    first = recv(m, "GIMBAL_DEVICE_ATTITUDE_STATUS")
    n, t0 = 0, time.monotonic()
    while time.monotonic() - t0 < 1.0:
        n += recv(m, "GIMBAL_DEVICE_ATTITUDE_STATUS", timeout=0.5) is not None
    assert first is not None and n >= 4  # ~10 Hz of the vehicle's clock, whatever the machine's pace


def test_a_set_pitchyaw_message_with_angles_and_rates_is_ignored(gimballed):
    v, m = gimballed, gcs(gimballed)
    before = v.ep.counters.unexpected
    m.mav.gimbal_manager_set_pitchyaw_send(1, 1, 0, 0, -0.5, 0.2, 0.1, 0.1)
    assert wait(lambda: v.ep.counters.unexpected == before + 1)
    assert v.ep.mount.mode == NEUTRAL
    m.mav.gimbal_manager_set_pitchyaw_send(1, 1, 0, 0, math.radians(-50), math.radians(20), float("nan"),
                                           float("nan"))
    assert wait(lambda: v.ep.mount.mode == MAVLINK_TARGETING)
    assert v.ep.mount.angle.pitch_deg == pytest.approx(-50) and v.ep.mount.angle.yaw_deg == pytest.approx(20)


def test_without_a_gimbal_mount_commands_stay_unsupported(vehicle):
    m = gcs(vehicle)
    lat, lon = target_e7(vehicle, 100.0, 100.0)
    assert roi_int(m, lat, lon).result == M.MAV_RESULT_UNSUPPORTED
    assert "MNT1_TYPE" not in vehicle.ep.params
    m.mav.command_long_send(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, M.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS,
                            100_000, 0, 0, 0, 0, 0)
    assert ack(m, M.MAV_CMD_SET_MESSAGE_INTERVAL).result == M.MAV_RESULT_FAILED
    assert recv(m, "GIMBAL_DEVICE_ATTITUDE_STATUS", timeout=1.5) is None


def test_the_device_never_leaves_its_limits_whatever_it_is_asked():
    from cloverleaf.sim.ardupilot.mount import MountDevice, mount_specs
    from cloverleaf.sim.ardupilot.params import ParamTable

    g = Gimbal(tilt_max_rad=math.radians(60.0), pan_min_rad=math.radians(-90), pan_max_rad=math.radians(90),
               rate_max_rad_s=math.radians(40.0))
    dev = MountDevice(g, ParamTable(mount_specs(g)))
    rng = np.random.default_rng(1000)
    t, prev = 0.0, None
    for _ in range(400):
        if rng.random() < 0.1:
            dev.set_angle_target(float(rng.uniform(-200, 200)), float(rng.choice([rng.uniform(-400, 400), np.nan])),
                                 bool(rng.random() < 0.5))
        if rng.random() < 0.05:
            dev.set_roi(float(rng.uniform(-3e3, 3e3)), float(rng.uniform(-3e3, 3e3)), 0.0)
        dev.step(rng.uniform(-500, 500, 2), 100.0, float(rng.uniform(-math.pi, math.pi)), t)
        assert 0.0 <= dev.tilt_rad <= g.tilt_max_rad + 1e-12
        assert g.pan_min_rad - 1e-12 <= dev.pan_rad <= g.pan_max_rad + 1e-12
        if prev is not None:
            assert abs(dev.tilt_rad - prev[0]) <= g.rate_max_rad_s * 0.1 + 1e-9
            assert abs(dev.pan_rad - prev[1]) <= g.rate_max_rad_s * 0.1 + 1e-9
        prev, t = (dev.tilt_rad, dev.pan_rad), t + 0.1
    assert dev.nan_angles > 0  # NaN yaws were constrained to the middle, as ArduPilot's constrain_float


def test_mnt1_type_0_takes_effect_at_the_reboot_and_then_the_bridge_points_nothing(gimballed):
    v, m = gimballed, gcs(gimballed)
    m.mav.param_set_send(1, 1, b"MNT1_TYPE", 0, M.MAV_PARAM_TYPE_INT8)
    assert recv(m, "PARAM_VALUE", cond=lambda p: p.param_id == "MNT1_TYPE").param_value == 0.0
    assert v.ep.mount is not None  # @RebootRequired: still there until the reboot
    v.paused.set()
    time.sleep(0.05)
    v.ep.reboot(gps_gone_s=0.0)
    v.paused.clear()
    assert v.ep.mount is None
    lat, lon = target_e7(v, 100.0, 100.0)
    assert roi_int(m, lat, lon).result == M.MAV_RESULT_ACCEPTED  # as ArduPlane: the mount library points nothing
    assert roi_int(m, lat, lon, p1=1.0).result == M.MAV_RESULT_FAILED  # no such mount
    m.mav.command_long_send(1, 1, M.MAV_CMD_DO_MOUNT_CONTROL, 0, -45, 0, 0, 0, 0, 0, MAVLINK_TARGETING)
    assert ack(m, M.MAV_CMD_DO_MOUNT_CONTROL).result == M.MAV_RESULT_FAILED
    assert recv(m, "GIMBAL_DEVICE_ATTITUDE_STATUS", timeout=1.5) is None
    bridge = make_bridge(v)
    try:
        bridge.start()
        assert wait(lambda: bridge.state() is not None and bridge.gimbal.has_mount is False)
        bridge.fly(turning_plan(), (100.0, 100.0))
        time.sleep(1.0)
        assert bridge.gimbal.roi_sent == 0 and "no mount" in bridge.health().note
    finally:
        bridge.close()
