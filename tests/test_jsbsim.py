"""Issue 18: a flight model nobody here wrote (JSBSim), the camera through the full
attitude, plans the aircraft can fly.

Unit tests run the maths and a short JSBSim flight in-process; the slow tests fly the
shipped J3Cub scenarios through `cloverleaf launch --link mavlink` (separate processes,
real UDP MAVLink, JSBSim behind the simulated autopilot) and hold the issue's floors.
"""

import json
import math
import subprocess
import sys

import msgpack
import numpy as np
import pytest

from cloverleaf.agents.planner import Planner
from cloverleaf.kernel.attitude_camera import body_line_of_sight, footprint_centre_ne, in_view_cost
from cloverleaf.kernel.config import PlannerConfig
from cloverleaf.kernel.models import Camera, line_of_sight_body, target_in_view_cost
from cloverleaf.kernel.plan import TargetTrack
from cloverleaf.kernel.scenario import load_scenario, parse_scenario
from cloverleaf.kernel.tables import ScenarioError
from cloverleaf.protocol import codec
from cloverleaf.sim.truth.inner_loop import LoopGains, Setpoints
from cloverleaf.sim.truth.jsbsim_airframe import AirframeError, JsbsimAirframe

HOME = (40.7934, -77.86, 350.0)
CAM = Camera()


# -- the camera through the full attitude -------------------------------------------
def test_full_attitude_camera_is_the_planners_at_zero_pitch():
    rng = np.random.default_rng(3)
    x = np.stack([rng.uniform(-300, 300, 200), rng.uniform(-300, 300, 200), np.full(200, 20.0),
                  rng.uniform(-math.pi, math.pi, 200)])
    bank, tgt = rng.uniform(-0.5, 0.5, 200), rng.uniform(-300, 300, (2, 200))
    planner = target_in_view_cost(x, bank, 120.0, tgt, CAM)
    truth = in_view_cost(x[:2], 120.0, bank, np.zeros(200), x[3], tgt, CAM)
    assert np.allclose(planner, truth, atol=1e-12)
    assert 0 < np.mean(truth < 1) < 1  # the sample has targets in and out of view


def test_planner_pitch_model_matches_the_truth_rotation():
    x, tgt = np.array([10.0, -20.0, 20.0, 0.7]), np.array([60.0, 15.0])
    for pitch in (0.05, -0.1):
        planned = line_of_sight_body(x, 0.3, 250.0, tgt, pitch)
        true = body_line_of_sight(x[:2], 250.0, 0.3, pitch, 0.7, tgt)
        assert np.allclose(planned, true)


def test_the_target_at_the_footprint_centre_is_in_the_middle_of_the_image():
    pos, h = np.array([100.0, -50.0]), 300.0
    for roll, pitch, yaw in ((0.0, 0.0, 0.0), (0.4, 0.08, 1.0), (-0.3, -0.05, -2.5)):
        centre = footprint_centre_ne(pos, h, roll, pitch, yaw)
        assert in_view_cost(pos, h, roll, pitch, yaw, centre, CAM) == pytest.approx(0.0, abs=1e-12)
    # nose up 5 degrees at 300 m: the camera looks 300 tan 5 deg = 26 m ahead
    ahead = footprint_centre_ne(pos, h, 0.0, math.radians(5.0), 0.0)
    assert ahead[0] - pos[0] == pytest.approx(h * math.tan(math.radians(5.0)))


# -- plans the aircraft can fly -----------------------------------------------------
def test_segment_speed_limits_keep_the_flown_speed_in_the_band_between_nodes():
    # Following a target slower than stall, as in the midpoint test of test_planner.py,
    # but checked everywhere in every segment (the speed a linear acceleration gives).
    slow = [TargetTrack((30.0, 0.0), (9.0, 0.0), 0.0)]
    x0 = np.array([0.0, 0.0, 11.2, 0.0])
    strict = Planner(PlannerConfig(n_peer_slots=1, segment_speed_limits=True, compiled=False))  # one solve: no C
    res = strict.solve(x0, 0.0, slow, np.zeros(2))
    assert res.success
    t = np.linspace(res.plan.t_s[0], res.plan.t_s[-1], 2001)
    speeds = res.plan.sample(t)[0][2]
    lim = strict.cfg.limits
    assert speeds.min() >= lim.speed_min_m_s - 1e-4 and speeds.max() <= lim.speed_max_m_s + 1e-4
    loose = Planner(PlannerConfig(n_peer_slots=1, compiled=False)).solve(x0, 0.0, slow, np.zeros(2))
    assert loose.plan.sample(t)[0][2].min() < lim.speed_min_m_s - 0.05  # what the rows exist for


# -- JSBSim under the inner loop ----------------------------------------------------
def _fly(wind=(0.0, 0.0), seconds=40.0, bank_deg=30.0):
    af = JsbsimAirframe("J3Cub", HOME, np.array([0.0, 0.0, 22.0, 0.0]), 290.0, wind, LoopGains())
    t, rows = 0.0, []
    while t < seconds:
        bank = math.radians(bank_deg) if t >= 5.0 else 0.0
        af.step(Setpoints(bank, 22.0, 290.0), 0.1)
        t += 0.1
        rows.append((t, af.attitude.roll_rad, af.alt_m, float(af.fdm["aero/beta-rad"]), af.airspeed_m_s))
    return af, np.array(rows)


def test_jsbsim_j3cub_holds_bank_height_and_speed_in_a_coordinated_turn():
    _af, r = _fly()
    steady = r[:, 0] > 15.0
    assert np.degrees(np.abs(r[steady, 1] - math.radians(30.0))).max() < 3.0
    assert np.abs(r[:, 2] - 290.0).max() < 10.0
    assert np.degrees(np.abs(r[steady, 3])).max() < 2.0  # the rudder keeps the turn coordinated
    assert np.abs(r[steady, 4] - 22.0).max() < 1.5


def test_jsbsim_aircraft_drifts_with_the_wind():
    calm, _ = _fly(seconds=20.0, bank_deg=0.0)
    windy, _ = _fly(wind=(0.0, 7.717), seconds=20.0, bank_deg=0.0)
    assert windy.east_m - calm.east_m == pytest.approx(7.717 * 20.0, abs=0.5)
    assert windy.airspeed_m_s == pytest.approx(calm.airspeed_m_s, abs=1e-6)  # the same flight through the air


def test_an_unknown_aircraft_is_named_with_the_ones_jsbsim_has():
    with pytest.raises(AirframeError, match="J3Cub"):
        JsbsimAirframe("NoSuchPlane", HOME, np.array([0.0, 0.0, 20.0, 0.0]), 290.0, (0.0, 0.0), LoopGains())


def test_airframe_and_turbulence_are_checked_in_the_scenario():
    base = {"duration_s": 10.0, "targets": [{"id": "t"}]}
    veh = {"id": "u", "initial": {"north_m": 0.0, "east_m": 0.0, "speed_m_s": 20.0}}
    ok = parse_scenario({**base, "vehicles": [{**veh, "airframe": "jsbsim:J3Cub"}]})
    assert ok.vehicles[0].airframe == "jsbsim:J3Cub"
    with pytest.raises(ScenarioError, match=r"vehicles.*airframe"):
        parse_scenario({**base, "vehicles": [{**veh, "airframe": "J3Cub"}]})
    with pytest.raises(ScenarioError, match="turbulence"):
        parse_scenario({**base, "vehicles": [veh], "wind": {"turbulence": "gale"}})


def test_a_plan_message_from_before_the_camera_pitch_decodes_with_pitch_zero():
    from _messages import samples

    msg = samples()["plan"]
    old = msgpack.unpackb(codec.encode(msg))
    old["camera"] = old["camera"][:3]  # as every agent sent it before the planner's pitch
    decoded = codec.decode(msgpack.packb(old))
    assert decoded.camera == (*msg.camera[:3], 0.0)


# -- the shipped J3Cub scenarios, through MAVLink -----------------------------------
def _launch(scenario_dir, name, tmp_path):
    out = tmp_path / f"{name}.json"
    subprocess.run([sys.executable, "-m", "cloverleaf.cli", "launch", str(scenario_dir / f"{name}.toml"),
                    "--link", "mavlink", "--quiet", "--json", str(out), "--log-dir", str(tmp_path / "logs")],
                   check=True, capture_output=True, timeout=600)
    return json.loads(out.read_text())


def _failed_replans(tmp_path):
    """Each failed solve's agent, mission time and IPOPT status, from the agents' run logs."""
    found = []
    for log in sorted((tmp_path / "logs").glob("uav*.jsonl")):
        for line in log.read_text().splitlines():
            rec = json.loads(line)
            if rec.get("event") == "replan" and not rec["success"]:
                found.append((log.stem, rec["t_s"], rec["status"], "fallback" if rec["fallback"] else "no fallback"))
    return found


@pytest.mark.slow
def test_j3cub_case4_through_mavlink(scenario_dir, tmp_path):
    s = _launch(scenario_dir, "case4_j3cub", tmp_path)
    # the floor (0.85); measured 0.93-0.96 (benchmarks/fidelity.py)
    assert s["coverage"] >= 0.85 and s["overlap"] <= 0.05
    assert all(pv["airframe"] == "jsbsim:J3Cub" for pv in s["per_vehicle"].values())
    assert s["footprint_err_m"]["p95"] > 5.0  # the truth camera is not the planner's any more
    # Unloaded: no failed solve. MAVLink lockstep is not repeatable (the autopilot does not
    # await speed commands, docs/mavlink.md §4), so the states the agents plan from move with
    # the machine's load: once, beside a second test run, one solve of 100 failed. What must
    # hold is the fallback rule: rare, and each one flew the last good plan.
    assert s["failed_solves"] <= 2 and s["fallbacks"] == s["failed_solves"], _failed_replans(tmp_path)


@pytest.mark.slow
def test_j3cub_case5_wind_through_mavlink(scenario_dir, tmp_path):
    s = _launch(scenario_dir, "case5_j3cub", tmp_path)
    # A lone aircraft in wind sees the target about half the time: 0.49-0.60 over the runs of
    # benchmarks/fidelity.py, 0.39-0.53 beside three busy loops (MAVLink lockstep does not await
    # speed commands, docs/mavlink.md §4). The floor says it flies the case; the range that it stays.
    assert s["coverage"] >= 0.30 and s["max_range_m"] < 1000.0


@pytest.mark.slow
def test_j3cub_case2_through_mavlink(scenario_dir, tmp_path):
    s = _launch(scenario_dir, "case2_j3cub", tmp_path)
    assert s["coverage"] >= 0.40


@pytest.mark.slow
def test_cloverleaf_run_flies_jsbsim_with_the_full_attitude(scenario_dir, tmp_path):
    from cloverleaf.closed_loop import run_closed_loop
    from cloverleaf.sim.reporting.record import load_record, save_record
    from cloverleaf.sim.reporting.summary import summarize

    rec = run_closed_loop(load_scenario(scenario_dir / "case4_j3cub.toml"))
    out = summarize(rec)
    assert out["coverage"] >= 0.80  # the plan's bank and speed flown directly through the inner loop
    tr = rec.tracks["uav1"]
    assert tr.attitude is not None and np.degrees(np.median(tr.attitude[1])) > 0.5  # it flies nose up (trim)
    save_record(rec, tmp_path / "rec.json")  # the record keeps the attitude: the same figures again
    assert summarize(load_record(tmp_path / "rec.json"))["coverage"] == out["coverage"]
