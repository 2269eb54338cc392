"""The simulated ArduPlane answered as ArduPlane answers, over real UDP with pymavlink as
the ground station: reboots, parameters, modes and commands, time sync (the mission
protocol and streams: test_sim_ardupilot_mission.py; what MAVProxy and MAVSDK make of it:
test_mavproxy.py, test_mavsdk.py)."""

import math
import time

import numpy as np
import pytest
from _vehicle import START_UNIX, Vehicle, ack, command, gcs, recv
from pymavlink import mavutil

from cloverleaf.cli import build_parser
from cloverleaf.kernel.settings import from_dict, to_dict
from cloverleaf.process_settings import SimSettings
from cloverleaf.protocol.mavlink import units as mu
from cloverleaf.protocol.mavlink.modes import MODES

M = mavutil.mavlink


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


# --------------------------------------------------------------------------- parameters
def test_parameters_are_typed_as_arduplane_types_them(vehicle):
    m = gcs(vehicle)
    m.mav.param_request_list_send(1, 1)
    got = {}
    deadline = time.monotonic() + 5
    while len(got) < len(vehicle.ep.params) and time.monotonic() < deadline:
        p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if p is not None:
            got[p.param_id] = p
    assert len(got) == len(vehicle.ep.params) == got["THR_MAX"].param_count
    assert got["SYSID_THISMAV"].param_type == M.MAV_PARAM_TYPE_INT16 and got["SYSID_THISMAV"].param_value == 1.0
    assert got["THR_MAX"].param_type == M.MAV_PARAM_TYPE_INT8 and got["THR_MAX"].param_value == 100.0
    assert got["AIRSPEED_MAX"].param_type == M.MAV_PARAM_TYPE_INT16
    assert got["ROLL_LIMIT_DEG"].param_type == M.MAV_PARAM_TYPE_REAL32
    assert got["ROLL_LIMIT_DEG"].param_value == pytest.approx(30.0)
    assert {"AIRSPEED_CRUISE", "WP_LOITER_RAD", "RTL_ALTITUDE", "FENCE_ENABLE"} <= set(got)
    assert sorted(p.param_index for p in got.values()) == list(range(len(got)))


def test_a_parameter_set_is_stored_as_arduplane_stores_it_and_told_to_every_link(vehicle):
    m, other = gcs(vehicle), gcs(vehicle, sysid=251)
    m.mav.param_set_send(1, 1, b"AIRSPEED_MIN", 12.7, M.MAV_PARAM_TYPE_REAL32)  # an INT16: truncated
    for link in (m, other):
        p = recv(link, "PARAM_VALUE", cond=lambda p: p.param_id == "AIRSPEED_MIN")
        assert p is not None and p.param_value == 12.0 and p.param_type == M.MAV_PARAM_TYPE_INT16
    m.mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32)
    m.mav.param_set_send(1, 1, b"THR_MAX", float("nan"), M.MAV_PARAM_TYPE_INT8)
    assert recv(m, "PARAM_VALUE", timeout=1.0, cond=lambda p: p.param_id in ("NO_SUCH_PARAM", "THR_MAX")) is None
    m.mav.param_request_read_send(1, 1, b"SYSID_THISMAV", -1)
    p = recv(m, "PARAM_VALUE", cond=lambda p: p.param_id == "SYSID_THISMAV")
    assert p.param_value == 1.0 and p.param_index == vehicle.ep.params.index("SYSID_THISMAV")


def test_roll_and_airspeed_limits_set_in_flight_take_effect_and_are_counted(vehicle):
    m = gcs(vehicle)
    for name, value in (("ROLL_LIMIT_DEG", 20.0), ("AIRSPEED_MAX", 22.0)):
        m.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
        assert recv(m, "PARAM_VALUE", cond=lambda p, n=name: p.param_id == n).param_value == value
    assert command(m, M.MAV_CMD_DO_SET_MODE, 1, 15).result == M.MAV_RESULT_ACCEPTED
    m.mav.set_attitude_target_send(0, 1, 1, 0xC6, mu.roll_to_quaternion(math.radians(28)), 0, 0, 0, 0)
    deadline = time.monotonic() + 3
    while vehicle.ap.bank_clips == 0 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert vehicle.ap.bank_clips == 1 and vehicle.ap.forced_roll_rad == pytest.approx(math.radians(20))
    assert command(m, M.MAV_CMD_DO_CHANGE_SPEED, 0, 24.0, -1).result == M.MAV_RESULT_FAILED
    assert vehicle.ap.speed_refused == 1
    assert command(m, M.MAV_CMD_DO_CHANGE_SPEED, 0, 21.5, -1).result == M.MAV_RESULT_ACCEPTED
    assert vehicle.ap.target_speed_m_s == 21.5
    time.sleep(0.5)
    assert abs(vehicle.ap.bank_rad) <= math.radians(20) + 1e-9


# --------------------------------------------------------------------------- modes and commands
def test_rtl_circles_home_at_the_rtl_altitude_and_circle_banks_a_third_of_the_limit(vehicle):
    m = gcs(vehicle)
    assert command(m, M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == M.MAV_RESULT_ACCEPTED
    assert vehicle.ap.mode == MODES["RTL"] and vehicle.ap.guided_ne_m == (0.0, 0.0)
    assert vehicle.ap.guided_alt_m == 100.0  # RTL_ALTITUDE above home
    assert recv(m, "HEARTBEAT", cond=lambda h: h.custom_mode == MODES["RTL"]) is not None
    m.set_mode("CIRCLE")
    assert ack(m, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_ACCEPTED
    assert vehicle.ap.roll_command(vehicle.x, vehicle.t, np.zeros(2)) == pytest.approx(math.radians(10))
    for mode in ("MANUAL", "CRUISE", "FBWB", "STABILIZE", "GUIDED"):
        m.set_mode(mode)
        assert ack(m, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_ACCEPTED and vehicle.ap.mode == MODES[mode]


def test_set_mode_message_is_acked_as_arduplane_acks_it(vehicle):
    m = gcs(vehicle)
    m.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODES["LOITER"])
    assert ack(m, M.MAVLINK_MSG_ID_SET_MODE).result == M.MAV_RESULT_ACCEPTED  # command 11, not 176
    assert vehicle.ap.mode == MODES["LOITER"]


def test_auto_with_no_mission_goes_to_rtl(vehicle):
    m = gcs(vehicle)
    m.set_mode("AUTO")
    assert ack(m, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_ACCEPTED
    text = recv(m, "STATUSTEXT", cond=lambda s: "Mission complete" in s.text)
    assert text.text == "Mission complete, changing mode to RTL"
    assert vehicle.ap.mode == MODES["RTL"]
    assert [who for _, mode, who in vehicle.ep.events.modes[-2:]] == ["250/0", "autopilot"]


def test_home_position_and_unsupported_commands_without_a_text(vehicle):
    m = gcs(vehicle)
    assert command(m, M.MAV_CMD_GET_HOME_POSITION).result == M.MAV_RESULT_ACCEPTED
    home = recv(m, "HOME_POSITION")
    s = vehicle.scenario
    assert (home.latitude, home.longitude) == (round(s.home_lat_deg * 1e7), round(s.home_lon_deg * 1e7))
    m.mav.command_long_send(1, 1, M.MAV_CMD_DO_PARACHUTE, 0, 2, 0, 0, 0, 0, 0, 0)
    assert ack(m, M.MAV_CMD_DO_PARACHUTE).result == M.MAV_RESULT_UNSUPPORTED
    assert recv(m, "STATUSTEXT", timeout=1.0) is None  # ArduPilot says nothing more


def test_disarm_in_flight_only_forced_then_it_glides(vehicle):
    m = gcs(vehicle)
    assert command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == M.MAV_RESULT_FAILED
    assert vehicle.ap.armed
    alt = vehicle.ap.alt_m
    assert command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196).result == M.MAV_RESULT_ACCEPTED
    hb = recv(m, "HEARTBEAT", cond=lambda h: not h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    assert hb is not None
    time.sleep(0.5)
    assert vehicle.ap.alt_m < alt  # no motor
    assert command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED and vehicle.ap.armed


def test_timesync_answers_in_boot_time(booted):
    m = gcs(booted)
    m.mav.timesync_send(0, 123456789)
    ts = recv(m, "TIMESYNC", cond=lambda t: t.ts1 == 123456789)
    assert ts.tc1 / 1e9 == pytest.approx(100.0 + booted.t, abs=0.5)  # the boot clock, booted 100 s before


@pytest.mark.slow
def test_the_simulator_reboots_a_vehicle_when_told(scenario_dir):
    """`cloverleaf sim --reboot uav1@4:3`: on the wire, the boot clock steps back and GPS
    time is gone for 3 s."""
    import socket
    import subprocess
    import sys

    from cloverleaf.launch import free_port

    port = free_port(socket.SOCK_DGRAM)
    sim = subprocess.Popen([sys.executable, "-m", "cloverleaf.cli", "--log-level", "warning", "sim",
                            str(scenario_dir / "case2.toml"), "--mavlink-ports", str(port), "--no-agents",
                            "--clock", "realtime", "--speed", "4", "--boot-s", "50", "--reboot", "uav1@4:3",
                            "--listen", f"tcp/127.0.0.1:{free_port()}"], stdout=subprocess.PIPE, text=True)
    try:
        while "ready" not in (sim.stdout.readline() or "ready"):
            pass
        m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=250)
        m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        first = recv(m, "SYSTEM_TIME", timeout=10)
        assert first.time_boot_ms > 50_000 and first.time_unix_usec > 0
        after = recv(m, "SYSTEM_TIME", timeout=20, cond=lambda s: s.time_boot_ms < 50_000)
        assert after is not None and after.time_unix_usec == 0  # rebooted: no GPS time yet
        back = recv(m, "SYSTEM_TIME", timeout=20, cond=lambda s: s.time_unix_usec > 0)
        assert back is not None and 2_900 <= back.time_boot_ms < 50_000
        hb = recv(m, "HEARTBEAT")
        assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == MODES["FBWA"]
    finally:
        sim.terminate()
        sim.wait(timeout=10)


def test_launch_passes_its_reboots_to_the_simulator(scenario_dir):
    from cloverleaf.mission_plan import LaunchConfig, plan_mission
    from cloverleaf.process_entry import scenario_of

    cfg = LaunchConfig(scenario=str(scenario_dir / "case4.toml"), link="mavlink", reboots=(("uav2", 30.0, 8.0),))
    import shutil

    plan = plan_mission(cfg, scenario_of(cfg.scenario, None), "case4-r")
    shutil.rmtree(plan.workdir, ignore_errors=True)
    assert isinstance(plan.sim.settings, SimSettings) and plan.sim.settings.reboot == (("uav2", 30.0, 8.0),)
