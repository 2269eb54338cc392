"""An autopilot that reboots mid-flight, against the bridge over UDP: its boot clock starts
again near 0 and it has no GPS time for 8 s. The bridge streams nothing through the stale
time base, the aircraft circles its guided point meanwhile, and the bridge resumes within
5 s of GPS time coming back (at once with the host clock), with its streams asked for again;
and the same in the field rehearsal, every process on its own (`launch --field --reboot`)."""

import logging
import math
import time

import numpy as np
import pytest
from _vehicle import Vehicle, make_bridge, wait

from cloverleaf.kernel.plan import Plan
from cloverleaf.sim.ardupilot.autopilot import MODES

GPS_GONE_S = 8.0
STREAMED = ("SET_ATTITUDE_TARGET", "MAV_CMD_DO_CHANGE_SPEED")  # what is made from mission time


def turning_plan() -> Plan:
    t = np.linspace(0, 400, 11)
    return Plan(t, np.tile([0.0, 0, 15.0, 0], (11, 1)), np.tile([0.0, math.radians(15.0)], (11, 1)), (0.0, 0.0),
                91.44)



def bridge_commands(vehicle, since_s):
    return [c for c in vehicle.ep.events.commands if c[2] == "1/191" and c[0] >= since_s]


def reboot(vehicle, gps_gone_s):
    """Reboot the simulated autopilot now (`MavlinkEndpoint.reboot`: the boot clock from 0,
    no GPS time for `gps_gone_s`, default stream intervals, back in INITIAL_MODE, FBWA);
    returns the mission time it happened at."""
    t = vehicle.t
    vehicle.ep.reboot(gps_gone_s)
    return t


@pytest.mark.slow
@pytest.mark.parametrize("source", ["gps", "host"])
def test_a_reboot_mid_flight_stops_the_stream_until_time_is_re_paired(scenario_dir, caplog, source):
    caplog.set_level(logging.INFO, logger="cloverleaf")
    vehicle = Vehicle(scenario_dir, stamping="ardupilot", boot_s=412.0)
    bridge = make_bridge(vehicle, time_source=source)  # --engage
    try:
        bridge.start()
        bridge.fly(turning_plan(), (0.0, 0.0))
        assert wait(lambda: vehicle.ep.counters.attitude_targets > 10 and bridge.health().engaged)
        t_r = reboot(vehicle, GPS_GONE_S)
        t_back = t_r + GPS_GONE_S
        seen = []  # (t, mode, roll override active, engaged, note, state's t, released) after the reboot
        flown = time.monotonic()
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            h = bridge.health()
            seen.append((vehicle.t, vehicle.ap.mode, vehicle.ap.roll_override_active(vehicle.t), h.engaged, h.note,
                         bridge.state().t_s, h.released))
            if not h.released and time.monotonic() - flown > 1.0:  # as the agent does: plans unless released
                bridge.fly(turning_plan(), (0.0, 0.0))
                flown = time.monotonic()
            if any(c[1] == "SET_ATTITUDE_TARGET" for c in bridge_commands(vehicle, t_r + 0.5)):
                break
            time.sleep(0.05)
        cmds = bridge_commands(vehicle, t_r)
        if source == "gps":  # (the host clock is not the harness's mission clock)
            assert wait(lambda: abs(bridge.state().t_s - vehicle.t) < 0.5)  # the state is current again
    finally:
        bridge.close()
        vehicle.close()
    reboot_log = [r.getMessage() for r in caplog.records
                  if r.name.startswith("cloverleaf.agents") and "rebooted" in r.getMessage()]
    assert reboot_log and reboot_log[0].startswith("uav1: autopilot rebooted (boot clock stepped back 4")
    assert reboot_log[0].endswith("s): time base dropped, attitude stream stopped")
    # GUIDED again (the reboot came back in FBWA; --engage), at once, by the bridge
    assert [m for t, m, who in vehicle.ep.events.modes if who == "1/191" and t >= t_r] == ["GUIDED"]
    assert any(c[1] == "MAV_CMD_SET_MESSAGE_INTERVAL" for c in cmds)  # the streams asked for again
    resumed = min(t for t, name, _ in cmds if name == "SET_ATTITUDE_TARGET")
    if source == "gps":
        assert "uav1: time base re-paired by SYSTEM_TIME: resuming" in caplog.text
        stale = [c for c in cmds if c[1] in STREAMED and c[0] < t_back]
        assert stale == [], f"streamed without a time base: {stale[:3]}"
        assert t_back <= resumed < t_back + 5.0
        gap = [s for s in seen if t_r + 0.5 < s[0] < t_back]
        assert gap and not any(s[3] for s in gap)  # not engaged meanwhile, and says why
        assert all(s[6] for s in gap)  # released: the agent stops planning, the team plans without it
        assert all(t_r - 1.0 < s[5] < t_r + 0.5 for s in gap)  # the state went stale, never wrong
        assert all("rebooted" in s[4] for s in gap if s[1] == MODES["GUIDED"])
        loitering = [s for s in gap if s[0] > t_r + 4.0]  # the 3 s roll override over: GUIDED's own loiter
        assert loitering and all(s[1] == MODES["GUIDED"] and not s[2] for s in loitering)
    else:
        assert "uav1: time base re-paired by the host clock: resuming" in caplog.text
        assert resumed < t_r + 5.0  # the host clock re-pairs at once
    assert vehicle.ep.last_attitude_target_ms < (vehicle.t - t_r + 5.0) * 1000  # stamped in the new boot


@pytest.mark.slow
def test_the_field_rehearsal_with_an_autopilot_reboot_at_40_s(scenario_dir, tmp_path):
    """`launch --field --reboot uav1@40:8`: every process, the agents behind their bridges,
    the autopilots stamping as ArduPlane does; uav1's autopilot reboots at 40 s, no GPS time for 8 s."""
    import json
    import re
    import subprocess
    import sys

    report = tmp_path / "report"
    r = subprocess.run([sys.executable, "-m", "cloverleaf.cli", "--log-level", "warning", "launch",
                        str(scenario_dir / "case4.toml"), "--field", "--reboot", "uav1@40:8", "--quiet", "--json",
                        str(tmp_path / "out.json"), "--log-dir", str(tmp_path / "logs"), "--report", str(report)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    extra = json.loads((report / "record.json").read_text())["extra"]
    ev = extra["vehicle_events"]["uav1"]
    ((t_r, gone),) = ev["reboots"]
    t_back = t_r + gone
    cmds = [(t, name) for t, name, who in ev["commands"] if who == "1/191"]
    stale = [(t, n) for t, n in cmds if t_r + 0.2 < t < t_back and n in STREAMED]
    assert stale == [], stale[:3]
    resumed = min(t for t, n in cmds if n == "SET_ATTITUDE_TARGET" and t > t_r + 0.2)
    assert t_back <= resumed < t_back + 5.0
    assert [(m, who) for _t, m, who in ev["modes"]] == [("GUIDED", "1/191"), ("FBWA", "reboot"), ("GUIDED", "1/191")]
    assert any(n == "MAV_CMD_SET_MESSAGE_INTERVAL" and t > t_r for t, n in cmds)
    assert "uav1: autopilot rebooted (boot clock stepped back" in r.stderr
    assert "uav1: time base re-paired by SYSTEM_TIME: resuming" in r.stderr
    states = [(t, st) for t, a, st in extra["agent_states"] if a == "uav1" and t >= t_r - 0.5]
    assert states[0][1] == "released" and states[0][0] < t_r + 1.0  # the team plans without it meanwhile
    assert any(st == "planning" and t_back <= t < t_back + 5.0 for t, st in states)
    assert re.search(r"uav1: released at (39\.\d|40\.\d) s, engaged again at", r.stdout), r.stdout[-800:]
    assert json.loads((tmp_path / "out.json").read_text())["coverage"] > 0.6  # uav2 covered meanwhile


def test_an_autopilot_without_gps_time_is_a_warning_not_silence(scenario_dir, caplog):
    import dataclasses

    from cloverleaf.kernel import timebase

    vehicle = Vehicle(scenario_dir)
    vehicle.ep.stamping = dataclasses.replace(vehicle.ep.stamping, start_unix_s=0.0)  # no GPS fix
    bridge = make_bridge(vehicle, engage=False)
    try:
        bridge.start()
        assert wait(lambda: "not stamped" in caplog.text, timebase.WARN_AFTER_S + 5.0)
        h = bridge.health()
        assert not h.engaged and bridge.state() is None
        assert "no time base yet: its SYSTEM_TIME carries no GPS time" in h.note
    finally:
        bridge.close()
        vehicle.close()
    (line,) = [r.getMessage() for r in caplog.records if "not stamped" in r.getMessage()]
    assert line.startswith("uav1: ") and " ATTITUDE" in line and " GLOBAL_POSITION_INT" in line
    assert " messages from system 1 not stamped" in line
    assert line.endswith("not stamped: its SYSTEM_TIME carries no GPS time (no GPS fix yet?); use --time-source host")
