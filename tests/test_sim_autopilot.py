"""MAVLink over UDP: the simulated autopilot's endpoint driven by a pymavlink ground
station, the agent's bridge, MAVProxy, garbage on the ports (units and the inner loop
without sockets: test_mavlink_units.py)."""

import math
import socket
import time

import numpy as np
import pytest
from _vehicle import make_bridge
from pymavlink import mavutil

from cloverleaf.protocol.mavlink import units as mu
from cloverleaf.sim.ardupilot.autopilot import MODES

M = mavutil.mavlink
LAT0, LON0 = 40.7934, -77.86


def gcs(vehicle):
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{vehicle.ep.port}", source_system=250)
    m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
    assert hb is not None
    return m, hb


TEXTS: list[str] = []


def ack(m, command, timeout=3):
    """The ACK for `command`; STATUSTEXTs seen on the way are kept in TEXTS."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        a = m.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.5)
        if a is not None and a.get_type() == "STATUSTEXT":
            TEXTS.append(a.text)
        elif a is not None and a.command == command:
            return a
    return None


def test_heartbeat_says_armed_fixed_wing_ardupilot(vehicle):
    m, hb = gcs(vehicle)
    assert hb.type == M.MAV_TYPE_FIXED_WING and hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == MODES["FBWA"]
    assert m.mode_mapping()["GUIDED"] == 15
    for kind in ("GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "SYS_STATUS", "WIND"):
        assert m.recv_match(type=kind, blocking=True, timeout=3) is not None, kind


def test_set_mode_guided_and_a_mode_not_flown(vehicle):
    m, _ = gcs(vehicle)
    m.set_mode("GUIDED")
    assert ack(m, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_ACCEPTED
    assert vehicle.ap.mode == MODES["GUIDED"]
    TEXTS.clear()
    m.set_mode("QHOVER")  # ArduPlane without a quadplane: FAILED, "Q_ENABLE 0"
    assert ack(m, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_FAILED
    assert "Q_ENABLE 0" in TEXTS
    assert vehicle.ap.mode == MODES["GUIDED"]


def test_reposition_sets_the_guided_point_and_altitude(vehicle):
    m, _ = gcs(vehicle)
    lat, lon = mu.ned_to_global_e7(300.0, -200.0, vehicle.scenario.home_lat_deg, vehicle.scenario.home_lon_deg)
    m.mav.command_int_send(1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0, -1,
                           M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, 0, lat, lon, 120.0)
    assert ack(m, M.MAV_CMD_DO_REPOSITION).result == M.MAV_RESULT_ACCEPTED
    assert vehicle.ap.mode == MODES["GUIDED"]
    assert vehicle.ap.guided_ne_m == pytest.approx((300.0, -200.0), abs=0.05)
    assert vehicle.ap.guided_alt_m == pytest.approx(120.0)


def test_change_speed_and_its_refusal(vehicle):
    m, _ = gcs(vehicle)
    m.mav.command_long_send(1, 1, M.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 14.0, -1, 0, 0, 0, 0)
    assert ack(m, M.MAV_CMD_DO_CHANGE_SPEED).result == M.MAV_RESULT_ACCEPTED
    assert vehicle.ap.target_speed_m_s == 14.0
    m.mav.command_long_send(1, 1, M.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 99.0, -1, 0, 0, 0, 0)
    assert ack(m, M.MAV_CMD_DO_CHANGE_SPEED).result == M.MAV_RESULT_FAILED  # Plane::do_change_speed
    assert vehicle.ap.target_speed_m_s == 14.0 and vehicle.ap.speed_refused == 1


def test_message_interval_changes_the_stream_rate(vehicle):
    m, _ = gcs(vehicle)
    m.mav.command_long_send(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, M.MAVLINK_MSG_ID_WIND, -1, 0, 0, 0, 0, 0)
    assert ack(m, M.MAV_CMD_SET_MESSAGE_INTERVAL).result == M.MAV_RESULT_ACCEPTED
    assert vehicle.ep.intervals_s[M.MAVLINK_MSG_ID_WIND] == 0.0
    m.mav.command_long_send(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 9999, 1e5, 0, 0, 0, 0, 0)
    assert ack(m, M.MAV_CMD_SET_MESSAGE_INTERVAL).result == M.MAV_RESULT_FAILED
    assert "No ap_message for mavlink id (9999)" in TEXTS


def test_attitude_target_roll_only(vehicle):
    m, _ = gcs(vehicle)
    m.set_mode("GUIDED")
    ack(m, M.MAV_CMD_DO_SET_MODE)
    q = mu.roll_to_quaternion(math.radians(-20))
    m.mav.set_attitude_target_send(0, 1, 1, 0xC6, q, 0, 0, 0, 0)
    deadline = time.monotonic() + 3
    while abs(vehicle.ap.forced_roll_rad - math.radians(-20)) > 1e-3 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert vehicle.ap.forced_roll_rad == pytest.approx(math.radians(-20), abs=1e-4)
    before = vehicle.ap.forced_roll_rad
    m.mav.set_attitude_target_send(0, 1, 1, 0xFF, mu.roll_to_quaternion(0.4), 0, 0, 0, 0)  # ignores all
    time.sleep(0.3)
    assert vehicle.ap.forced_roll_rad == before


def test_garbage_and_unexpected_messages_change_nothing(vehicle):
    m, _ = gcs(vehicle)
    snapshot = (vehicle.ap.mode, vehicle.ap.target_speed_m_s, vehicle.ap.guided_ne_m, vehicle.ap.forced_roll_t_s)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rng = np.random.default_rng(0)
    for _ in range(2000):
        s.sendto(rng.integers(0, 256, rng.integers(1, 300), dtype=np.uint8).tobytes(), ("127.0.0.1", vehicle.ep.port))
    s.close()
    # valid but unexpected: telemetry a vehicle never expects, commands for another system
    m.mav.global_position_int_send(0, 1, 2, 3, 4, 5, 6, 7, 8)
    m.mav.param_request_list_send(1, 1)
    m.mav.command_long_send(7, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 15, 0, 0, 0, 0, 0)
    time.sleep(0.5)
    assert vehicle.thread.is_alive()
    ap = vehicle.ap
    assert (ap.mode, ap.target_speed_m_s, ap.guided_ne_m, ap.forced_roll_t_s) == snapshot
    assert vehicle.ep.counters.bad_data > 0 and vehicle.ep.counters.unexpected >= 3
    assert m.recv_match(type="HEARTBEAT", blocking=True, timeout=3) is not None  # still talking


# --------------------------------------------------------------------------- bridge
def test_bridge_state_matches_truth_and_engages_guided_when_asked(vehicle):
    bridge = make_bridge(vehicle)
    try:
        bridge.start()
        deadline = time.monotonic() + 5
        while (bridge.state() is None or vehicle.ap.mode != MODES["GUIDED"]) and time.monotonic() < deadline:
            time.sleep(0.05)
        st = bridge.state()
        assert vehicle.ap.mode == MODES["GUIDED"]
        vehicle.paused.set()
        time.sleep(0.2)
        vehicle.ep.next_due_s = {mid: 0.0 for mid in vehicle.ep.next_due_s}  # report now
        vehicle.ep.update(vehicle.x, vehicle.t, np.zeros(2))
        time.sleep(0.2)
        st = bridge.state()
        assert st.t_s == pytest.approx(vehicle.t, abs=1e-3)
        assert st.x[:2] == pytest.approx(vehicle.x[:2], abs=0.05)
        assert st.x[2] == pytest.approx(vehicle.x[2], abs=1e-3)
        assert mu.wrap_pi(st.x[3] - vehicle.x[3]) == pytest.approx(0.0, abs=1e-5)
    finally:
        bridge.close()


def test_bridge_flies_a_plan_and_notices_a_lost_link(vehicle):
    from cloverleaf.kernel.plan import Plan

    bridge = make_bridge(vehicle)
    try:
        bridge.start()
        t = np.linspace(0, 400, 11)
        plan = Plan(t, np.tile([0, 0, 15.0, 0], (11, 1)), np.tile([0.0, math.radians(15)], (11, 1)), (0.0, 0.0), 91.44)
        bridge.fly(plan, None)
        deadline = time.monotonic() + 5
        while vehicle.ap.forced_roll_t_s is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert vehicle.ap.forced_roll_rad == pytest.approx(math.radians(15), abs=1e-3)
        assert not bridge.link_lost
        vehicle.stop.set()  # the autopilot goes silent
        deadline = time.monotonic() + 6
        while not bridge.link_lost and time.monotonic() < deadline:
            time.sleep(0.1)
        assert bridge.link_lost and "link lost" in bridge.health().note
    finally:
        bridge.close()


def test_bridge_safe_loiter_hands_the_aircraft_to_guided_over_the_hold_point(vehicle):
    """The vehicle-link contract's `loiter`: the roll stream stops, the guided point moves
    over the hold point, and the autopilot circles there on its own."""
    from cloverleaf.kernel.plan import Plan

    bridge = make_bridge(vehicle)
    try:
        bridge.start()
        t = np.linspace(0, 400, 11)
        plan = Plan(t, np.tile([0, 0, 15.0, 0], (11, 1)), np.tile([0.0, math.radians(15)], (11, 1)), (0.0, 0.0), 91.44)
        bridge.fly(plan, (0.0, 0.0))
        deadline = time.monotonic() + 5
        while vehicle.ap.forced_roll_t_s is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert vehicle.ap.forced_roll_t_s is not None and bridge.health().engaged
        bridge.loiter(plan, (300.0, -200.0))
        time.sleep(0.5)
        streamed = vehicle.ep.counters.attitude_targets
        time.sleep(1.0)
        assert vehicle.ep.counters.attitude_targets == streamed  # no more roll commands
        assert vehicle.ap.guided_ne_m == pytest.approx((300.0, -200.0), abs=1.0)
        assert vehicle.ap.mode == MODES["GUIDED"]
    finally:
        bridge.close()


def test_bridge_reports_rejected_commands(vehicle):
    bridge = make_bridge(vehicle)
    try:
        bridge.start()
        bridge._command_long(M.MAV_CMD_DO_CHANGE_SPEED, 0, 99.0, -1)
        deadline = time.monotonic() + 3
        while not bridge.commands.rejected and time.monotonic() < deadline:
            time.sleep(0.05)
        assert bridge.commands.rejected and "rejected" in bridge.health().note
    finally:
        bridge.close()


def test_garbage_sent_to_the_bridge_changes_nothing(vehicle):
    bridge = make_bridge(vehicle)
    try:
        bridge.start()
        deadline = time.monotonic() + 5
        while bridge.state() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        vehicle.paused.set()
        time.sleep(0.3)
        before = bridge.state()
        _host, port = bridge.mav.conn.port.getsockname()
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rng = np.random.default_rng(1)
        for _ in range(2000):
            s.sendto(rng.integers(0, 256, rng.integers(1, 300), dtype=np.uint8).tobytes(), ("127.0.0.1", port))
        # a well-formed message from a stranger (system 42) claiming another position
        stranger = mavutil.mavlink.MAVLink(None, srcSystem=42, srcComponent=1)
        s.sendto(stranger.global_position_int_encode(999, 1, 2, 3, 4, 5, 6, 7, 8).pack(stranger), ("127.0.0.1", port))
        s.close()
        time.sleep(0.5)
        assert bridge._reader.is_alive()
        assert bridge.state() is before
    finally:
        bridge.close()
