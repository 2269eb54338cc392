"""Issue 26 attacked (continued from test_autopilot_attacks.py): the target source, the
simulated ArduPlane and reboots, with inputs nobody meant to send; "found" tests failed
before their fix."""

import logging
import math
import socket
import threading
import time

import pytest
from _vehicle import START_UNIX, command, gcs, make_bridge, recv, wait
from pymavlink import mavutil

from cloverleaf.protocol.codec import decode
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.transport import MemoryBus, MemoryTransport
from cloverleaf.target_source import SourceConfig, TargetSource

M = mavutil.mavlink



# --------------------------------------------------------------------------- the target source
def test_found_fixes_with_no_position_or_a_nan_velocity_are_not_published_as_fixes(caplog):
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    bus, keys = MemoryBus(), Keys("m")
    got = []
    MemoryTransport(bus).subscribe(keys.target(), lambda k, p: got.append(p))
    src = TargetSource(SourceConfig(kind="mavlink", target="tgt1", mission="m", home_lat_deg=40.0, home_lon_deg=-86.0,
                                    mission_start_unix_s=START_UNIX, connection=f"udpin:127.0.0.1:{port}", sysid=10,
                                    message="FOLLOW_TARGET"), MemoryTransport(bus))
    runner = threading.Thread(target=src.run, kwargs={"max_wall_s": 4.0}, daemon=True)
    runner.start()
    tracker = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=10, source_component=1)
    lat, lon, nan = 400010000, -860000000, math.nan
    with caplog.at_level(logging.WARNING):
        for k in range(20):
            tracker.mav.heartbeat_send(M.MAV_TYPE_GROUND_ROVER, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4)
            tracker.mav.system_time_send(int((START_UNIX + 10 + k * 0.1) * 1e6), 1000 + 100 * k)
            ts = 1000 + 100 * k
            tracker.mav.follow_target_send(ts, 0b11, lat, lon, 0.0, [nan, 1.0, 0.0], [0.0] * 3, [1.0, 0, 0, 0],
                                           [0.0] * 3, [nan, math.inf, 0.0], 0)  # NaN velocity, NaN/inf covariance
            tracker.mav.follow_target_send(ts, 0b11, 0, 0, 0.0, [1.0, 1.0, 0.0], [0.0] * 3, [1.0, 0, 0, 0],
                                           [0.0] * 3, [4.0, 4.0, 0.0], 0)  # no position yet
            time.sleep(0.05)
        runner.join(10)
    tracker.close()
    fixes = [decode(p) for p in got]  # was: ProtocolError in every peer, for every fix
    assert fixes and all(f.pos_ne_m[0] == pytest.approx(111.0, abs=2.0) for f in fixes)  # never null island
    assert all(math.isfinite(f.sigma_m) and f.vel_ne_m_s == (0.0, 0.0) for f in fixes)
    assert src.dropped >= 10 and "at no position" in caplog.text


# --------------------------------------------------------------------------- the simulated ArduPlane
def test_found_a_sysid_thismav_beyond_a_byte_does_not_crash_the_vehicle_at_its_next_boot(vehicle):
    g = gcs(vehicle)
    g.mav.param_set_send(1, 1, b"SYSID_THISMAV", 300, M.MAV_PARAM_TYPE_INT16)
    assert recv(g, "PARAM_VALUE", cond=lambda m: m.param_id == "SYSID_THISMAV").param_value == 300
    vehicle.paused.set()
    time.sleep(0.1)
    vehicle.ep.reboot(0.0)  # was: struct.error on its next send, out of the simulator's step
    vehicle.paused.clear()
    assert recv(g, "HEARTBEAT", cond=lambda m: m.get_srcSystem() == 44) is not None  # uint8_t: 300 is 44
    g.close()


def test_found_get_message_interval_of_a_message_id_beyond_16_bits_does_not_kill_the_vehicle(vehicle):
    g = gcs(vehicle)
    for mid in (70000, -5, 1e30, 12345):  # was: struct.error out of the vehicle's poll (the simulator died)
        assert command(g, M.MAV_CMD_GET_MESSAGE_INTERVAL, mid).result == M.MAV_RESULT_FAILED  # as ArduPilot
    assert vehicle.thread.is_alive() and recv(g, "ATTITUDE") is not None
    assert command(g, M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE).result == M.MAV_RESULT_ACCEPTED
    g.close()


def test_absurd_commands_and_requests_are_answered_and_the_vehicle_flies_on(vehicle):
    g = gcs(vehicle)
    r = M
    assert command(g, r.MAV_CMD_SET_MESSAGE_INTERVAL, 33, math.nan).result == r.MAV_RESULT_DENIED
    assert command(g, r.MAV_CMD_SET_MESSAGE_INTERVAL, 1e30, 1e5).result == r.MAV_RESULT_FAILED
    assert command(g, r.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 1e30).result == r.MAV_RESULT_ACCEPTED  # 60 s at most
    assert command(g, r.MAV_CMD_SET_MESSAGE_INTERVAL, 33, -7).result == r.MAV_RESULT_ACCEPTED  # 1 ms: the loop
    assert command(g, r.MAV_CMD_DO_CHANGE_SPEED, 0, 1e30, -1).result == r.MAV_RESULT_FAILED
    assert command(g, r.MAV_CMD_DO_CHANGE_SPEED, 0, math.nan, -1).result == r.MAV_RESULT_DENIED
    assert command(g, r.MAV_CMD_DO_CHANGE_SPEED, -1e30, 20, 50).result == r.MAV_RESULT_ACCEPTED  # throttle only
    g.mav.request_data_stream_send(1, 1, r.MAV_DATA_STREAM_ALL, 65535, 1)
    g.mav.request_data_stream_send(1, 1, r.MAV_DATA_STREAM_POSITION, 0, 1)
    g.mav.mission_count_send(1, 1, 65535, 0)
    assert recv(g, "MISSION_ACK").type == r.MAV_MISSION_NO_SPACE
    g.mav.mission_count_send(1, 1, 2, 0)
    assert recv(g, "MISSION_REQUEST_INT").seq == 0
    g.mav.mission_item_int_send(1, 1, 1, 6, 16, 0, 1, 0, 0, 0, 0, 400010000, -860000000, 100, 0)  # seq 1 first
    assert recv(g, "MISSION_ACK").type == r.MAV_MISSION_INVALID_SEQUENCE
    t0 = vehicle.t
    assert recv(g, "ATTITUDE") is not None and wait(lambda: vehicle.t > t0 + 0.5)
    assert vehicle.thread.is_alive() and all(math.isfinite(v) for v in vehicle.x)
    g.close()


# --------------------------------------------------------------------------- reboots
def test_found_a_second_reboot_before_the_time_base_is_back_is_a_reboot_too():
    from cloverleaf.kernel.timebase import TimeBase

    tb = TimeBase("gps")
    tb.system_time(int((START_UNIX + 100) * 1e6), 100_000)
    tb.take_events()
    tb.unix_s(5000, kind="ATTITUDE")  # reboot 1
    tb.system_time(0, 6000)
    tb.unix_s(200, kind="ATTITUDE")  # reboot 2, GPS time still gone
    events = tb.take_events()
    assert [e.restart for e in events if e.lost] == [True, True]  # was: the second one unseen


def test_found_a_reboot_storm_with_engage_ends_engaged_in_guided(vehicle):
    from cloverleaf.protocol.mavlink.modes import GUIDED

    bridge = make_bridge(vehicle)
    try:
        bridge.start()
        assert wait(lambda: bridge.health().engaged)
        for _ in range(3):  # every 2 s of the vehicle's time, each with GPS time gone for 8 s
            assert wait(lambda: bridge.mode == GUIDED)  # was: FBWA for good after the second
            t0 = vehicle.t
            vehicle.ep.reboot(8.0)
            assert wait(lambda t0=t0: vehicle.t > t0 + 2.0)
        assert wait(lambda: bridge.time_valid and vehicle.ap.mode == GUIDED and bridge.mode == GUIDED, 30.0)
        assert not bridge.health().released
    finally:
        bridge.close()


def test_found_a_ground_station_that_stops_the_streams_on_the_bridges_port_is_noticed(vehicle, caplog):
    bridge = make_bridge(vehicle)
    try:
        bridge.start()
        assert wait(lambda: bridge.health().engaged)
        g = gcs(vehicle)
        with caplog.at_level(logging.WARNING):
            g.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_ALL, 0, 0)  # every stream off (the port's)
            frozen = bridge.state().t_s
            # was: the state frozen for good, engaged, and not a word
            assert wait(lambda: "streams stopped? asking again" in caplog.text, 15.0)
            assert wait(lambda: bridge.state().t_s > frozen + 2.0 and bridge.health().engaged, 15.0)
        assert "telemetry streams back" in caplog.text
        g.close()
    finally:
        bridge.close()
