"""The simulated ArduPlane's mission protocol, fence bits, stream rates, STATUSTEXT chunks
and link events, over real UDP with pymavlink as the ground station (the rest:
test_sim_ardupilot_protocol.py)."""

import time

import numpy as np
import pytest
from _vehicle import ack, command, gcs, recv
from pymavlink import mavutil

from cloverleaf.protocol.mavlink import units as mu
from cloverleaf.protocol.mavlink.modes import MODES

M = mavutil.mavlink


# --------------------------------------------------------------------------- the mission protocol
def upload(m, points, scenario, mission_type=0):
    """Upload home and `points` (north, east, rel. alt) as NAV_WAYPOINTs; the MISSION_ACK."""
    items = [(0.0, 0.0, 0.0), *points]
    m.mav.mission_count_send(1, 1, len(items), mission_type)
    for _ in items:
        req = recv(m, "MISSION_REQUEST_INT")
        assert req is not None and req.mission_type == mission_type
        n, e, alt = items[req.seq]
        lat, lon = mu.ned_to_global_e7(n, e, scenario.home_lat_deg, scenario.home_lon_deg)
        m.mav.mission_item_int_send(1, 1, req.seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT,
                                    0, 1, 0, 0, 0, 0, lat, lon, alt, mission_type)
    return recv(m, "MISSION_ACK")


def download(m, mission_type=0):
    m.mav.mission_request_list_send(1, 1, mission_type)
    count = recv(m, "MISSION_COUNT").count
    out = []
    for seq in range(count):
        m.mav.mission_request_int_send(1, 1, seq, mission_type)
        out.append(recv(m, "MISSION_ITEM_INT", cond=lambda i, s=seq: i.seq == s))
    return out


def test_a_mission_uploads_downloads_with_home_first_and_flies_in_auto(vehicle):
    m, s = gcs(vehicle), vehicle.scenario
    here = (float(vehicle.x[0]), float(vehicle.x[1]))
    assert len(download(m)) == 1  # no mission: home alone
    a = upload(m, [(here[0] + 30, here[1] + 30, 95.0), (here[0] + 2000, here[1], 110.0)], s)
    assert a.type == M.MAV_MISSION_ACCEPTED
    items = download(m)
    assert [i.seq for i in items] == [0, 1, 2] and items[2].z == pytest.approx(110.0)
    assert items[2].frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT  # uploaded as ..._INT: AP_Mission keeps no spelling
    assert (items[0].x, items[0].y) == (round(s.home_lat_deg * 1e7), round(s.home_lon_deg * 1e7))  # home
    assert items[0].frame == M.MAV_FRAME_GLOBAL and items[0].z == pytest.approx(s.home_alt_m)
    m.set_mode("AUTO")
    assert ack(m, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_ACCEPTED
    assert recv(m, "MISSION_ITEM_REACHED", timeout=5).seq == 1  # within WP_RADIUS of the first
    assert recv(m, "MISSION_CURRENT", timeout=5, cond=lambda c: c.seq == 2) is not None
    assert vehicle.ap.guided_alt_m == pytest.approx(110.0) and vehicle.ap.mode == MODES["AUTO"]
    m.mav.mission_clear_all_send(1, 1)
    assert recv(m, "MISSION_ACK").type == M.MAV_MISSION_ERROR  # not while flying it (AP_Mission::clear)
    m.mav.mission_set_current_send(1, 1, 1)
    assert recv(m, "MISSION_CURRENT", cond=lambda c: c.seq == 1) is not None
    assert command(m, M.MAV_CMD_DO_SET_MISSION_CURRENT, 7).result == M.MAV_RESULT_DENIED
    m.set_mode("LOITER")
    ack(m, M.MAV_CMD_DO_SET_MODE)
    m.mav.mission_clear_all_send(1, 1)
    assert recv(m, "MISSION_ACK").type == M.MAV_MISSION_ACCEPTED and len(download(m)) == 1


def test_mission_upload_refusals(vehicle):
    m = gcs(vehicle)
    m.mav.mission_item_int_send(1, 1, 0, 6, 16, 0, 1, 0, 0, 0, 0, 0, 0, 100.0)
    assert recv(m, "MISSION_ACK").type == M.MAV_MISSION_ERROR  # not uploading
    m.mav.mission_count_send(1, 1, 3, 0)
    assert recv(m, "MISSION_REQUEST_INT").seq == 0
    m.mav.mission_item_int_send(1, 1, 2, 6, 16, 0, 1, 0, 0, 0, 0, 0, 0, 100.0)
    assert recv(m, "MISSION_ACK").type == M.MAV_MISSION_INVALID_SEQUENCE
    assert recv(m, "MISSION_REQUEST_INT", timeout=3).seq == 0  # asked again after 1 s
    m.mav.mission_request_int_send(1, 1, 0, 0)
    assert recv(m, "MISSION_ACK").type == M.MAV_MISSION_DENIED  # no download while one uploads
    assert recv(m, "MISSION_ACK", timeout=20).type == M.MAV_MISSION_OPERATION_CANCELLED  # 8 s without an item
    m.mav.mission_request_int_send(1, 1, 5, 0)
    assert recv(m, "MISSION_ACK").type == M.MAV_MISSION_INVALID_SEQUENCE


def test_empty_fence_and_rally_and_sys_status_fence_bits(vehicle):
    m = gcs(vehicle)
    for mission_type in (M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY):
        m.mav.mission_request_list_send(1, 1, mission_type)
        c = recv(m, "MISSION_COUNT", cond=lambda c, t=mission_type: c.mission_type == t)
        assert c.count == 0
    st = recv(m, "SYS_STATUS")
    bit = M.MAV_SYS_STATUS_GEOFENCE
    assert st.onboard_control_sensors_health & bit  # not breached: MAVProxy says no "fence breach"
    assert not st.onboard_control_sensors_present & bit and not st.onboard_control_sensors_enabled & bit
    m.mav.param_set_send(1, 1, b"FENCE_TYPE", 2.0, M.MAV_PARAM_TYPE_INT8)  # a circle fence...
    m.mav.param_set_send(1, 1, b"FENCE_ENABLE", 1.0, M.MAV_PARAM_TYPE_INT8)  # ...enabled
    st = recv(m, "SYS_STATUS", timeout=5, cond=lambda s: s.onboard_control_sensors_enabled & bit)
    assert st.onboard_control_sensors_present & bit and st.onboard_control_sensors_health & bit


# --------------------------------------------------------------------------- streams and time
def stamps(m, kind, n):
    got = []
    while len(got) < n:
        msg = recv(m, kind, timeout=5)
        assert msg is not None
        got.append(msg.time_boot_ms)
    return np.diff(got)


def test_request_data_stream_and_message_interval_set_the_rate_up_to_the_loop(vehicle):
    m = gcs(vehicle)
    m.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_EXTRA1, 2, 1)  # ATTITUDE at 2 Hz
    time.sleep(0.2)
    assert np.median(stamps(m, "ATTITUDE", 4)) == pytest.approx(500, abs=25)
    assert command(m, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 30_000).result == \
        M.MAV_RESULT_ACCEPTED
    time.sleep(0.2)
    assert np.mean(stamps(m, "ATTITUDE", 40)) == pytest.approx(30, abs=3)  # 33 Hz on a 50 Hz loop
    texts = []
    m.mav.command_long_send(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, M.MAVLINK_MSG_ID_ATTITUDE, 5000, 0, 0, 0, 0, 0)
    a = recv(m, ["COMMAND_ACK", "STATUSTEXT"])
    while a is not None and a.get_type() == "STATUSTEXT":
        texts.append(a.text)
        a = recv(m, ["COMMAND_ACK", "STATUSTEXT"])
    assert a.result == M.MAV_RESULT_ACCEPTED and any("loop rate" in t for t in texts)  # 200 Hz asked: said
    m.mav.command_long_send(1, 1, M.MAV_CMD_GET_MESSAGE_INTERVAL, 0, M.MAVLINK_MSG_ID_ATTITUDE, 0, 0, 0, 0, 0, 0)
    assert recv(m, "MESSAGE_INTERVAL").interval_us == 20_000  # what it streams at: the loop's 50 Hz
    m.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_EXTRA3, 0, 0)  # stop WIND and SYSTEM_TIME
    time.sleep(0.3)
    assert vehicle.ep.intervals_s[M.MAVLINK_MSG_ID_WIND] == 0.0 == vehicle.ep.intervals_s[M.MAVLINK_MSG_ID_SYSTEM_TIME]


def test_a_long_statustext_goes_in_chunks_and_reassembles(vehicle):
    m = gcs(vehicle)
    text = "word " * 25
    vehicle.ep._statustext(text.strip(), None)
    chunks = [recv(m, "STATUSTEXT") for _ in range(3)]
    assert len({c.id for c in chunks}) == 1 and chunks[0].id > 0 and [c.chunk_seq for c in chunks] == [0, 1, 2]
    assert "".join(c.text for c in chunks) == text.strip()


def test_a_silent_peer_and_its_return_go_into_the_event_record(vehicle, monkeypatch):
    from cloverleaf.sim.ardupilot import endpoint

    monkeypatch.setattr(endpoint, "PEER_TIMEOUT_S", 0.5)
    m = gcs(vehicle)
    deadline = time.monotonic() + 5
    while not any(what == "lost" for _, what, _ in vehicle.ep.events.links) and time.monotonic() < deadline:
        time.sleep(0.1)
    m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    time.sleep(0.3)
    assert [what for _, what, _ in vehicle.ep.events.links][:3] == ["new", "lost", "back"]



def test_auto_flies_waypoints_a_timed_loiter_and_a_speed_change_then_rtl():
    """The mission logic alone (no sockets): a waypoint, DO_CHANGE_SPEED, a 20 s loiter,
    then the end of the mission: RTL."""
    from cloverleaf.kernel.models import Limits, rk4_step
    from cloverleaf.sim.ardupilot.autopilot import Autopilot
    from cloverleaf.sim.ardupilot.waypoints import DO_CHANGE_SPEED, LOITER_TIME, WAYPOINT, Item

    def item(seq, cmd, ne=(0.0, 0.0), params=(0.0, 0.0, 0.0, 0.0)):
        return Item(seq, 3, cmd, params, 1, 1, 100.0, 1, ne, 100.0)

    x = np.array([0.0, 0.0, 20.0, 0.0])
    ap = Autopilot(Limits(), x, 100.0)
    ap.mission.replace([item(0, WAYPOINT), item(1, WAYPOINT, (600.0, 0.0)),
                        item(2, DO_CHANGE_SPEED, params=(0.0, 15.0, -1.0, 0.0)),
                        item(3, LOITER_TIME, (600.0, 600.0), (20.0, 0.0, 0.0, 0.0))])
    ap.set_mode(MODES["AUTO"], x)
    t, dt, log = 0.0, 0.1, []
    while ap.mode == MODES["AUTO"] and t < 300:
        u = ap.step(x, t, dt, np.zeros(2))
        x = rk4_step(x, lambda _t, u=u: u, t, dt, np.zeros(2))
        t += dt
        log += [n for n in ap.notes if n[0] != "text"]
        ap.notes.clear()
    assert ("reached", 1) in log and ("reached", 3) in log and log[-1] == ("mode", MODES["RTL"])
    assert ap.target_speed_m_s == 15.0 and ap.guided_ne_m == (0.0, 0.0) and ap.guided_alt_m == 100.0
    reached = next(i for i, n in enumerate(log) if n == ("reached", 1))
    assert ("current", 3) in log[reached:]  # the DO item passed, the loiter next
