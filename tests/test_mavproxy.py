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
