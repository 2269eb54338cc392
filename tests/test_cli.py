"""The command line, run as a user would: a real subprocess."""

import json
import subprocess
import sys

import pytest

KEYS = {"scenario", "coverage", "overlap", "first_sight_s", "max_range_m", "replans", "failed_solves",
        "solve_ms", "wall_s", "per_vehicle"}


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "cloverleaf.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_help_lists_commands():
    out = cli("--help")
    assert out.returncode == 0 and "run" in out.stdout and "target" in out.stdout


def test_version():
    from importlib.metadata import version

    out = cli("--version")
    assert out.returncode == 0 and out.stdout.strip() == f"cloverleaf {version('cloverleaf')}"


def test_a_bad_mission_start_and_a_bad_track_file_are_named(tmp_path, scenario_dir):
    out = cli("target", str(scenario_dir / "case4.toml"), "--detections", "--mission-start", "noon", "--mode", "peer")
    assert out.returncode == 2 and "--mission-start: not a UTC time: 'noon'" in out.stderr
    bad = tmp_path / "t.toml"
    bad.write_text('duration_s = 10\n[[vehicles]]\nid = "uav1"\ninitial = { north_m = 0, east_m = 0, speed_m_s = 20 }\n'
                   '[[targets]]\nid = "t"\ntrack_file = "missing.csv"\n')
    out = cli("run", str(bad))
    assert out.returncode == 2 and "missing.csv: no such track file" in out.stderr


def test_bad_scenario_is_a_clear_error_and_nothing_runs(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('duration_s = 10\n[[vehicles]]\nid = "uav1"\ninitial = { north_m = 0, east_m = 0, speed_m_s = 99 }\n'
                   '[[targets]]\nid = "t"\n')
    out = cli("run", str(bad), "--json", str(tmp_path / "o.json"))
    assert out.returncode == 2
    assert "vehicles[0].initial.speed_m_s" in out.stderr
    assert not (tmp_path / "o.json").exists()


@pytest.mark.slow
def test_run_writes_json_and_plot(scenario_dir, tmp_path):
    js, png = tmp_path / "case1.json", tmp_path / "case1.png"
    out = cli("run", str(scenario_dir / "case1.toml"), "--json", str(js), "--plot", str(png), "--quiet")
    assert out.returncode == 0, out.stderr
    data = json.loads(js.read_text())
    assert set(data) >= KEYS
    assert set(data["solve_ms"]) == {"median", "p95", "max"}
    assert data["per_vehicle"]["uav1"]["replans"] == 25
    assert png.stat().st_size > 10_000
    assert "coverage" in out.stdout


def test_hostile_names_are_refused_before_anything_runs(tmp_path, scenario_dir):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe\x00garbage")
    out = cli("run", str(bad))
    assert out.returncode == 2 and "UTF-8" in out.stderr and "Traceback" not in out.stderr
    out = cli("agent", "--id", "uav1", "--mission", "m/*", str(scenario_dir / "case4.toml"))
    assert out.returncode == 2 and "mission name" in out.stderr
    out = cli("run", str(tmp_path))  # a directory
    assert out.returncode == 2 and "is a directory" in out.stderr
    out = cli("certs", str(tmp_path / "pki"), "--agents", "uav1,../../x")
    assert out.returncode == 2 and "--agents" in out.stderr and not (tmp_path / "pki").exists()


def test_prepare_builds_every_planner_of_a_scenario(scenario_dir):
    out = cli("prepare", str(scenario_dir / "case4.toml"))
    assert out.returncode == 0, out.stderr
    assert "2 planner(s) ready" in out.stdout
