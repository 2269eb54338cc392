"""Scenario files: the shipped cases load; bad files name the field and the problem."""

import math
import os
import tomllib

import pytest

from cloverleaf.coordinator import scheme_names
from cloverleaf.kernel.scenario import ScenarioError, load_scenario, parse_scenario

CASES = ["case1", "case2", "case3", "case4", "case5"]


@pytest.mark.parametrize("case", CASES)
def test_shipped_cases_load(scenario_dir, case):
    s = load_scenario(scenario_dir / f"{case}.toml")
    assert s.name == case
    assert [v.id for v in s.vehicles] == [f"uav{i + 1}" for i in range(len(s.vehicles))]
    assert [t.id for t in s.targets] == ["tgt1"]
    assert s.step_s <= 0.1


def test_case_specifics(scenario_dir):
    c4 = load_scenario(scenario_dir / "case4.toml")
    assert [v.alt_m for v in c4.vehicles] == [91.44, 121.92]
    assert c4.vehicles[1].heading_rad == pytest.approx(math.radians(-45))
    c5 = load_scenario(scenario_dir / "case5.toml")
    assert c5.wind_ne_m_s == (0.0, 7.717) and c5.planner.horizon_s == 30.0 and c5.planner.segments == 10
    c3 = load_scenario(scenario_dir / "case3.toml")
    assert c3.planner_config("uav1").midpoint_speed_limits  # it flies at stall
    t = c3.targets[0]
    assert math.hypot(t.vel_north_m_s, t.vel_east_m_s) == pytest.approx(9.906, abs=1e-3)


BASE = """
duration_s = 10.0
[[vehicles]]
id = "uav1"
initial = { north_m = 0.0, east_m = 0.0, speed_m_s = 20.0 }
[[targets]]
id = "tgt1"
"""


def parse(text):
    return parse_scenario(tomllib.loads(text), "bad.toml", scheme_names())


def test_base_parses():
    assert parse(BASE).vehicles[0].speed_m_s == 20.0


@pytest.mark.parametrize(
    "text, field, problem",
    [
        (BASE.replace("duration_s = 10.0", 'duration_s = "long"'), "duration_s", "must be a number"),
        (BASE.replace("duration_s = 10.0", ""), "duration_s", "is required"),
        (BASE.replace("speed_m_s = 20.0", "speed_m_s = 40.0"), "vehicles[0].initial.speed_m_s", "within"),
        (BASE.replace('id = "uav1"', 'id = "uav1"\nalt_m = -5'), "vehicles[0].alt_m", "> 0"),
        (BASE.replace('id = "uav1"', 'id = "uav1"\ncolour = "red"'), "vehicles[0].colour", "unknown key"),
        # ids name log files and Zenoh keys: no path separators, no wildcards
        (BASE.replace('id = "uav1"', 'id = "../../etc/passwd"'), "vehicles[0].id", "[A-Za-z0-9_-]"),
        (BASE.replace('id = "uav1"', 'id = "uav/*"'), "vehicles[0].id", "[A-Za-z0-9_-]"),
        (BASE.replace('id = "tgt1"', 'id = "t**"'), "targets[0].id", "[A-Za-z0-9_-]"),
        (BASE + "[planner]\nscheme = 'anarchy'\n", "planner.scheme", "must be one of"),
        (BASE + "[planner]\nsegments = 1\n", "planner.segments", "within"),
        (BASE + "[planner]\nreplan_s = 30.0\n", "planner.replan_s", "shorter than horizon_s"),
        (BASE + "[sim]\nstep_s = 0.5\n", "sim.step_s", "within"),
        (BASE.replace("[[targets]]\nid = \"tgt1\"", ""), "targets", "non-empty array"),
        (BASE + '[[vehicles]]\nid = "uav1"\ninitial = { north_m = 0.0, east_m = 0.0, speed_m_s = 20.0 }\n',
         "vehicles", "duplicate id"),
        (BASE.replace('id = "uav1"', 'id = "uav1"\nlimits = { bank_max_deg = 80 }'),
         "vehicles[0].limits.bank_max_deg", "within"),
        (BASE.replace("speed_m_s = 20.0", "speed_m_s = nan"), "vehicles[0].initial.speed_m_s", "finite"),
        (BASE + "[planner]\nmidpoint_speed_limits = 1\n", "planner.midpoint_speed_limits", "true or false"),
        (BASE + "[planner]\nsamples_per_segment = 3\n", "planner.samples_per_segment", "must be even"),
        (BASE + "[planner]\nsamples_per_segment = 40\n", "planner.samples_per_segment", "within"),
    ],
)
def test_bad_file_names_field_and_problem(text, field, problem):
    with pytest.raises(ScenarioError) as err:
        parse(text)
    msg = str(err.value)
    assert msg.startswith("bad.toml: ")
    assert field in msg and problem in msg


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.toml")
    bad = tmp_path / "broken.toml"
    bad.write_text("duration_s = = 3")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)


def test_a_file_that_is_not_utf8_is_a_scenario_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ScenarioError, match="not a UTF-8 text file"):
        load_scenario(bad)


def test_a_directory_or_an_unreadable_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="is a directory"):
        load_scenario(tmp_path)
    locked = tmp_path / "locked.toml"
    locked.write_text("duration_s = 1")
    locked.chmod(0)
    try:
        if os.access(locked, os.R_OK):  # root reads anything: nothing to test here
            pytest.skip("running as root: a mode-0 file is still readable")
        with pytest.raises(ScenarioError, match="cannot be read"):
            load_scenario(locked)
    finally:
        locked.chmod(0o644)
