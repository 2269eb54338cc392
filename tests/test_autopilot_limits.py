"""The autopilot's limits are the plan's limits: the bridge reads ROLL_LIMIT_DEG, AIRSPEED_MIN
and AIRSPEED_MAX (or their pre-4.5 names), follows a change made during flight, clamps what
it commands to them, and the planner plans within the stricter of them and the scenario's
from the next solve, without rebuilding its NLP."""

import logging
import math
import time
from dataclasses import replace

import numpy as np
import pytest
from _udp_proxy import UdpProxy
from _vehicle import START_UNIX, wait
from pymavlink import mavutil

from cloverleaf.agents.config import BridgeConfig
from cloverleaf.agents.envelope import AutopilotLimits, EnvelopeWatch, stricter
from cloverleaf.agents.mavlink_bridge import MavlinkBridge
from cloverleaf.agents.mavlink_params import ParamLimits
from cloverleaf.agents.planner import Planner
from cloverleaf.kernel.eventlog import EventLog
from cloverleaf.kernel.models import BANK, Limits, V
from cloverleaf.kernel.plan import Plan, TargetTrack
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.protocol.mavlink.units import quaternion_to_roll

M = mavutil.mavlink



def fast_steep_plan() -> Plan:
    t = np.linspace(0, 400, 11)
    return Plan(t, np.tile([0, 0, 25.0, 0], (11, 1)).astype(float), np.tile([0.0, math.radians(28.0)], (11, 1)),
                (0.0, 0.0), 91.44)


def gcs_param_set(port, name, value):
    g = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    g.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    g.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    echo = g.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
    g.close()
    assert echo is not None and echo.param_id == name and echo.param_value == pytest.approx(value)


def test_the_bridge_reads_the_limits_follows_a_change_and_clamps_what_it_commands(vehicle, caplog):
    proxy = UdpProxy(vehicle.ep.port)
    s = vehicle.scenario
    bridge = MavlinkBridge(BridgeConfig(connection=f"udpout:127.0.0.1:{proxy.port}", vehicle_id="uav1",
                                        home_lat_deg=s.home_lat_deg, home_lon_deg=s.home_lon_deg, alt_m=91.44,
                                        mission_start_unix_s=START_UNIX, engage=True, param_refresh_s=1.0))
    try:
        with caplog.at_level(logging.INFO):
            bridge.start()
            assert wait(lambda: (lim := bridge.health().limits) is not None and lim.speed_max_m_s is not None
                        and lim.bank_max_rad is not None and lim.speed_min_m_s is not None)
            lim = bridge.health().limits
            assert lim.bank_name == "ROLL_LIMIT_DEG" and lim.speed_max_name == "AIRSPEED_MAX"
            assert math.degrees(lim.bank_max_rad) == pytest.approx(30.0, abs=1e-3)
            bridge.fly(fast_steep_plan(), (0.0, 0.0))
            assert wait(lambda: vehicle.ep.counters.attitude_targets > 5)
            # a ground station sets the limits mid-flight; the bridge hears the change (the
            # vehicle's broadcast, or its own read again every param_refresh_s)
            set_at = time.time()
            gcs_param_set(vehicle.ep.port, "ROLL_LIMIT_DEG", 20.0)
            gcs_param_set(vehicle.ep.port, "AIRSPEED_MAX", 22.0)
            assert wait(lambda: bridge.health().limits.speed_max_m_s == pytest.approx(22.0)
                        and math.degrees(bridge.health().limits.bank_max_rad) == pytest.approx(20.0))
            changed = time.time()
            time.sleep(1.5)
        rolls = [(t, math.degrees(quaternion_to_roll(m.q))) for t, m in proxy.sent("SET_ATTITUDE_TARGET")]
        speeds = [(t, m.param2) for t, m in proxy.sent("COMMAND_LONG") if m.command == M.MAV_CMD_DO_CHANGE_SPEED]
        before = [r for t, r in rolls if t < set_at]
        assert before and max(before) == pytest.approx(28.0, abs=0.1)  # within 30°: flown as planned
        after = [r for t, r in rolls if t > changed]
        assert len(after) > 5 and max(after) <= 20.0 + 1e-6, max(after)
        assert [v for t, v in speeds if t > changed] and max(v for t, v in speeds if t > changed) <= 22.0 + 1e-6
        assert any("ROLL_LIMIT_DEG = 20 (was 30)" in r.getMessage() for r in caplog.records)
    finally:
        bridge.close()
        proxy.close()


def test_older_names_and_nonsense_values():
    p = ParamLimits("uav1")
    assert set(p.due(0.0)) == {"ROLL_LIMIT_DEG", "LIM_ROLL_CD", "AIRSPEED_MIN", "ARSPD_FBW_MIN", "AIRSPEED_MAX",
                               "ARSPD_FBW_MAX"}
    assert p.due(0.5) == []  # retried every second, not every call
    assert p.on_value("LIM_ROLL_CD", 2500.0) and p.on_value("ARSPD_FBW_MAX", 24.0)
    lim = p.limits()
    assert math.degrees(lim.bank_max_rad) == pytest.approx(25.0) and lim.bank_name == "LIM_ROLL_CD"
    assert lim.speed_max_m_s == 24.0 and lim.speed_min_m_s is None
    assert not p.on_value("AIRSPEED_MIN", float("nan")) and not p.on_value("ROLL_LIMIT_DEG", 95.0)
    assert p.bad == 2
    assert p.on_value("ROLL_LIMIT_DEG", 35.0) and p.limits().bank_name == "ROLL_LIMIT_DEG"  # the 4.5 name wins
    assert p.clamp_roll(math.radians(-50)) == pytest.approx(math.radians(-35.0))
    assert p.clamp_speed(30.0, 11.0, 26.8) == 24.0 and p.clamp_speed(5.0, 11.0, 26.8) == 11.0


def test_the_stricter_envelope_and_one_log_line_per_change(tmp_path, caplog):
    scen = Limits()
    lim, said = stricter(scen, AutopilotLimits(bank_max_rad=math.radians(20), speed_max_m_s=22.0, speed_min_m_s=9.0,
                                               bank_name="ROLL_LIMIT_DEG", speed_max_name="AIRSPEED_MAX",
                                               speed_min_name="AIRSPEED_MIN"))
    assert lim == replace(scen, bank_max_rad=math.radians(20), speed_max_m_s=22.0)  # 9 m/s is looser than stall
    assert said == "bank 20.0° (ROLL_LIMIT_DEG), airspeed ≤ 22.0 m/s (AIRSPEED_MAX)"
    assert stricter(scen, None) == (scen, "")
    assert stricter(scen, AutopilotLimits(bank_max_rad=math.radians(45)))[0] == scen
    narrow, why = stricter(scen, AutopilotLimits(speed_min_m_s=20.0, speed_max_m_s=20.5))
    assert narrow == scen and "too narrow" in why
    watch = EnvelopeWatch("uav1", scen, EventLog(None, "uav1"))
    ap = AutopilotLimits(bank_max_rad=math.radians(20), bank_name="ROLL_LIMIT_DEG")
    with caplog.at_level(logging.INFO):
        assert watch.update(None, 0.0) is None
        for t in (1.0, 2.0, 3.0):
            assert watch.update(ap, t).bank_max_rad == pytest.approx(math.radians(20))
    said = [r.getMessage() for r in caplog.records if "planning within" in r.getMessage()]
    assert said == ["uav1: planning within the autopilot's limits: bank 20.0° (ROLL_LIMIT_DEG)"]


@pytest.fixture(scope="module")
def planner(scenario_dir):
    s = load_scenario(scenario_dir / "case4.toml")
    return Planner(replace(s.planner_config(s.vehicles[0].id), compiled=False)), s


def test_the_planner_takes_limits_per_solve_without_rebuilding(planner):
    p, _s = planner
    tracks, calm = [TargetTrack((0.0, 0.0), (0.0, 0.0), 0.0)], np.zeros(2)
    tight = replace(p.cfg.limits, bank_max_rad=math.radians(20), speed_max_m_s=22.0)
    solvers = p.solvers
    for x0, uses in ((np.array([0.0, 200.0, 20.0, 0.0]), "bank"), (np.array([-100.0, 0.0, 20.0, 0.0]), "speed")):
        base = p.solve(x0, 0.0, tracks, calm)
        res = p.solve(x0, 0.0, tracks, calm, limits=tight)
        assert base.success and res.success
        if uses == "bank":  # the scenario's 30° is used, the autopilot's 20° is kept
            assert np.max(np.abs(base.plan.controls[:, BANK])) > math.radians(25)
        else:
            assert np.max(base.plan.states[:, V]) > 22.5
        assert np.max(np.abs(res.plan.controls[:, BANK])) <= math.radians(20) + 1e-6
        assert np.max(res.plan.states[:, V]) <= 22.0 + 1e-6
    assert p.solvers is solvers  # the same NLP throughout
    # no override: the built numbers (the kinematic and paper figures do not move)
    assert p.instance(x0, 0.0, tracks, calm).lbg is None and p.within(p.cfg.limits) is None


def test_the_speed_and_roll_rate_rows_take_the_override(planner):
    p0, _s = planner
    lim = replace(p0.cfg.limits, bank_rate_max_rad_s=math.radians(60))
    p = Planner(replace(p0.cfg, limits=lim, midpoint_speed_limits=True, segment_speed_limits=True))
    lbg, ubg = p.row_bounds(lim)
    assert np.array_equal(lbg, p.lbg) and np.array_equal(ubg, p.ubg)  # the rows as the transcription built them
    tight = replace(Limits(), bank_max_rad=math.radians(20), speed_max_m_s=22.0)  # its roll rate: inf
    assert p.within(tight).bank_rate_max_rad_s == lim.bank_rate_max_rad_s  # the built rows keep their rate
    inst = p.instance(np.array([0.0, 200.0, 20.0, 0.0]), 0.0, [TargetTrack((0.0, 0.0), (0.0, 0.0), 0.0)],
                      np.zeros(2), limits=tight)
    n = p.cfg.n_segments
    speed_rows = np.r_[np.arange(4 * n, 5 * n), np.arange(6 * n, 7 * n)]  # midpoint, then segment rows
    assert np.all(inst.ubg[speed_rows] == 22.0) and np.all(inst.ubg[5 * n:6 * n] == pytest.approx(math.radians(60)))
    assert len(inst.lbg) == len(p.lbg)
