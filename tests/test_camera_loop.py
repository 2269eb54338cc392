"""Camera detections only, closed loop (issue 28's must-show): the run, and the launch over the mesh."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cloverleaf.closed_loop import run_closed_loop
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.sim.reporting.summary import summarize

ROOT = Path(__file__).resolve().parents[1]


def _camera(name: str) -> dict:
    return summarize(run_closed_loop(load_scenario(ROOT / "scenarios" / name), target_fixes="camera"))


@pytest.mark.slow
def test_case4_on_its_own_cameras_covers_and_knows_where_the_target_is():
    s = _camera("case4.toml")
    t = s["targets"]["tgt1"]
    assert s["coverage"] >= 0.93 and s["overlap"] <= 0.05
    assert t["estimate_err_m"]["p95"] <= 10.0 and t["consistency"] >= 0.85
    assert s["detections"]["made"] > 100 and t["first_detection_s"] is not None


@pytest.mark.slow
def test_a_target_that_turns_out_of_view_is_found_again():
    s = _camera("turn90_camera.toml")
    r = s["targets"]["tgt1"]["reacquire_s"]
    assert s["coverage"] >= 0.75
    assert r["n"] >= 1 and r["unrecovered"] == 0 and r["median"] <= 20.0


@pytest.mark.slow
def test_launch_on_cameras_over_the_mesh_gives_the_runs_figures(tmp_path):
    run = _camera("case4_camera_lossy.toml")
    out = tmp_path / "launch.json"
    scenario = str(ROOT / "scenarios/case4_camera_lossy.toml")
    proc = subprocess.run([sys.executable, "-m", "cloverleaf.cli", "launch", scenario, "--target-fixes", "camera",
                           "--quiet", "--json", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    launched = json.loads(out.read_text())
    # The issue asks ±0.02 (lockstep). Launches used to differ from each other and from the run
    # (0.949-0.979 against 0.979): the mesh delivered some ticks before detections published
    # ahead of them (seqs 45 after 47), so an agent planned without them. A tick now says how
    # many fixes came before it and the agent waits for them: the launch is the run exactly.
    for key in ("coverage", "overlap"):
        assert launched[key] == run[key], key
    assert launched["targets"]["tgt1"]["consistency"] == run["targets"]["tgt1"]["consistency"]
    assert launched["targets"]["tgt1"]["consistency"] >= 0.80  # 30 % of the detections lost
    assert launched["detections"]["lost"] > 0
