"""The bridge as a companion computer (against the simulated autopilot over UDP): who it
says it is, that it never takes the vehicle on its own, lets go the moment the pilot
selects another mode, keeps to the geofence, logs a .tlog, pairs telemetry stamped as
ArduPlane stamps it, and fails to open with one line."""

import math
import subprocess
import sys
import time

import numpy as np
import pytest
from _vehicle import START_UNIX, Vehicle, make_bridge, wait
from pymavlink import mavutil

from cloverleaf.kernel.config import Fence
from cloverleaf.kernel.plan import Plan
from cloverleaf.sim.ardupilot.autopilot import MODES

M = mavutil.mavlink


def turning_plan(bank_deg: float = 15.0, north_m: float = 0.0) -> Plan:
    t = np.linspace(0, 400, 11)
    states = np.tile([north_m, 0, 15.0, 0], (11, 1)).astype(float)
    return Plan(t, states, np.tile([0.0, math.radians(bank_deg)], (11, 1)), (0.0, 0.0), 91.44)



def gcs_set_mode(vehicle, mode):
    g = mavutil.mavlink_connection(f"udpout:127.0.0.1:{vehicle.ep.port}", source_system=255, source_component=190)
    g.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    g.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode, 0, 0, 0, 0, 0)
    assert wait(lambda: vehicle.ap.mode == mode)
    g.close()


def bridge_commands(vehicle, since_s=-1.0):
    return [c for c in vehicle.ep.events.commands if c[2] == "1/191" and c[0] > since_s]


def test_it_speaks_as_the_vehicles_onboard_computer_and_never_takes_the_vehicle(vehicle):
    bridge = make_bridge(vehicle, engage=False)
    try:
        bridge.start()
        assert wait(lambda: bridge.state() is not None)
        bridge.fly(turning_plan(), (0.0, 0.0))
        time.sleep(0.5)
        assert set(vehicle.ep.events.heartbeats) == {"1/191/MAV_TYPE_ONBOARD_CONTROLLER"}  # never 255, never a GCS
        assert vehicle.ap.mode == MODES["FBWA"] and vehicle.ep.events.modes == []
        names = {c[1] for c in bridge_commands(vehicle)}
        assert names <= {"MAV_CMD_SET_MESSAGE_INTERVAL", "MAV_CMD_REQUEST_MESSAGE"}  # asks for streams, nothing else
        h = bridge.health()
        assert h.released and not h.engaged and "FBWA" in h.note
    finally:
        bridge.close()


def test_it_lets_go_when_the_pilot_selects_another_mode_and_resumes_in_guided(vehicle):
    bridge = make_bridge(vehicle)  # --engage: GUIDED once, at start
    try:
        bridge.start()
        bridge.fly(turning_plan(), (0.0, 0.0))
        assert wait(lambda: vehicle.ep.counters.attitude_targets > 5)
        gcs_set_mode(vehicle, MODES["FBWA"])
        t_switch = vehicle.t
        time.sleep(0.15)  # one telemetry period and a little
        quiet_from = vehicle.t
        time.sleep(1.0)
        late = [c for c in bridge_commands(vehicle, quiet_from) if c[1] in ("SET_ATTITUDE_TARGET",
                                                                              "MAV_CMD_DO_REPOSITION")]
        assert late == [], f"commands after the pilot took over at {t_switch:.2f} s: {late[:3]}"
        assert bridge.health().released and "FBWA" in bridge.health().note
        bridge.fly(turning_plan(), (300.0, 0.0))  # the agent would not, but the bridge refuses anyway
        time.sleep(0.3)
        assert not [c for c in bridge_commands(vehicle, quiet_from) if c[1] != "MAV_CMD_SET_MESSAGE_INTERVAL"]
        gcs_set_mode(vehicle, MODES["GUIDED"])
        n = vehicle.ep.counters.attitude_targets
        assert wait(lambda: vehicle.ep.counters.attitude_targets > n + 3)  # commanding resumes
        assert not bridge.health().released
        by_bridge = [(t, m) for t, m, who in vehicle.ep.events.modes if who == "1/191"]
        assert [m for _t, m in by_bridge] == ["GUIDED"] and by_bridge[0][0] < t_switch  # only --engage, at start
    finally:
        bridge.close()


def test_it_keeps_to_the_geofence(vehicle):
    bridge = make_bridge(vehicle, fence=Fence(radius_m=1000.0, alt_min_m=30.0, alt_max_m=300.0))
    try:
        bridge.start()
        assert wait(lambda: bridge.state() is not None)
        bridge.fly(turning_plan(north_m=2000.0), (2000.0, 0.0))  # a plan and a hold point outside
        time.sleep(0.5)
        names = [c[1] for c in bridge_commands(vehicle)]
        assert "SET_ATTITUDE_TARGET" not in names and "MAV_CMD_DO_REPOSITION" not in names
        assert bridge.fence_refusals >= 1 and "geofence" in bridge.health().note
        bridge.fly(turning_plan(), (200.0, 0.0))  # inside: flown
        assert wait(lambda: vehicle.ep.counters.attitude_targets > 0)
    finally:
        bridge.close()
    with pytest.raises(OSError, match="outside the fence"):
        make_bridge(vehicle, fence=Fence(alt_max_m=50.0)).start()


def test_telemetry_stamped_as_ardupilot_does_is_paired_and_a_tlog_is_written(scenario_dir, tmp_path):
    vehicle = Vehicle(scenario_dir, stamping="ardupilot", boot_s=77.0)
    tlog = tmp_path / "uav1.tlog"
    bridge = make_bridge(vehicle, tlog=str(tlog))
    try:
        bridge.start()
        assert wait(lambda: bridge.state() is not None and bridge.state().t_s > 1.0)
        vehicle.paused.set()
        time.sleep(0.3)
        vehicle.ep.next_due_s = {mid: 0.0 for mid in vehicle.ep.next_due_s}
        vehicle.ep.update(vehicle.x, vehicle.t, np.zeros(2))
        time.sleep(0.3)
        seen = bridge.mav.conn.messages
        st, gpi, att = bridge.state(), seen["GLOBAL_POSITION_INT"], seen["ATTITUDE"]
        assert gpi.time_boot_ms != att.time_boot_ms  # stamped apart, as ArduPlane does
        assert att.time_boot_ms / 1000.0 > vehicle.t + 76.0  # its own boot clock
        assert st.t_s == pytest.approx(vehicle.t, abs=0.02)  # mission time, from GPS time
        assert st.x[:2] == pytest.approx(vehicle.x[:2], abs=0.5)  # carried to one instant
    finally:
        bridge.close()
        vehicle.close()
    log = mavutil.mavlink_connection(str(tlog))
    seen = set()
    while (m := log.recv_match()) is not None:
        seen.add((m.get_srcSystem(), m.get_srcComponent(), m.get_type()))
    assert {(1, 1, "ATTITUDE"), (1, 1, "SYSTEM_TIME"), (1, 191, "HEARTBEAT"), (1, 191, "COMMAND_LONG")} <= seen


def test_a_link_that_cannot_open_is_one_line(scenario_dir, tmp_path):
    from cloverleaf.agents.mavlink_bridge import BridgeConfig, MavlinkBridge
    from cloverleaf.protocol.mavlink.connection import LinkError

    with pytest.raises(LinkError, match="cannot open MAVLink connection '/dev/ttyNOPE,921600'"):
        MavlinkBridge(BridgeConfig(connection="/dev/ttyNOPE,921600", vehicle_id="uav1", home_lat_deg=0.0,
                                   home_lon_deg=0.0, alt_m=100.0, mission_start_unix_s=START_UNIX))
    r = subprocess.run([sys.executable, "-m", "cloverleaf.cli", "--log-level", "error", "agent", "--id", "uav1",
                        str(scenario_dir / "case4.toml"), "--mavlink", "/dev/ttyNOPE,921600", "--mission-start",
                        "2026-12-16T20:00:00Z", "--mode", "peer", "--listen", "tcp/127.0.0.1:0"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert r.stderr.strip().splitlines()[-1].startswith("cloverleaf: cannot open MAVLink connection")
    assert "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "cloverleaf.cli", "--log-level", "error", "agent", "--id", "uav1",
                        str(scenario_dir / "case4.toml"), "--mavlink", "udpout:127.0.0.1:9", "--mode", "peer",
                        "--listen", "tcp/127.0.0.1:0"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "mission's start time" in r.stderr and "Traceback" not in r.stderr
