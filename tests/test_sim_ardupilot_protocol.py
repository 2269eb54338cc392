"""The simulated ArduPlane answered as ArduPlane answers, over real UDP with pymavlink as
the ground station: reboots, parameters, modes, the mission protocol, streams, time sync
(what MAVProxy and MAVSDK make of it: test_mavproxy.py, test_mavsdk.py)."""

import time

import pytest
from _vehicle import START_UNIX, Vehicle
from pymavlink import mavutil

from cloverleaf.cli import build_parser
from cloverleaf.kernel.settings import from_dict, to_dict
from cloverleaf.process_settings import SimSettings

M = mavutil.mavlink


def gcs(vehicle, sysid=250):
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{vehicle.ep.port}", source_system=sysid)
    m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    assert m.recv_match(type="HEARTBEAT", blocking=True, timeout=5) is not None
    return m


def recv(m, kind, timeout=3.0, cond=lambda msg: True):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = m.recv_match(type=kind, blocking=True, timeout=0.5)
        if msg is not None and cond(msg):
            return msg
    return None


@pytest.fixture
def booted(scenario_dir):
    v = Vehicle(scenario_dir, boot_s=100.0)
    yield v
    v.close()


def test_a_reboot_restarts_the_boot_clock_loses_gps_time_and_forgets_stream_rates(booted):
    m = gcs(booted)
    before = recv(m, "SYSTEM_TIME")
    assert before.time_boot_ms > 100_000 and before.time_unix_usec > START_UNIX * 1e6
    m.mav.command_long_send(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, M.MAVLINK_MSG_ID_WIND, 2_000_000, 0, 0, 0, 0, 0)
    assert recv(m, "COMMAND_ACK").result == M.MAV_RESULT_ACCEPTED
    m.mav.param_set_send(1, 1, b"ROLL_LIMIT_DEG", 33.0, M.MAV_PARAM_TYPE_REAL32)
    assert recv(m, "PARAM_VALUE", cond=lambda p: p.param_id == "ROLL_LIMIT_DEG").param_value == pytest.approx(33.0)
    booted.paused.set()
    time.sleep(0.05)
    booted.ep.reboot(gps_gone_s=2.0)
    t0 = booted.t
    booted.paused.clear()
    after = recv(m, "SYSTEM_TIME")
    assert after.time_boot_ms < 2_000 and after.time_unix_usec == 0  # back from ~0, no GPS time yet
    back = recv(m, "SYSTEM_TIME", timeout=10, cond=lambda s: s.time_unix_usec > 0)
    assert back is not None and back.time_boot_ms >= 1_900
    assert back.time_unix_usec / 1e6 - START_UNIX == pytest.approx(t0 + back.time_boot_ms / 1000, abs=0.1)
    assert booted.ep.intervals_s[M.MAVLINK_MSG_ID_WIND] == 1.0  # the default again
    assert booted.ep.params["ROLL_LIMIT_DEG"] == 33.0  # parameters are kept
    assert booted.ep.events.reboots == [(pytest.approx(t0, abs=0.05), 2.0)]
    assert booted.ep.events.modes[-1][2] == "reboot"
    hb = recv(m, "HEARTBEAT")
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED  # ArduPlane re-arms after a watchdog reset


def test_the_reboot_flag_is_a_typed_sim_setting_and_a_launch_option():
    args = build_parser().parse_args(["sim", "s.toml", "--reboot", "uav1@40:8", "--reboot", "uav2@55"])
    from cloverleaf.flags import settings_from_args

    sim = settings_from_args(SimSettings, args)
    assert sim.reboot == (("uav1", 40.0, 8.0), ("uav2", 55.0, 8.0))
    assert from_dict(SimSettings, to_dict(sim)) == sim
    launch = build_parser().parse_args(["launch", "s.toml", "--link", "mavlink", "--reboot", "uav1@40:3"])
    assert launch.reboot == [("uav1", 40.0, 3.0)]
    with pytest.raises(SystemExit):
        build_parser().parse_args(["sim", "s.toml", "--reboot", "uav1"])
