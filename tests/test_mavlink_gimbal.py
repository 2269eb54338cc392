"""The bridge points the camera's mount with what ArduPlane accepts (DO_SET_ROI_LOCATION as
COMMAND_INT, confirmed by its ACK), reads the mount's limits from MNT1_*, reads back the attitude
the mount reports, and refuses an ROI beyond the fence; over real UDP to the simulated ArduPlane."""

import math
import time

import numpy as np
import pytest
from _vehicle import Vehicle, make_bridge, wait
from pymavlink.dialects.v20 import ardupilotmega as M

from cloverleaf.agents.mavlink_gimbal import ROI_REFRESH_S, GimbalPointer
from cloverleaf.kernel.config import Fence
from cloverleaf.kernel.gimbal import Gimbal
from cloverleaf.kernel.plan import Plan
from cloverleaf.protocol.mavlink.units import mount_quaternion
from cloverleaf.sim.ardupilot.mount import GPS_POINT

G = Gimbal(tilt_max_rad=math.radians(60.0), rate_max_rad_s=math.radians(60.0))


def turning_plan(t0=0.0) -> Plan:
    t = t0 + np.linspace(0, 400, 11)
    return Plan(t, np.tile([0, 0, 15.0, 0], (11, 1)).astype(float), np.tile([0.0, math.radians(15.0)], (11, 1)),
                (0.0, 0.0), 91.44)


def start_pointing(bridge, aim_ne=(250.0, -120.0)) -> None:
    """Start the bridge, wait for its state and the mount's answer, fly a turn aimed at `aim_ne`."""
    bridge.start()
    assert wait(lambda: bridge.state() is not None and bridge.gimbal.has_mount)
    bridge.fly(turning_plan(), aim_ne)


@pytest.fixture
def gimballed(scenario_dir):
    v = Vehicle(scenario_dir, gimbal=G)
    yield v
    v.close()


def roi_commands(v):
    return [c for c in v.ep.events.commands if c[1] == "MAV_CMD_DO_SET_ROI_LOCATION"]


def sent_rois(tlog):
    """The ROI commands the bridge wrote to its tlog, as they went on the wire."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
    out = []
    while (msg := log.recv_match(type=["COMMAND_INT", "COMMAND_LONG"])) is not None:
        if msg.command == M.MAV_CMD_DO_SET_ROI_LOCATION:
            out.append(msg)
    return out


def test_the_bridge_points_the_mount_at_the_estimate_and_reads_back_its_attitude(gimballed, tmp_path):
    v = gimballed
    bridge = make_bridge(v, param_refresh_s=1.0, tlog=str(tmp_path / "uav1.tlog"))
    try:
        bridge.start()
        assert wait(lambda: bridge.state() is not None and bridge.gimbal.has_mount)
        assert bridge.gimbal.tilt_max_rad() == pytest.approx(math.radians(60.0))  # MNT1_PITCH_MAX -30
        bridge.fly(turning_plan(), (250.0, -120.0))
        assert wait(lambda: v.ep.mount.mode == GPS_POINT)
        n, e, alt = v.ep.mount.roi
        assert (n, e, alt) == (pytest.approx(250.0, abs=0.05), pytest.approx(-120.0, abs=0.05), 0.0)
        # the ROI went as ArduPlane takes it: a COMMAND_INT (its frame checked by the vehicle), ACCEPTED
        assert wait(lambda: bridge.health().commands and dict(bridge.health().commands)["acked"] >= 1)
        c = dict(bridge.health().commands)
        assert c["refused"] == 0 and c["roi_sent"] == 1 and c["roi_refused"] == 0 and v.ep.counters.mount_refused == 0
        # the reported attitude is the device's (asked for at the telemetry rate once a mount is known)
        assert wait(lambda: bridge.gimbal.reports >= 10)
        v.paused.set()  # the vehicle stands: one more report, of where the device is now
        time.sleep(0.1)
        n = bridge.gimbal.reports
        v.ep._emit(M.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS)
        assert wait(lambda: bridge.gimbal.reports > n)
        r = bridge.gimbal.report
        assert (r.tilt_rad, r.pan_rad) == (pytest.approx(v.ep.mount.tilt_rad, abs=1e-4),
                                           pytest.approx(v.ep.mount.pan_rad, abs=1e-4))
        v.paused.clear()
        # the same estimate again and again: no new ROI until the refresh; one moved 20 m: at once
        for _ in range(5):
            bridge.fly(turning_plan(), (250.0, -120.0))
            time.sleep(0.1)
        assert len(roi_commands(v)) == 1
        bridge.fly(turning_plan(), (270.0, -120.0))
        assert wait(lambda: len(roi_commands(v)) == 2)
        assert v.ep.mount.roi[0] == pytest.approx(270.0, abs=0.05)
        assert wait(lambda: len(roi_commands(v)) == 3, timeout=ROI_REFRESH_S + 10)  # the refresh
        assert "mount" not in bridge.health().note
    finally:
        bridge.close()
    wire = sent_rois(tmp_path / "uav1.tlog")
    assert len(wire) == 3 and all(m.get_type() == "COMMAND_INT" and m.frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
                                  and m.param1 == 0 and m.z == 0.0 for m in wire)


def test_an_estimate_beyond_the_fence_is_not_sent_and_is_counted(gimballed):
    v = gimballed
    bridge = make_bridge(v, fence=Fence(radius_m=2000.0))
    try:
        start_pointing(bridge, (2500.0, 0.0))
        assert wait(lambda: dict(bridge.health().commands).get("roi_refused", 0) >= 1)
        time.sleep(0.5)
        assert roi_commands(v) == [] and v.ep.mount.roi is None
    finally:
        bridge.close()


def test_no_mount_no_roi(vehicle):
    bridge = make_bridge(vehicle)
    try:
        bridge.start()
        assert wait(lambda: bridge.state() is not None)
        bridge.fly(turning_plan(), (100.0, 100.0))
        time.sleep(1.5)  # the MNT1_* reads go unanswered: this vehicle has no mount
        assert bridge.gimbal.has_mount is None and roi_commands(vehicle) == []
        assert "roi_sent" not in dict(bridge.health().commands)
    finally:
        bridge.close()


class _Cmds:
    def __init__(self):
        self.sent = []

    def command_int(self, *a):
        self.sent.append(a)

    def command_long(self, *a):
        pass


def test_reports_with_a_nan_or_non_unit_quaternion_are_dropped_and_counted():
    g = GimbalPointer("uav1", _Cmds(), 40.0, -77.0, Fence(), 10.0)
    mav = M.MAVLink(None)
    good = mav.gimbal_device_attitude_status_encode(0, 0, 1000, M.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME,
                                                    list(mount_quaternion(0.7, -0.4)), 0, 0, 0, 0)
    g.on_status(good, 1.0, 0.3)
    assert (g.report.tilt_rad, g.report.pan_rad) == (pytest.approx(0.7), pytest.approx(-0.4))
    for q in ([float("nan"), 0, 0, 1], [2.0, 0, 0, 0]):
        g.on_status(mav.gimbal_device_attitude_status_encode(0, 0, 1100, 0, q, 0, 0, 0, 0), 1.1, 0.3)
    assert g.bad == 2 and g.reports == 1 and g.report.time_boot_ms == 1000
    # an earth-frame yaw is turned into the vehicle's frame with the vehicle's yaw
    earth = mav.gimbal_device_attitude_status_encode(0, 0, 1200, M.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME,
                                                     list(mount_quaternion(0.7, 1.0)), 0, 0, 0, 0)
    g.on_status(earth, 1.2, 0.3)
    assert g.report.pan_rad == pytest.approx(0.7)


def test_a_moving_estimate_is_carried_forward_between_plans():
    cmds = _Cmds()
    g = GimbalPointer("uav1", cmds, 40.0, -77.0, Fence(), 10.0)
    g.values["MNT1_TYPE"] = 6.0
    g.estimate(10.0, (0.0, 0.0))
    g.estimate(12.0, (20.0, 0.0))  # 10 m/s north
    g.point(13.0, 100.0, True)
    from cloverleaf.protocol.mavlink.units import global_e7_to_ned

    north, east = global_e7_to_ned(cmds.sent[-1][6], cmds.sent[-1][7], 40.0, -77.0)
    assert north == pytest.approx(30.0, abs=0.05) and east == pytest.approx(0.0, abs=0.05)
    assert cmds.sent[-1][:2] == (M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_SET_ROI_LOCATION)
    g.point(13.2, 100.2, True)  # at most every ROI_MIN_S
    assert len(cmds.sent) == 1
    g.point(13.2, 101.0, False)  # never while not commanding
    assert len(cmds.sent) == 1
