"""`launch --link mavlink --signing`: the whole mission signed, with a ground station
holding the wrong key trying to take uav1 meanwhile (real processes, real UDP)."""

import json
import os
import select
import socket
import subprocess
import sys
import threading
import time

import pytest
from _procs import Marked
from pymavlink import mavutil

from cloverleaf.protocol.mavlink.signing import parse_key

pytestmark = pytest.mark.slow

CLI = [sys.executable, "-m", "cloverleaf.cli"]
MARK = Marked("CLOVERLEAF_SIGNING_LAUNCH_RUN")
M = mavutil.mavlink


def wrong_key_station(log_dir, stop, sent):
    """System 255 with a key of its own: asks uav1 for FBWA ten times a second."""
    path = log_dir / "endpoints.txt"
    while not path.exists() and not stop.is_set():
        time.sleep(0.1)
    if stop.is_set():
        return
    lines = path.read_text().splitlines()
    conn, sysid = next((ln.split()[2], int(ln.split()[4])) for ln in lines if ln.startswith("mavlink uav1 "))
    gcs = mavutil.mavlink_connection(conn, source_system=255, source_component=190)
    gcs.auto_mavlink_version(b"\xfd")
    gcs.setup_signing(os.urandom(32), sign_outgoing=True)
    while not stop.is_set() and sent[0] < 2000:
        gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        gcs.mav.command_long_send(sysid, 1, M.MAV_CMD_DO_SET_MODE, 0, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5,
                                  0, 0, 0, 0, 0)
        sent[0] += 1
        time.sleep(0.1)
    gcs.close()


def test_a_signed_mavlink_launch_flies_and_a_wrong_key_changes_nothing(scenario_dir, tmp_path):
    logs, js = tmp_path / "logs", tmp_path / "out.json"
    stop, sent = threading.Event(), [0]
    station = threading.Thread(target=wrong_key_station, args=(logs, stop, sent), daemon=True)
    station.start()
    try:
        proc = subprocess.run([*CLI, "launch", str(scenario_dir / "case4.toml"), "--link", "mavlink", "--signing",
                               "--quiet", "--log-dir", str(logs), "--json", str(js)],
                              capture_output=True, text=True, timeout=400)
    finally:
        stop.set()
        station.join(5)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert MARK.wait_gone(10) == []
    out = json.loads(js.read_text())
    assert out["coverage"] >= 0.93
    mav = out["mesh"]["mavlink"]
    # every bridge signed everything: nothing unsigned or badly signed reached a vehicle from them
    assert all(v["attitude_targets"] > 500 and v["unsigned"] == 0 for v in mav.values())
    assert mav["uav2"]["bad_signature"] == 0
    assert sent[0] >= 5 and mav["uav1"]["bad_signature"] >= 10  # its heartbeats and commands, all ignored
    assert [(m, who) for _t, m, who in out["mesh"]["vehicle_modes"]["uav1"]["modes"]] == [("GUIDED", "1/191")]
    assert "uav1 signing: ignored 0 unsigned" in proc.stdout + proc.stderr and "uav2 signing" not in proc.stdout
    assert "no signing key" not in proc.stderr and "does not sign" not in proc.stderr  # no bridge had trouble


def mavproxy_mode(exe, port, passphrase, cwd, wait_s):
    """MAVProxy keyed with `passphrase` (`signing key`) asks for LOITER; its output."""
    proc = subprocess.Popen([exe, f"--master=udpout:127.0.0.1:{port}", "--non-interactive",
                             "--default-modules=mode,signing", f"--cmd=signing key {passphrase}; mode loiter"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=cwd,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    seen = ""
    deadline = time.monotonic() + wait_s
    try:
        while time.monotonic() < deadline and "DO_SET_MODE: ACCEPTED" not in seen:
            ready = select.select([proc.stdout], [], [], 0.5)[0]
            line = proc.stdout.readline() if ready else ""
            if ready and not line:
                break
            seen += line
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    return seen


def test_mavproxy_with_the_passphrase_commands_a_signing_vehicle_and_with_another_does_not(scenario_dir, tmp_path):
    """A key file `passphrase:TEXT` is the key MAVProxy's `signing key TEXT` signs with."""
    import shutil

    exe = shutil.which("mavproxy.py") or os.path.join(os.path.dirname(sys.executable), "mavproxy.py")
    if not os.path.exists(exe):
        pytest.skip("MAVProxy is not installed")
    from cloverleaf.launch import free_port

    key = tmp_path / "fleet.key"
    key.write_text("passphrase:correct-horse\n")
    key.chmod(0o600)
    port = free_port(socket.SOCK_DGRAM)
    sim = subprocess.Popen([*CLI, "sim", str(scenario_dir / "case2.toml"), "--mavlink-ports", str(port),
                            "--no-agents", "--clock", "realtime", "--signing-key", str(key),
                            "--listen", f"tcp/127.0.0.1:{free_port()}"], stdout=subprocess.PIPE, text=True)
    try:
        while "ready" not in sim.stdout.readline():
            pass
        wrong = mavproxy_mode(exe, port, "battery-staple", tmp_path, 12)
        assert "DO_SET_MODE: ACCEPTED" not in wrong
        watch = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=251)
        watch.auto_mavlink_version(b"\xfd")
        watch.setup_signing(parse_key(key.read_text()), sign_outgoing=True)
        watch.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = watch.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
        assert hb is not None and hb.custom_mode != 12  # still not LOITER
        watch.close()
        right = mavproxy_mode(exe, port, "correct-horse", tmp_path, 30)
        assert "DO_SET_MODE: ACCEPTED" in right, right[-2000:]
    finally:
        sim.terminate()
        sim.wait(timeout=10)
