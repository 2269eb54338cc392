"""Faults of the machine itself, with real processes: a full disk under the logs never
stops planning or flying."""

import json
import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "cloverleaf.cli"]


@pytest.mark.slow
def test_a_full_disk_under_the_logs_stops_nobody(tmp_path, scenario_dir):
    logs = tmp_path / "logs"
    logs.mkdir()
    for name in ("sim", "uav1", "uav2"):  # every run log on a device that is always full
        (logs / f"{name}.jsonl").symlink_to("/dev/full")
    out = subprocess.run([*CLI, "launch", str(scenario_dir / "case4.toml"), "--quiet", "--log-dir", str(logs),
                          "--json", str(tmp_path / "s.json"), "--child-log-level", "warning"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["coverage"] == pytest.approx(0.988, abs=0.02) and summary["failed_solves"] == 0
    assert out.stderr.count("cannot write the run log") == 3  # once per process, not once per record
