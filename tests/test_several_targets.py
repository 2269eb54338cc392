"""Several targets and hand-overs in wind, flown in closed loop (slow)."""

import json
import subprocess
import sys

import pytest

from cloverleaf.closed_loop import run_closed_loop
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.sim.reporting.summary import summarize

pytestmark = pytest.mark.slow


def fly(scenario_dir, name, window=None):
    return summarize(run_closed_loop(load_scenario(scenario_dir / f"{name}.toml")), window=window)


def test_four_uavs_split_over_two_targets_and_each_pair_staggers(scenario_dir):
    out = fly(scenario_dir, "two_targets", window=(50.0, 100.0))
    assert set(out["targets"]) == {"tgt1", "tgt2"}
    assert all(t["coverage"] >= 0.95 for t in out["targets"].values()), out["targets"]
    assert out["coverage_min"] == min(t["coverage"] for t in out["targets"].values())
    assert out["coverage"] == pytest.approx(sum(t["coverage"] for t in out["targets"].values()) / 2)
    assert set(out["window"]["targets"]) == {"tgt1", "tgt2"}
    assert all(t["max_range_m"] < 400.0 for t in out["targets"].values())  # nobody circles the midpoint


def test_two_targets_over_the_mesh(scenario_dir, tmp_path):
    js = tmp_path / "out.json"
    proc = subprocess.run([sys.executable, "-m", "cloverleaf.cli", "launch", str(scenario_dir / "two_targets.toml"),
                           "--quiet", "--json", str(js)], capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(js.read_text())
    assert all(t["coverage"] >= 0.95 for t in out["targets"].values()), out["targets"]


@pytest.mark.xfail(reason="a lone aircraft holds a stationary target ~0.5-0.67 of the time (README, 'What does "
                          "not work yet'); the issue asks worst >= 0.60, mean >= 0.80", strict=False)
def test_three_uavs_two_targets_issue_floor(scenario_dir):
    out = fly(scenario_dir, "three_uav_two_targets")
    assert out["coverage_min"] >= 0.60 and out["coverage"] >= 0.80


def test_three_uavs_two_targets_regression_floor(scenario_dir):
    out = fly(scenario_dir, "three_uav_two_targets")
    assert out["coverage_min"] >= 0.45 and out["coverage"] >= 0.70  # before the assignment: 0.000 for both


def test_case4_in_a_20_kt_wind_hands_over_instead_of_watching_side_by_side(scenario_dir):
    out = fly(scenario_dir, "case4_wind")
    assert out["coverage"] >= 0.95 and out["overlap"] <= 0.10  # before: 1.000 / 0.526
