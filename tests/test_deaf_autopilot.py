"""Two aircraft as separate processes (the simulator with its MAVLink vehicles, two agents
each behind its own UDP proxy, realtime on a Zenoh mesh over loopback):

- every uav2 → autopilot packet dropped from mission time 20 s to 27 s: uav2 reports itself
  released (not engaged) within 3 s of its first unanswered command, uav1 plans without it
  meanwhile, uav2 is engaged again within 3 s of the drops ending, and the command counts
  are in the record and the printed summary;
- ROLL_LIMIT_DEG = 20 and AIRSPEED_MAX = 22 set on uav1's vehicle by a ground station at
  mission time 23 s: after the next replan no roll command beyond 20° and no speed command
  beyond 22 m/s reach it."""

import json
import math
import socket
import subprocess
import sys
import time

import pytest
from _procs import Marked, stop_all
from _udp_proxy import UdpProxy
from pymavlink import mavutil

from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.launch import free_port
from cloverleaf.protocol.mavlink.units import quaternion_to_roll
from cloverleaf.sim.reporting.record import load_record
from cloverleaf.sim.reporting.summary import summarize
from cloverleaf.text import format_summary

pytestmark = pytest.mark.slow
CLI = [sys.executable, "-m", "cloverleaf.cli", "--log-level", "warning"]
MARK = Marked("CLOVERLEAF_DEAF_AUTOPILOT_RUN")
M = mavutil.mavlink
# the drops end before the simulated vehicle stops streaming to a peer it has not heard from
# (sim.ardupilot.endpoint.PEER_TIMEOUT_S, 10 s): telemetry flows throughout, as the issue asks
DROP_FROM, DROP_TO, LIMITS_AT, DURATION = 20.0, 27.0, 23.0, 45.0


def gcs_param_set(port, name, value):
    g = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    g.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    g.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    g.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
    g.close()


def replans(path):
    return [json.loads(x) for x in path.read_text().splitlines() if '"replan"' in x]


def test_a_deaf_autopilot_and_new_limits_in_a_two_aircraft_mission(scenario_dir, tmp_path):
    text = (scenario_dir / "case4.toml").read_text().replace("duration_s = 100.0", f"duration_s = {DURATION}")
    scenario_file = tmp_path / "case4_short.toml"
    scenario_file.write_text(text)
    ports = [free_port(socket.SOCK_DGRAM) for _ in range(2)]
    ep = f"tcp/127.0.0.1:{free_port()}"
    start = float(int(time.time()))
    record, logs = tmp_path / "record.json", tmp_path
    common = ["--mission", "deaf", "--clock", "realtime", "--mission-start", f"{start:.0f}"]
    procs, proxies = [], []
    try:
        sim = subprocess.Popen([*CLI, "sim", str(scenario_file), *common, "--listen", ep, "--run-record", str(record),
                                "--mavlink-ports", f"{ports[0]},{ports[1]}", "--event-log", str(logs / "sim.jsonl")],
                               stdout=(tmp_path / "sim.out").open("w"), stderr=subprocess.PIPE, text=True)
        procs.append(sim)
        ready_by = time.monotonic() + 60  # the agents connect to its mesh endpoint: it must be listening
        while "ready" not in (tmp_path / "sim.out").read_text() and time.monotonic() < ready_by:
            time.sleep(0.1)
        agent_err = {}
        for i, vid in enumerate(("uav1", "uav2")):
            proxy = UdpProxy(ports[i])
            proxies.append(proxy)
            agent_err[vid] = tmp_path / f"{vid}.err"
            procs.append(subprocess.Popen(
                [*CLI, "agent", "--id", vid, str(scenario_file), *common, "--connect", ep, "--engage",
                 "--mavlink", f"udpout:127.0.0.1:{proxy.port}", "--event-log", str(logs / f"{vid}.jsonl")],
                stdout=subprocess.DEVNULL, stderr=agent_err[vid].open("w")))
        p1, p2 = proxies

        def mission_t():  # the mission's clock as the vehicles tell it (not the host's: it can jump)
            return (max(p1.gps_now(), p2.gps_now()) or start) - start

        deadline = time.monotonic() + 240
        while mission_t() < DROP_FROM and time.monotonic() < deadline and sim.poll() is None:
            time.sleep(0.02)
        p2.drop_up.set()
        dropped_at = mission_t()
        while mission_t() < LIMITS_AT and time.monotonic() < deadline:
            time.sleep(0.02)
        gcs_param_set(ports[0], "ROLL_LIMIT_DEG", 20.0)
        gcs_param_set(ports[0], "AIRSPEED_MAX", 22.0)
        limits_at = mission_t()
        while mission_t() < DROP_TO and time.monotonic() < deadline:
            time.sleep(0.02)
        p2.drop_up.clear()
        back_at = mission_t()
        assert sim.wait(timeout=240) == 0, sim.stderr.read()[-3000:]
        for p in procs[1:]:
            p.wait(timeout=30)
    finally:
        stop_all(procs, grace_s=10)
        for proxy in proxies:
            proxy.close()
    assert MARK.wait_gone(10) == []
    assert DROP_FROM <= dropped_at < DROP_FROM + 1.5 and DROP_TO <= back_at < DROP_TO + 1.5  # GPS time: 1 Hz

    # uav2: released within 3 s of its first unanswered command, engaged again within 3 s
    scenario = load_scenario(scenario_file)
    rec = load_record(record, scenario)
    states = [(t, st) for t, a, st in rec.extra.agent_states if a == "uav2"]
    released = [t for t, st in states if st == "released"]
    # the first unanswered command, in mission time (realtime: GPS time = start + mission time)
    first = next(t for t, m in p2.sent("COMMAND_LONG", dropped=True, gps=True)) - start
    assert released and DROP_FROM <= first < released[0] <= first + 3.0, (first, states)
    again = [t for t, st in states if st == "planning" and t > released[0]]
    assert again and again[0] <= back_at + 3.0, states
    print(f"uav2 released {released[0] - first:.2f} s after its first unanswered command, engaged again "
          f"{again[0] - back_at:.2f} s after the drops ended")
    log2 = [json.loads(x) for x in (logs / "uav2.jsonl").read_text().splitlines()]
    rel = next(e for e in log2 if e.get("event") == "released")
    assert "autopilot not acknowledging commands" in rel["note"], rel
    # uav1 plans without it meanwhile, and with it again afterwards
    r1 = replans(logs / "uav1.jsonl")
    during = [r for r in r1 if released[0] + 1.0 <= r["t_s"] < back_at]
    assert during and all(r["peers"] == 0 for r in during), during
    assert any(r["peers"] == 1 for r in r1 if r["t_s"] > again[0] + 2.0)
    # the counts: in the record and the summary, and printed
    c2 = rec.extra.commands["uav2"]
    assert c2["unanswered"] >= 2 and c2["acked"] > 0 and c2["sent"] >= c2["acked"] + c2["unanswered"]
    assert rec.extra.commands["uav1"]["unanswered"] == 0
    summary = summarize(rec)
    print([ln for ln in format_summary(summary).splitlines() if "autopilot commands" in ln])
    assert summary["commands"]["uav2"] == c2
    assert f"uav2 autopilot commands: sent {c2['sent']}, acked {c2['acked']}" in format_summary(summary)

    # uav1: the new limits from the next replan on (replans every 2 s; the bridge reads within 1 s)
    after = limits_at + 2.0 + 2.0 + 0.5
    rolls = [math.degrees(abs(quaternion_to_roll(m.q))) for t, m in p1.sent("SET_ATTITUDE_TARGET", gps=True)
             if t - start > after]
    speeds = [m.param2 for t, m in p1.sent("COMMAND_LONG", gps=True)
              if t - start > after and m.command == M.MAV_CMD_DO_CHANGE_SPEED]
    assert len(rolls) > 50 and max(rolls) <= 20.0 + 1e-3, max(rolls)
    assert speeds and max(speeds) <= 22.0 + 1e-6
    err1 = agent_err["uav1"].read_text()
    assert "planning within the autopilot's limits: bank 20.0° (ROLL_LIMIT_DEG), airspeed ≤ 22.0 m/s (AIRSPEED_MAX)" \
        in err1, err1[-2000:]
