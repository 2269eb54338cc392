"""The centralised baseline and the run report."""

from dataclasses import replace

import numpy as np
import pytest

from cloverleaf.agents.central import CentralPlanner
from cloverleaf.closed_loop import run_closed_loop
from cloverleaf.kernel.plan import TargetTrack
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.sim.reporting.record import load_record
from cloverleaf.sim.reporting.report import write_report
from cloverleaf.sim.reporting.summary import summarize


def test_joint_nlp_plans_every_aircraft_from_a_cold_start(scenario_dir):
    s = load_scenario(scenario_dir / "case4.toml")
    cp = CentralPlanner({v.id: s.planner_config(v.id) for v in s.vehicles}, compiled=False)
    x0s = {v.id: v.initial_state() for v in s.vehicles}
    res = cp.solve(x0s, 0.0, [TargetTrack((0.0, 0.0), (0.0, 0.0), 0.0)], np.zeros(2))
    assert res.success, res.status
    assert set(res.plans) == {"uav1", "uav2"}
    for vid, plan in res.plans.items():
        np.testing.assert_allclose(plan.states[0], x0s[vid])
        assert plan.alt_m == s.vehicle(vid).alt_m
    assert cp.n_variables == 2 * (4 * 10 + 2 * 11)


@pytest.mark.slow
def test_central_closed_loop_and_report_round_trip(scenario_dir, tmp_path):
    s = replace(load_scenario(scenario_dir / "case4.toml").with_scheme("central"), duration_s=40.0)
    rec = run_closed_loop(s)
    out = summarize(rec)
    assert out["scheme"] == "central" and out["failed_solves"] == 0
    assert out["per_vehicle"]["uav1"]["replans"] == 20
    page = write_report(rec, tmp_path / "rep", out)
    text = page.read_text()
    assert "coverage after first sight" in text and "![ranges](ranges.png)" in text
    for name in ("paths.png", "controls.png", "ranges.png", "record.json", "summary.json"):
        assert (tmp_path / "rep" / name).stat().st_size > 1000
    again = load_record(tmp_path / "rep" / "record.json")  # the scenario travels with the record
    assert again.scenario.planner.scheme == "central"
    assert summarize(again)["coverage"] == pytest.approx(out["coverage"])


@pytest.mark.slow
def test_three_uavs_cover_a_stationary_target(scenario_dir):
    out = summarize(run_closed_loop(load_scenario(scenario_dir / "three_uav.toml")))
    assert out["coverage"] >= 0.99
    assert out["overlap"] <= 0.10
