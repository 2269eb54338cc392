"""Closed-loop floors on the shipped paper cases (exact indicator, 0.1 s simulator step)."""

import pytest

from cloverleaf.closed_loop import run_closed_loop
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.sim.reporting.summary import summarize

pytestmark = pytest.mark.slow


def run(scenario_dir, case):
    s = load_scenario(scenario_dir / f"{case}.toml")
    rec = run_closed_loop(s)
    return rec, summarize(rec)


def test_case1_fast_target_stays_in_view(scenario_dir):
    rec, out = run(scenario_dir, "case1")
    assert out["coverage"] >= 0.99
    assert out["first_sight_s"] is not None
    assert all(v == 0 for v in rec.limit_violations.values())


def test_case2_cloverleaf(scenario_dir):
    _, out = run(scenario_dir, "case2")
    assert out["coverage"] >= 0.45  # docs/design.md §8
    assert out["max_range_m"] < 250.0  # it stays over the target once there


def test_case3_slow_target_floor(scenario_dir):
    rec, out = run(scenario_dir, "case3")
    # docs/design.md §8: clipped at stall an independent implementation reaches 0.872; floor 0.86
    assert out["coverage"] >= 0.86
    # midpoint speed limits on: the plans never ask for less than stall, so the
    # simulator (almost) never has to hold the speed up
    assert out["per_vehicle"]["uav1"]["speed_saturations"] <= 20
    assert out["clip_count"]["speed"] == sum(rec.speed_saturations.values()) <= 20  # the run reports its clipping
    assert out["clip_count"]["command"] == 0 and out["clip_count"]["bank_rate"] == 0  # flown directly


def test_case4_two_uavs_stagger(scenario_dir):
    _, out = run(scenario_dir, "case4")
    assert out["coverage"] >= 0.95
    assert out["overlap"] <= 0.03
    assert set(out["per_vehicle"]) == {"uav1", "uav2"}
    assert out["failed_solves"] <= 2


def test_case5_wind_no_divergence(scenario_dir):
    _, out = run(scenario_dir, "case5")
    assert out["coverage"] >= 0.55
    assert out["max_range_m"] <= 1000.0
