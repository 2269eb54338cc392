"""A real ground station (MAVProxy, a separate process) flies a simulated vehicle."""

import math
import os
import shutil
import socket
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil

from cloverleaf.kernel.geodesy import ned_to_geodetic
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.launch import free_port
from cloverleaf.protocol.mavlink import units as mu
from cloverleaf.sim.ardupilot.autopilot import MODES

M = mavutil.mavlink


def test_mavproxy_switches_to_guided_and_flies_to_a_point(scenario_dir, tmp_path):
    exe = shutil.which("mavproxy.py") or (os.path.join(os.path.dirname(sys.executable), "mavproxy.py"))
    if not os.path.exists(exe):
        pytest.skip("MAVProxy is not installed (pip install MAVProxy); pymavlink-as-ground-station tests cover this")
    port = free_port(socket.SOCK_DGRAM)
    sim = subprocess.Popen([sys.executable, "-m", "cloverleaf.cli", "sim", str(scenario_dir / "case2.toml"),
                            "--mavlink-ports", str(port), "--no-agents", "--clock", "realtime",
                            "--listen", f"tcp/127.0.0.1:{free_port()}"], stdout=subprocess.PIPE, text=True)
    try:
        while "ready" not in sim.stdout.readline():
            pass
        s = load_scenario(scenario_dir / "case2.toml")
        lat, lon = ned_to_geodetic(500.0, 400.0, s.home_lat_deg, s.home_lon_deg)  # ~1.4 km from the start
        proc = subprocess.Popen([exe, f"--master=udpout:127.0.0.1:{port}", "--non-interactive",
                                 "--default-modules=mode", f"--cmd=mode guided; guided {lat:.7f} {lon:.7f} 100"],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path,
                                env={**os.environ, "PYTHONUNBUFFERED": "1"})
        seen = ""
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not ("DO_REPOSITION: ACCEPTED" in seen and "GUIDED" in seen):
            line = proc.stdout.readline()
            if not line:
                break
            seen += line
        proc.terminate()
        proc.wait(timeout=10)
        assert "DO_SET_MODE: ACCEPTED" in seen and "DO_REPOSITION: ACCEPTED" in seen, seen
        # watch it fly there (pymavlink as a second ground station)
        m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=251)
        m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
        assert hb.custom_mode == MODES["GUIDED"]
        first = m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=5)
        d0 = math.hypot(*mu.global_e7_to_ned(first.lat, first.lon, lat, lon))
        time.sleep(8)
        last = None
        for _ in range(50):
            last = m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1) or last
        d1 = math.hypot(*mu.global_e7_to_ned(last.lat, last.lon, lat, lon))
        assert d1 < d0 - 50, (d0, d1)
        assert abs(last.relative_alt / 1000 - 91.44) > 0.5  # climbing towards the commanded 100 m
    finally:
        sim.terminate()
        sim.wait(timeout=10)


@pytest.mark.slow
def test_mavproxy_lists_parameters_downloads_home_and_a_mission_and_switches_rtl_and_back(scenario_dir, tmp_path):
    """A ground station's session against the simulated ArduPlane, typed at MAVProxy's
    prompt: nothing it asks is "not supported", and no fence message."""
    import threading

    exe = shutil.which("mavproxy.py") or (os.path.join(os.path.dirname(sys.executable), "mavproxy.py"))
    if not os.path.exists(exe):
        pytest.skip("MAVProxy is not installed (pip install MAVProxy)")
    s = load_scenario(scenario_dir / "case2.toml")
    rows = [f"0\t1\t0\t16\t0\t0\t0\t0\t{s.home_lat_deg:.7f}\t{s.home_lon_deg:.7f}\t{s.home_alt_m:.2f}\t1"]
    for i, (n, e) in enumerate([(300.0, 0.0), (300.0, 300.0), (0.0, 300.0)], start=1):
        lat, lon = ned_to_geodetic(n, e, s.home_lat_deg, s.home_lon_deg)
        rows.append(f"{i}\t0\t3\t{17 if i == 3 else 16}\t0\t0\t0\t0\t{lat:.7f}\t{lon:.7f}\t100.0\t1")
    (tmp_path / "mission.txt").write_text("QGC WPL 110\n" + "\n".join(rows) + "\n")
    port = free_port(socket.SOCK_DGRAM)
    sim = subprocess.Popen([sys.executable, "-m", "cloverleaf.cli", "sim", str(scenario_dir / "case2.toml"),
                            "--mavlink-ports", str(port), "--no-agents", "--clock", "realtime",
                            "--listen", f"tcp/127.0.0.1:{free_port()}"], stdout=subprocess.PIPE, text=True)
    proc = None
    try:
        while "ready" not in sim.stdout.readline():
            pass
        proc = subprocess.Popen([exe, f"--master=udpout:127.0.0.1:{port}",
                                 "--default-modules=mode,param,wp,fence,rally,arm,cmdlong,misc"],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                cwd=tmp_path, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        lines: list[str] = []
        threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True).start()

        def wait_for(text: str, timeout: float = 30.0) -> None:
            deadline = time.monotonic() + timeout
            while not any(text in line for line in lines) and time.monotonic() < deadline:
                time.sleep(0.1)
            assert any(text in line for line in lines), f"no {text!r} in:\n{''.join(lines)}"

        def say(command: str, expect: str) -> None:
            proc.stdin.write(command + "\n")
            proc.stdin.flush()
            wait_for(expect)

        wait_for("online system 1")
        say("param fetch", "Received 20 parameters")
        say("param show SYSID_THISMAV", "SYSID_THISMAV    1")
        say("wp load mission.txt", "Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
        say("wp list", "Saved 4 waypoints")
        listed = [line for line in lines if line.startswith("16 0 ")]
        assert listed and f"{s.home_lat_deg:.7f}" in listed[-1] and f"{s.home_alt_m:.6f}" in listed[-1]  # home
        say("mode rtl", "Mode RTL")
        say("mode guided", "Mode GUIDED")
        out = "".join(lines)
        assert "UNSUPPORTED" not in out and "not supported" not in out.lower() and "fence" not in out.lower(), out
    finally:
        if proc is not None:
            proc.kill()  # an interactive MAVProxy waits on its prompt
            proc.wait(timeout=10)
        sim.terminate()
        sim.wait(timeout=10)
