"""Missions nobody can wait for are said so before they start."""

import dataclasses

from cloverleaf.coordinator import scheme_names
from cloverleaf.kernel.mission_size import mission_size, size_problem
from cloverleaf.kernel.scenario import load_scenario


def test_the_paper_cases_are_ordinary(scenario_dir):
    for case in ("case1", "case2", "case3", "case4", "case5", "eight_uav"):
        s = load_scenario(scenario_dir / f"{case}.toml", scheme_names())
        assert size_problem(s) == ("", False), case
        assert size_problem(s, "realtime", 5.0) == ("", False), case


def test_a_day_at_a_millisecond_step_is_refused(scenario_dir):
    s = load_scenario(scenario_dir / "case4.toml", scheme_names())
    day = dataclasses.replace(s, duration_s=86_400.0, step_s=0.001)
    text, refuse = size_problem(day)
    assert refuse and "1.73e+08 vehicle-steps" in text and " h of wall time" in text


def test_a_thousand_aircraft_are_refused_and_cannot_run_in_real_time(scenario_dir):
    s = load_scenario(scenario_dir / "case4.toml", scheme_names())
    many = dataclasses.replace(s, vehicles=tuple(dataclasses.replace(s.vehicles[0], id=f"u{i}") for i in range(1000)))
    assert size_problem(many)[1]
    text, refuse = size_problem(many, "realtime")
    assert refuse and "cannot keep up" in text
    assert mission_size(many).lockstep_wall_s > 1000 * mission_size(s).lockstep_wall_s


def test_a_long_mission_is_warned_about_not_refused(scenario_dir):
    s = load_scenario(scenario_dir / "case4.toml", scheme_names())
    text, refuse = size_problem(dataclasses.replace(s, duration_s=86_400.0))
    assert text and not refuse and "wall time" in text


def test_the_cli_refuses_a_day_at_a_millisecond_step_unless_insisted(scenario_dir, tmp_path):
    import subprocess
    import sys

    text = (scenario_dir / "case4.toml").read_text().replace("duration_s = 100.0", "duration_s = 86400.0")
    text = text.replace("[planner]", "[sim]\nstep_s = 0.001\n\n[planner]", 1)
    day = tmp_path / "day.toml"
    day.write_text(text)
    for cmd in ("run", "launch"):
        out = subprocess.run([sys.executable, "-m", "cloverleaf.cli", cmd, str(day), "--quiet"], capture_output=True,
                             text=True, timeout=120)
        assert out.returncode == 2, out.stderr[-2000:]
        assert "vehicle-steps" in out.stderr and "--insist flies it anyway" in out.stderr
