"""MAVLink 2 signing over real UDP sockets: key files, a simulated vehicle that enforces
signing as ArduPilot does (a ground station with the wrong key, unsigned, a replay,
SETUP_SIGNING), a signed bridge that flies and an unsigned one that is refused and says
why, and the target source's own system id."""

import logging
import os
import socket
import threading
import time

import pytest
from _vehicle import START_UNIX, Vehicle, make_bridge, wait
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from cloverleaf.protocol.mavlink.signing import (
    SigningKeyError,
    TimestampMark,
    is_signed,
    load_key,
    parse_key,
    ticks,
    write_new_key,
)
from cloverleaf.sim.ardupilot.signing import VehicleKey, VehicleSigning

M = mavutil.mavlink
GUIDED, LOITER = 15, 12



@pytest.fixture
def key_file(tmp_path):
    path = tmp_path / "signing.key"
    write_new_key(path)
    return path


@pytest.fixture
def signing_vehicle(scenario_dir, key_file):
    v = Vehicle(scenario_dir, signing_key=VehicleKey(load_key(key_file), str(key_file)))
    yield v
    v.close()


def gcs(port, key=None):
    """A ground station (system 255), signing with `key` if given."""
    c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    c.auto_mavlink_version(b"\xfd")  # MAVLink 2 from the first frame, as MAVProxy --mav20
    if key is not None:
        c.setup_signing(key, sign_outgoing=True)
    return c


def ask_mode(c, mode, sysid=1, times=5):
    acks = []
    for _ in range(times):
        c.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        c.mav.command_long_send(sysid, 1, M.MAV_CMD_DO_SET_MODE, 0, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode,
                                0, 0, 0, 0, 0)
        end = time.monotonic() + 0.4
        while time.monotonic() < end:
            m = c.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.1)
            if m is not None:
                acks.append(m)
    return acks


# -- the key file ---------------------------------------------------------------------

def test_a_key_file_is_64_hex_digits_or_a_passphrase_as_mavproxy_and_mission_planner_make_it(tmp_path):
    from MAVProxy.modules.mavproxy_signing import SigningModule

    key = bytes(range(1, 33))
    assert parse_key(key.hex() + "\n") == key
    # MAVProxy's `signing setup TEXT` and Mission Planner's ADD: SHA-256 of the text
    assert parse_key("passphrase:correct horse") == SigningModule.passphrase_to_key(None, "correct horse")
    for bad in ("abcd", key.hex() + "00", "x" * 64, "00" * 32, "passphrase:"):
        with pytest.raises(SigningKeyError):
            parse_key(bad)
    f = tmp_path / "k"
    write_new_key(f)
    assert os.stat(f).st_mode & 0o777 == 0o600 and len(load_key(f)) == 32
    os.chmod(f, 0o644)
    with pytest.raises(SigningKeyError, match=r"readable by others .*chmod 600"):
        load_key(f)
    with pytest.raises(SigningKeyError, match="No such file"):
        load_key(tmp_path / "missing")


def test_timestamps_never_go_back_across_restarts_even_with_the_clock_behind(tmp_path):
    mark = TimestampMark.beside(tmp_path / "k")
    now = ticks(time.time())
    mark.save(now + 5000)
    mark.save(now)  # a process behind the others never lowers the mark
    assert mark.start(unix_s=START_UNIX - 10 * 365 * 86400) == now + 5001  # a host clock years behind
    assert mark.start() >= now + 5001


def test_setup_signing_is_refused_when_armed_and_otherwise_replaces_or_removes_the_key():
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    signing = VehicleSigning("uav1", mav)
    said = []
    new = bytes(range(32))
    msg = mav.setup_signing_encode(1, 1, list(new), ticks(time.time()))
    signing.setup(msg, armed=True, say=said.append)
    assert not signing.active and said == ["ERROR: Won't setup signing when armed"]
    signing.setup(msg, armed=False, say=said.append)
    assert signing.key == new and mav.signing.sign_outgoing
    assert mav.signing.timestamp == msg.initial_timestamp + 60 * 100_000  # as ArduPilot's load_signing_key
    signing.setup(mav.setup_signing_encode(1, 1, [0] * 32, 0), armed=False, say=said.append)
    assert not signing.active and not mav.signing.sign_outgoing


# -- a simulated vehicle that enforces signing ----------------------------------------

def test_a_ground_station_with_the_wrong_key_or_none_is_ignored_and_the_right_key_obeyed(signing_vehicle,
                                                                                         key_file):
    ep = signing_vehicle.ep
    wrong = gcs(ep.port, os.urandom(32))
    assert ask_mode(wrong, LOITER) == [] and ep.autopilot.mode != LOITER
    assert ep.signing.counters.bad_signature >= 5 and ep.events.commands == []

    unsigned = gcs(ep.port)
    assert ask_mode(unsigned, LOITER) == [] and ep.autopilot.mode != LOITER
    assert ep.signing.counters.unsigned >= 10  # commands and heartbeats alike
    assert not any(k.startswith("255/") for k in ep.events.heartbeats)  # nobody seen: no signed heartbeat
    telemetry = unsigned.recv_match(type="ATTITUDE", blocking=True, timeout=5)  # telemetry still flows, signed
    assert telemetry is not None and is_signed(telemetry.get_msgbuf())

    right = gcs(ep.port, load_key(key_file))
    acks = ask_mode(right, LOITER, times=2)
    assert acks and acks[0].result == M.MAV_RESULT_ACCEPTED and ep.autopilot.mode == LOITER
    assert ep.events.modes[-1][1:] == ("LOITER", "255/190")


def test_a_replayed_command_is_ignored_and_an_unsigned_radio_status_is_taken(signing_vehicle, key_file):
    ep = signing_vehicle.ep
    c = gcs(ep.port, load_key(key_file))
    frame = c.mav.command_long_encode(1, 1, M.MAV_CMD_DO_SET_MODE, 0, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, LOITER,
                                      0, 0, 0, 0, 0).pack(c.mav)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for _ in range(3):
            sock.sendto(frame, ("127.0.0.1", ep.port))
            time.sleep(0.1)
        assert wait(lambda: ep.signing.counters.replayed == 2)
        assert len(ep.events.commands) == 1
        radio = mavlink2.MAVLink(None, srcSystem=51, srcComponent=68)  # a telemetry radio: never signs
        unsigned_before = ep.signing.counters.unsigned
        sock.sendto(radio.radio_status_encode(200, 190, 100, 10, 10, 0, 0).pack(radio), ("127.0.0.1", ep.port))
        time.sleep(0.3)
        assert ep.signing.counters.unsigned == unsigned_before
    finally:
        sock.close()


def test_setup_signing_in_flight_is_refused_as_arduplane_does(signing_vehicle, key_file):
    ep = signing_vehicle.ep
    c = gcs(ep.port, load_key(key_file))
    for _ in range(3):
        c.mav.setup_signing_send(1, 1, [7] * 32, ticks(time.time()))
        time.sleep(0.1)
    text = c.recv_match(type="STATUSTEXT", blocking=True, timeout=5)
    assert text is not None and text.text == "ERROR: Won't setup signing when armed"
    assert ep.signing.key == load_key(key_file) and ep.signing.counters.setup_refused >= 1


# -- the bridge -------------------------------------------------------------------------

def test_a_signed_bridge_engages_and_commands_a_signing_vehicle(signing_vehicle, key_file):
    bridge = make_bridge(signing_vehicle, signing_key=str(key_file))
    try:
        bridge.start()
        assert bridge.mode == GUIDED and signing_vehicle.ep.autopilot.mode == GUIDED
        assert wait(lambda: bridge.state() is not None)
        assert bridge.mav.signing_problem() == "" and "sign" not in bridge.status_note()
        assert signing_vehicle.ep.signing.counters.unsigned == 0
        assert signing_vehicle.ep.signing.counters.bad_signature == 0
        assert any(k.startswith("1/191/") for k in signing_vehicle.ep.events.heartbeats)
    finally:
        bridge.close()
    assert int((key_file.parent / "signing.key.timestamp").read_text()) >= ticks(time.time()) - 100_000


def test_an_unsigned_bridge_is_refused_by_a_signing_vehicle_and_says_why(signing_vehicle, caplog):
    caplog.set_level(logging.ERROR)
    bridge = make_bridge(signing_vehicle)
    try:
        bridge.start()  # heartbeats arrive (signed, parseable); the GUIDED request is ignored
        assert signing_vehicle.ep.autopilot.mode != GUIDED and signing_vehicle.ep.events.commands == []
        assert signing_vehicle.ep.signing.counters.unsigned > 0
        health = bridge.health()
        why = "signs its messages and this link has no signing key (--signing-key)"
        assert not health.engaged and why in health.note
        assert any(why in r.getMessage() for r in caplog.records)
        ep = signing_vehicle.ep  # signing removed on the bench (disarmed): the bridge counts again
        ep.signing.setup(ep.mav.setup_signing_encode(1, 1, [0] * 32, 0), armed=False, say=lambda _t: None)
        assert wait(lambda: bridge.mav.signing_problem() == "")
    finally:
        bridge.close()


def test_a_signing_bridge_says_when_its_autopilot_does_not_sign(scenario_dir, key_file):
    vehicle = Vehicle(scenario_dir)
    bridge = make_bridge(vehicle, signing_key=str(key_file), heartbeat_timeout_s=3.0)
    try:
        with pytest.raises(TimeoutError, match=r"does not sign: .* messages refused"):
            bridge.start()
    finally:
        bridge.close()
        vehicle.close()


# -- the target source --------------------------------------------------------------------

def test_the_target_source_announces_itself_with_its_own_system_id_and_signs(key_file):
    """Tracking a ground station (system 255, FOLLOW_TARGET): the source's heartbeat is its
    own system 200, signed, never the ground station's 255."""
    from cloverleaf.protocol.transport import MemoryBus, MemoryTransport
    from cloverleaf.target_source import SourceConfig, TargetSource

    port_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    port_sock.bind(("127.0.0.1", 0))
    port = port_sock.getsockname()[1]
    port_sock.close()
    src = TargetSource(SourceConfig(kind="mavlink", target="tgt1", mission="m", home_lat_deg=40.79,
                                    home_lon_deg=-77.86, mission_start_unix_s=START_UNIX,
                                    connection=f"udpin:127.0.0.1:{port}", sysid=255, component=190,
                                    message="FOLLOW_TARGET", own_sysid=200, signing_key=str(key_file)),
                       MemoryTransport(MemoryBus()))
    th = threading.Thread(target=src.run, kwargs={"max_wall_s": 3.0})
    th.start()
    time.sleep(0.3)
    station = gcs(port, load_key(key_file))
    seen = []
    end = time.monotonic() + 2.5
    while time.monotonic() < end:
        station.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        m = station.recv_match(type="HEARTBEAT", blocking=True, timeout=0.3)
        if m is not None:
            seen.append((m.get_srcSystem(), m.get_srcComponent(), is_signed(m.get_msgbuf())))
    th.join(5)
    assert seen and set(seen) == {(200, 191, True)}


def test_the_target_source_system_id_is_never_the_ground_stations_nor_a_vehicles():
    from cloverleaf.kernel.tables import ScenarioError
    from cloverleaf.process_entry import source_sysid
    from cloverleaf.process_settings import TargetSettings

    assert source_sysid(TargetSettings(sysid=255), 0, 2) == 200
    assert source_sysid(TargetSettings(sysid=10), 1, 2) == 201
    for own, tracked in ((255, 10), (10, 10), (2, 10), (0, 10)):
        with pytest.raises(ScenarioError, match="--own-sysid"):
            source_sysid(TargetSettings(sysid=tracked, own_sysid=own), 0, 2)


def test_a_bridge_and_a_vehicle_with_different_keys_say_so(scenario_dir, key_file, tmp_path):
    other = tmp_path / "other.key"
    write_new_key(other)
    vehicle = Vehicle(scenario_dir, signing_key=VehicleKey(load_key(other), str(other)))
    bridge = make_bridge(vehicle, signing_key=str(key_file), heartbeat_timeout_s=3.0)
    try:
        with pytest.raises(TimeoutError, match="signs with another key"):
            bridge.start()
        assert vehicle.ep.signing.counters.bad_signature > 0 and vehicle.ep.events.commands == []
    finally:
        bridge.close()
        vehicle.close()


def test_a_key_file_others_may_read_stops_the_agent_with_one_line(scenario_dir, tmp_path):
    import subprocess
    import sys

    key = tmp_path / "uav1.key"
    write_new_key(key)
    os.chmod(key, 0o640)
    proc = subprocess.run([sys.executable, "-m", "cloverleaf.cli", "agent", "--id", "uav1",
                           str(scenario_dir / "case4.toml"), "--mavlink", "udpout:127.0.0.1:9",
                           "--signing-key", str(key), "--mission-start", "1797000000"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    # one line says what is wrong; the rest (if any) is the usual INFO of loading the scenario
    said = [ln for ln in proc.stderr.strip().splitlines() if " INFO " not in ln]
    assert len(said) == 1 and "chmod 600" in said[0]
