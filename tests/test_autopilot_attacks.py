"""Issue 26 attacked with inputs nobody meant to send: odd key and timestamp files and flags,
limits no aircraft has, and well-formed but wrong MAVLink to the bridge (the target source,
the simulated ArduPlane and reboots: test_autopilot_attacks_sim.py). Each test names what
was sent and what must (still) hold; those marked "found" failed before their fix."""

import argparse
import logging
import math
import os
import socket
import stat
import threading
import time

import pytest
from _vehicle import START_UNIX, make_bridge, wait
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from cloverleaf.agents.config import BridgeConfig
from cloverleaf.agents.envelope import AutopilotLimits, stricter
from cloverleaf.agents.mavlink_bridge import MavlinkBridge
from cloverleaf.agents.mavlink_commands import KEEP_REJECTED, ConfirmedCommands
from cloverleaf.agents.mavlink_params import ParamLimits
from cloverleaf.kernel.models import Limits
from cloverleaf.kernel.scenario import ScenarioError
from cloverleaf.process_entry import connect_timeout
from cloverleaf.process_settings import reboot_at
from cloverleaf.protocol.mavlink.signing import (
    MAX_TIMESTAMP,
    SigningKeyError,
    TimestampMark,
    load_key,
    write_new_key,
)

M = mavutil.mavlink
SCENARIO = Limits(speed_min_m_s=11.176, speed_max_m_s=26.822, accel_max_m_s2=3.0, bank_max_rad=math.radians(30))



def in_thread(fn, timeout=3.0):
    """fn() on a thread: its result, or "hung" if it has not returned within timeout."""
    out = {}

    def run():
        try:
            out["v"] = fn()
        except Exception as exc:  # the test looks at it
            out["v"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(timeout)
    return "hung" if t.is_alive() else out.get("v")


# --------------------------------------------------------------------------- key and timestamp files
def test_found_a_timestamp_mark_that_is_a_fifo_neither_hangs_the_start_nor_raises(tmp_path):
    key = tmp_path / "signing.key"
    write_new_key(key)
    os.mkfifo(f"{key}.timestamp")
    mark = TimestampMark.beside(key)
    assert isinstance(in_thread(mark.start), int)  # was: blocked for ever opening the FIFO
    assert in_thread(lambda: mark.save(5)) is None  # was: io.UnsupportedOperation (the reader thread died)


def test_found_a_timestamp_mark_that_is_a_symlink_is_not_written_through(tmp_path):
    key = tmp_path / "signing.key"
    write_new_key(key)
    victim = tmp_path / "notes.txt"
    victim.write_text("precious\n")
    (tmp_path / "signing.key.timestamp").symlink_to(victim)
    TimestampMark.beside(key).save(12345)
    assert victim.read_text() == "precious\n"  # was: truncated and overwritten with the timestamp


@pytest.mark.parametrize("text", ["9" * 30, str(2**48), "-5", "garbage", "\xff\xfe"])
def test_found_a_corrupt_timestamp_mark_is_ignored_and_overwritten(tmp_path, text):
    key = tmp_path / "signing.key"
    write_new_key(key)
    (tmp_path / "signing.key.timestamp").write_text(text + "\n", encoding="latin-1")
    mark = TimestampMark.beside(key)
    start = mark.start()
    assert 0 < start < MAX_TIMESTAMP  # was: 10**30 + 1, and every signed send a struct.error
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)
    mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.timestamp = load_key(key), True, start
    mav.heartbeat_encode(18, 8, 0, 0, 4).pack(mav)  # packs: six bytes of timestamp
    mark.save(start)
    assert int((tmp_path / "signing.key.timestamp").read_text()) == start


def test_key_files_nobody_meant(tmp_path):
    good = tmp_path / "good.key"
    write_new_key(good)
    os.mkfifo(tmp_path / "fifo.key")
    (tmp_path / "dir.key").mkdir()
    (tmp_path / "huge.key").write_text("0" * 10**6)
    os.chmod(tmp_path / "huge.key", 0o600)
    for bad in ("fifo.key", "dir.key", "huge.key"):
        got = in_thread(lambda b=bad: load_key(tmp_path / b))
        assert isinstance(got, SigningKeyError), bad
    # a symlink is followed, and judged by what it points to
    (tmp_path / "link.key").symlink_to(good)
    assert load_key(tmp_path / "link.key") == load_key(good)
    os.chmod(good, 0o644)
    assert isinstance(in_thread(lambda: load_key(tmp_path / "link.key")), SigningKeyError)
    # upper-case hex is the same key; hex split by spaces is refused with one line
    upper = tmp_path / "upper.key"
    upper.write_text(bytes(range(1, 33)).hex().upper() + "\n")
    os.chmod(upper, stat.S_IRUSR | stat.S_IWUSR)
    assert load_key(upper) == bytes(range(1, 33))
    upper.write_text(" ".join(bytes(range(1, 33)).hex()[i:i + 2] for i in range(0, 64, 2)))
    with pytest.raises(SigningKeyError, match="64 hex digits"):
        load_key(upper)


# --------------------------------------------------------------------------- flags
@pytest.mark.parametrize("text", ["uav1@nan", "uav1@inf", "uav1@40:nan", "uav1@40:inf", "uav1@-1", "@40", "uav1@"])
def test_found_reboot_times_that_never_come_are_refused(text):
    with pytest.raises(argparse.ArgumentTypeError):  # was: nan accepted (never due, and sorted among the rest)
        reboot_at(text)


def test_found_a_reboot_after_the_missions_end_is_refused(scenario_dir, capsys):
    from cloverleaf.cli import main

    # was: accepted, and the reboot never happened
    assert main(["sim", str(scenario_dir / "case2.toml"), "--link", "mavlink", "--reboot", "uav1@99999"]) == 2
    assert "after the mission's end" in capsys.readouterr().err


def test_connect_timeout_values():
    assert connect_timeout(0.0, 5.0) == 0.0 and connect_timeout(None, math.inf) == math.inf
    for bad in (-1.0, math.nan):
        with pytest.raises(ScenarioError):
            connect_timeout(bad, 0.0)


# --------------------------------------------------------------------------- the autopilot's limits
@pytest.mark.parametrize("name,value", [("ROLL_LIMIT_DEG", 0.0), ("ROLL_LIMIT_DEG", -5.0), ("ROLL_LIMIT_DEG", 1e30),
                                        ("ROLL_LIMIT_DEG", math.nan), ("ROLL_LIMIT_DEG", 90.0),
                                        ("LIM_ROLL_CD", 12000.0), ("AIRSPEED_MAX", -1.0), ("AIRSPEED_MIN", math.inf)])
def test_limits_no_aircraft_has_are_counted_and_ignored(name, value):
    p = ParamLimits("uav1")
    p.on_value("ROLL_LIMIT_DEG", 25.0)
    assert not p.on_value(name, value)
    assert p.bad == 1 and p.clamp_roll(1.0) == pytest.approx(math.radians(25.0))


def test_limits_that_contradict_the_scenario_keep_the_scenario_and_say_so():
    # ROLL_LIMIT_DEG 89 does not loosen the scenario's 30°
    lim, said = stricter(SCENARIO, AutopilotLimits(bank_max_rad=math.radians(89), bank_name="ROLL_LIMIT_DEG"))
    assert lim == SCENARIO and said == ""
    # AIRSPEED_MIN > AIRSPEED_MAX, and AIRSPEED_MAX below the airframe's stall speed: no band to plan in
    for lo, hi in ((25.0, 15.0), (None, 8.0)):
        ap = AutopilotLimits(speed_min_m_s=lo, speed_max_m_s=hi, speed_min_name="AIRSPEED_MIN",
                             speed_max_name="AIRSPEED_MAX")
        lim, said = stricter(SCENARIO, ap)
        assert (lim.speed_min_m_s, lim.speed_max_m_s) == (SCENARIO.speed_min_m_s, SCENARIO.speed_max_m_s)
        assert "too narrow: the scenario's kept" in said
    p = ParamLimits("uav1")
    p.on_value("AIRSPEED_MIN", 25.0)
    p.on_value("AIRSPEED_MAX", 15.0)
    assert p.clamp_speed(20.0, SCENARIO.speed_min_m_s, SCENARIO.speed_max_m_s) == 20.0  # the scenario's band


# --------------------------------------------------------------------------- the bridge over UDP
def sink_bridge(**kw):
    """A bridge whose autopilot is a socket that only listens: what it sends is counted."""
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    cfg = BridgeConfig(connection=f"udpout:127.0.0.1:{sink.getsockname()[1]}", vehicle_id="uav1", home_lat_deg=40.0,
                       home_lon_deg=-86.0, alt_m=90.0, mission_start_unix_s=START_UNIX, **kw)
    return MavlinkBridge(cfg), sink


def system_time(unix_s, boot_ms):
    return mavlink2.MAVLink_system_time_message(int(unix_s * 1e6), int(boot_ms))


def test_found_a_gps_time_that_flips_between_two_values_does_not_storm_the_autopilot_with_stream_requests(caplog):
    bridge, sink = sink_bridge()
    try:
        now = time.monotonic()
        bridge._on_message(system_time(START_UNIX + 10, 5000), now)
        assert bridge.time_valid
        sent = bridge.commands.counts.sent
        with caplog.at_level(logging.WARNING):
            for k in range(20):  # a second apart, an hour apart: every SYSTEM_TIME re-pairs
                bridge._streams_asked_at = -1e9  # (as if each came a second after the last)
                bridge._on_message(system_time(START_UNIX + 11 + k + (3600 if k % 2 == 0 else 0), 6000 + 1000 * k),
                                   now)
        assert bridge.timebase.losses == 20 and "changed its clock pairing" in caplog.text
        assert bridge.commands.counts.sent == sent  # was: 7 stream requests per flip, 280 in all
        # a reboot still asks for them again (it forgets SET_MESSAGE_INTERVAL)
        bridge._on_message(system_time(0, 500), now)
        assert bridge.commands.counts.sent == sent + 7
        bridge._streams_asked_at = -1e9
        bridge._on_message(system_time(START_UNIX + 40, 1500), now)
        assert bridge.time_valid and bridge.commands.counts.sent == sent + 14
    finally:
        bridge.close()
        sink.close()


def test_found_nan_telemetry_does_not_make_a_nan_state():
    import numpy as np

    bridge, sink = sink_bridge()
    try:
        now, nan = time.monotonic(), math.nan
        bridge._on_message(system_time(START_UNIX + 10, 5000), now)
        bridge._on_message(mavlink2.MAVLink_global_position_int_message(5000, 400000000, -860000000, 0, 90000,
                                                                        2000, 0, 0, 0), now)
        for k, bad in enumerate((mavlink2.MAVLink_vfr_hud_message(nan, 20, 0, 50, 0, 0),
                                 mavlink2.MAVLink_wind_message(nan, 3.0, 0.0),
                                 mavlink2.MAVLink_attitude_message(5000, nan, 0, nan, 0, 0, 0),
                                 None)):
            bridge._on_message(mavlink2.MAVLink_vfr_hud_message(20.0, 20, 0, 50, 0, 0), now)
            if bad is not None:
                bridge._on_message(bad, now)
            bridge._on_message(mavlink2.MAVLink_attitude_message(5010 + k, 0.1, 0, 0.2, 0, 0, 0), now)
            st = bridge.state()
            assert st is not None and np.all(np.isfinite(st.x)) and np.all(np.isfinite(st.wind_ne_m_s)), bad
            assert math.isfinite(st.bank_rad)  # was: airspeed, wind or yaw NaN in the state the agent plans from
    finally:
        bridge.close()
        sink.close()


class _Mav:
    peer = (1, 1)

    def command_long(self, *_a):
        pass


def test_found_an_autopilot_that_refuses_every_speed_for_hours_is_remembered_in_bounded_memory():
    cc = ConfirmedCommands(_Mav(), "uav1", 1.5, 2.0)
    for _ in range(500):
        cc.command_long(M.MAV_CMD_DO_CHANGE_SPEED, 0, 20.0, -1)
        cc.on_ack(mavlink2.MAVLink_command_ack_message(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_RESULT_DENIED, 0, 0, 1, 191), 1)
    assert cc.counts.refused == 500 and len(cc.rejected) == KEEP_REJECTED  # was: a list of every one
    # and an ACK for what was never sent, or to another component, changes nothing
    cc.on_ack(mavlink2.MAVLink_command_ack_message(M.MAV_CMD_DO_SET_HOME, M.MAV_RESULT_ACCEPTED, 0, 0, 1, 191), 1)
    cc.on_ack(mavlink2.MAVLink_command_ack_message(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_RESULT_ACCEPTED, 0, 0, 1, 190), 1)
    assert cc.counts.acked == 0 and cc.counts.refused == 500


def test_param_values_and_acks_from_others_do_not_reach_the_bridge(vehicle):
    bridge = make_bridge(vehicle)
    try:
        bridge.start()
        assert wait(lambda: "ROLL_LIMIT_DEG" in bridge.params.values and bridge.health().engaged)
        before, counts = dict(bridge.params.values), bridge.commands.counts
        port = bridge.mav.conn.port.getsockname()[1]
        for src in ((255, 190), (1, 190), (2, 1)):  # a ground station; another component; another aircraft
            m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=src[0], source_component=src[1])
            m.mav.param_value_send(b"ROLL_LIMIT_DEG", 5.0, M.MAV_PARAM_TYPE_REAL32, 20, 0)
            m.mav.param_value_send(b"AIRSPEED_MAX", 12.0, M.MAV_PARAM_TYPE_REAL32, 20, 0)
            m.mav.command_ack_send(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_RESULT_DENIED, 0, 0, 1, 191)
            m.close()
        assert wait(lambda: bridge.mav.foreign >= 9)
        assert bridge.params.values == before and bridge.commands.counts.refused == counts.refused
        assert bridge.health().engaged
    finally:
        bridge.close()
