"""Wrong-but-well-formed MAVLink around the gimbal, over real UDP to the simulated ArduPlane:
a ground station that takes the camera, mount limits set the wrong way round, a reboot,
gimbal reports from others (the fast ones: tests/test_gimbal_attacks.py)."""

import math

import pytest

from cloverleaf.kernel.gimbal import Gimbal


# -- a ground station on the same autopilot (real UDP to the simulated ArduPlane) ---------------
def command(m, cmd, *p):
    """COMMAND_LONG from the ground station; its ACK (patient: two cores, other jobs)."""
    from _vehicle import ack
    from pymavlink.dialects.v20 import ardupilotmega as M2

    while m.recv_match(blocking=False) is not None:
        pass  # a full socket buffer (telemetry while the test waited) would drop the ACK
    m.mav.heartbeat_send(M2.MAV_TYPE_GCS, M2.MAV_AUTOPILOT_INVALID, 0, 0, 0)  # still here
    m.mav.command_long_send(1, 1, cmd, 0, *(list(p) + [0] * (7 - len(p))))
    return ack(m, cmd, timeout=15.0)


@pytest.fixture
def gimballed(scenario_dir):
    from _vehicle import Vehicle

    v = Vehicle(scenario_dir, gimbal=Gimbal())
    yield v
    v.close()


def test_a_ground_station_that_takes_the_camera_keeps_it_until_it_releases_it(gimballed):
    """ArduPilot obeys the last pointing command from anyone and only records who has the
    gimbal manager's primary control; the bridge takes control before it points, and yields
    while a ground station has it (was: its ROI took the camera back within 5 s)."""
    import time

    from _vehicle import gcs, make_bridge, wait
    from pymavlink.dialects.v20 import ardupilotmega as M2
    from test_mavlink_gimbal import roi_commands, start_pointing, turning_plan

    from cloverleaf.agents.mavlink_gimbal import ROI_REFRESH_S
    from cloverleaf.protocol.mavlink.connection import ONBOARD_COMPONENT

    v = gimballed
    bridge = make_bridge(v)
    try:
        start_pointing(bridge)
        assert wait(lambda: v.ep.mount.control == (1, ONBOARD_COMPONENT) and v.ep.mount.roi is not None)
        m = gcs(v)
        assert command(m, M2.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, -2, -2, -1).result == M2.MAV_RESULT_ACCEPTED
        home = v.scenario.home_lat_deg, v.scenario.home_lon_deg
        assert command(m, M2.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0, home[0] + 0.001, home[1]).result == \
            M2.MAV_RESULT_ACCEPTED
        assert wait(lambda: bridge.gimbal.controller == (250, m.mav.srcComponent))
        n = len(roi_commands(v))
        for _ in range(int(ROI_REFRESH_S / 0.5) + 4):  # past the refresh, with a moving estimate
            bridge.fly(turning_plan(), (250.0 + 10 * _, -120.0))
            time.sleep(0.5)
        assert len(roi_commands(v)) == n and v.ep.mount.roi[0] == pytest.approx(111.2, abs=1.0)
        assert "controlled by system 250" in bridge.health().note
        assert dict(bridge.health().commands)["gimbal_yielded"] == 1
        # released: the bridge takes control again and points at once
        assert command(m, M2.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, -3, -3, -1).result == M2.MAV_RESULT_ACCEPTED
        bridge.fly(turning_plan(), (300.0, -120.0))
        assert wait(lambda: v.ep.mount.roi is not None and v.ep.mount.roi[0] == pytest.approx(300.0, abs=0.1))
        assert v.ep.mount.control == (1, ONBOARD_COMPONENT) and bridge.gimbal.controller is None
        m.close()
    finally:
        bridge.close()


def test_after_a_reboot_the_bridge_takes_the_camera_and_points_it_again(scenario_dir):
    """The rebooted mount has forgotten the ROI, the stream rates and who had control; the
    autopilot is back in FBWA, and the bridge (--engage) re-engages GUIDED once its clock is
    re-paired (`tests/test_bridge_reboot.py`), then claims the camera and points it."""
    import time

    from _vehicle import Vehicle, make_bridge, wait
    from test_mavlink_gimbal import start_pointing, turning_plan

    from cloverleaf.protocol.mavlink.connection import ONBOARD_COMPONENT

    v = Vehicle(scenario_dir, gimbal=Gimbal(), stamping="ardupilot", boot_s=412.0)  # a reboot steps its clock back
    bridge = make_bridge(v)
    try:
        start_pointing(bridge)
        assert wait(lambda: v.ep.mount.control == (1, ONBOARD_COMPONENT) and v.ep.mount.roi is not None)
        v.paused.set()
        time.sleep(0.05)
        v.ep.reboot(gps_gone_s=0.0)
        v.paused.clear()
        assert v.ep.mount.roi is None and v.ep.mount.control == (0, 0)
        for _ in range(240):  # (re-pairing its clock and re-engaging come first)
            bridge.fly(turning_plan(), (250.0, -120.0))
            if v.ep.mount.roi is not None and v.ep.mount.control == (1, ONBOARD_COMPONENT):
                break
            time.sleep(0.25)
        assert v.ep.mount.roi is not None and v.ep.mount.roi[0] == pytest.approx(250.0, abs=0.1)
        assert v.ep.mount.control == (1, ONBOARD_COMPONENT)
        n = bridge.gimbal.reports
        assert wait(lambda: bridge.gimbal.reports > n + 5)  # the attitude stream asked for again
    finally:
        bridge.close()
        v.close()


def test_mount_limits_set_the_wrong_way_round_or_absurd_mid_flight(gimballed):
    """A ground station's PARAM_SET: MNT1_PITCH_MIN above MAX, an absurd neutral angle. The
    simulated mount clamps as ArduPilot's constrain_float does (to one end, never between),
    stays within its own limits and rate, and the bridge says the limits are wrong."""
    import time

    from _vehicle import gcs, make_bridge, recv, wait
    from pymavlink.dialects.v20 import ardupilotmega as M2
    from test_mavlink_gimbal import start_pointing

    from cloverleaf.sim.ardupilot.mount import MAVLINK_TARGETING, NEUTRAL

    v = gimballed
    bridge = make_bridge(v, param_refresh_s=1.0)
    try:
        start_pointing(bridge)
        m = gcs(v)
        for name, value in ((b"MNT1_PITCH_MIN", -20.0), (b"MNT1_PITCH_MAX", -70.0)):
            m.mav.param_set_send(1, 1, name, value, M2.MAV_PARAM_TYPE_INT16)
            assert recv(m, "PARAM_VALUE", cond=lambda p, n=name: p.param_id == n.decode()) is not None
        assert wait(lambda: "wrong way round" in bridge.health().note)
        dev = v.ep.mount
        dev.set_angle_target(-45.0, 0.0, False)  # below MIN (-20): MIN, as constrain_float
        assert dev.angle.pitch_deg == -20.0 and dev.mode == MAVLINK_TARGETING
        dev.set_angle_target(-10.0, 0.0, False)  # above MAX (-70): MAX
        assert dev.angle.pitch_deg == -70.0
        m.mav.param_set_send(1, 1, b"MNT1_NEUTRAL_Y", 1e30, M2.MAV_PARAM_TYPE_REAL32)
        assert recv(m, "PARAM_VALUE", cond=lambda p: p.param_id == "MNT1_NEUTRAL_Y") is not None
        assert command(m, M2.MAV_CMD_DO_MOUNT_CONFIGURE, NEUTRAL).result == M2.MAV_RESULT_ACCEPTED
        for _ in range(10):
            time.sleep(0.1)
            assert 0.0 <= dev.tilt_rad <= Gimbal().tilt_max_rad + 1e-9 and math.isfinite(dev.pan_rad)
        m.close()
    finally:
        bridge.close()


def test_a_gimbal_status_from_another_system_or_component_does_not_reach_the_bridge(gimballed):
    """A ground station, the gimbal's own component (its raw report; the autopilot re-sends
    the mount's as component 1) and another aircraft: foreign, counted, the report unchanged."""
    import time

    from _vehicle import make_bridge, wait
    from pymavlink import mavutil

    from cloverleaf.protocol.mavlink.units import mount_quaternion

    v = gimballed
    bridge = make_bridge(v)
    try:
        from test_mavlink_gimbal import start_pointing

        start_pointing(bridge)
        assert wait(lambda: bridge.gimbal.reports >= 3)
        v.paused.set()  # the vehicle stands and sends nothing: only the forgeries arrive
        time.sleep(0.2)
        reports, foreign = bridge.gimbal.reports, bridge.mav.foreign
        port = bridge.mav.conn.port.getsockname()[1]
        for src in ((255, 190), (1, 154), (2, 1)):
            m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=src[0], source_component=src[1])
            m.mav.gimbal_device_attitude_status_send(0, 0, 5000, 32, list(mount_quaternion(1.5, 3.0)), 0, 0, 0, 0,
                                                     0, 0, 1)
            m.close()
        assert wait(lambda: bridge.mav.foreign >= foreign + 3)
        assert bridge.gimbal.reports == reports and bridge.gimbal.report.tilt_rad != pytest.approx(1.5)
        v.paused.clear()
    finally:
        bridge.close()


def test_a_ground_stations_roi_none_without_control_is_overridden_at_the_refresh(gimballed):
    """DO_SET_ROI_NONE clears the ROI and sends the mount to its default mode, as ArduPilot's
    `clear_roi_target`; a ground station that did not take control has no claim the bridge can
    see, so the bridge's next ROI (at the latest after ROI_REFRESH_S) points the camera again."""
    from _vehicle import gcs, make_bridge, wait
    from pymavlink.dialects.v20 import ardupilotmega as M2
    from test_mavlink_gimbal import start_pointing

    from cloverleaf.agents.mavlink_gimbal import ROI_REFRESH_S
    from cloverleaf.sim.ardupilot.mount import GPS_POINT, NEUTRAL

    v = gimballed
    bridge = make_bridge(v)
    try:
        start_pointing(bridge)
        assert wait(lambda: v.ep.mount.mode == GPS_POINT)
        m = gcs(v)
        assert command(m, M2.MAV_CMD_DO_SET_ROI_NONE).result == M2.MAV_RESULT_ACCEPTED
        assert v.ep.mount.roi is None and v.ep.mount.mode == NEUTRAL
        assert wait(lambda: v.ep.mount.mode == GPS_POINT, timeout=ROI_REFRESH_S + 15)
        assert v.ep.mount.roi[0] == pytest.approx(250.0, abs=0.1) and bridge.gimbal.controller is None
        m.close()
    finally:
        bridge.close()
