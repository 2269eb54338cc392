"""Planner settings a scenario leaves unset are chosen from it; an explicit one always wins."""

import tomllib

import pytest

from cloverleaf.coordinator import scheme_names
from cloverleaf.kernel.planner_choice import choose
from cloverleaf.kernel.scenario import ScenarioError, load_scenario, parse_scenario

STALL = [11.176]
CALM = (0.0, 0.0)
WIND_20KT = (-7.2755, -7.2755)


def vehicles(n):
    return "".join(f'[[vehicles]]\nid = "uav{k}"\n'
                   f'initial = {{ north_m = {100 * k}.0, east_m = 0.0, speed_m_s = 20.0 }}\n' for k in range(n))


def parse(text):
    return parse_scenario(tomllib.loads(text), "t.toml", scheme_names())


def scenario(n_uav, planner="", wind=CALM, target=""):
    return parse(f'duration_s = 10.0\n[wind]\nnorth_m_s = {wind[0]}\neast_m_s = {wind[1]}\n{planner}\n'
                 f'{vehicles(n_uav)}[[targets]]\nid = "tgt1"\n{target}')


def test_calm_air_and_a_lone_aircraft_keep_the_paper_settings():
    c = choose(frozenset(), CALM, STALL, 1, [(0.0, 0.0)])
    assert (c["horizon_s"].value, c["samples_per_segment"].value) == (20.0, 2)


def test_wind_lengthens_the_horizon_and_says_why():
    c = choose(frozenset(), WIND_20KT, STALL, 1, [(0.0, 0.0)])
    assert c["horizon_s"].value == 30.0 and "wind 10.3 m/s is 0.92 of stall speed" in c["horizon_s"].why


def test_three_on_a_fast_target_plan_further_ahead_two_do_not():
    assert choose(frozenset(), CALM, STALL * 3, 3, [(9.0, 0.0)])["horizon_s"].value == 30.0
    assert choose(frozenset(), CALM, STALL * 2, 2, [(9.0, 0.0)])["horizon_s"].value == 20.0
    assert choose(frozenset(), CALM, STALL * 3, 3, [(0.0, 0.0)])["horizon_s"].value == 20.0


def test_a_team_samples_finer_and_a_crowd_finer_still():
    assert choose(frozenset(), CALM, STALL * 2, 2, [(0.0, 0.0)])["samples_per_segment"].value == 4
    assert choose(frozenset(), CALM, STALL * 2, 2, [(0.0, 0.0), (0.0, 5.0)])["samples_per_segment"].value == 4
    assert choose(frozenset(), CALM, STALL * 3, 3, [(0.0, 0.0)])["samples_per_segment"].value == 8


def test_the_loader_tells_unset_from_set_to_the_default():
    chosen = scenario(3, wind=WIND_20KT)
    assert chosen.planner.horizon_s == 30.0 and chosen.planner.samples_per_segment == 8
    assert set(chosen.planner_choices) == {"horizon_s", "samples_per_segment"}
    given = scenario(3, "[planner]\nhorizon_s = 20.0\nsamples_per_segment = 2\n", WIND_20KT)
    assert given.planner.horizon_s == 20.0 and given.planner.samples_per_segment == 2
    assert given.planner_choices == {}


def test_a_track_counts_at_its_fastest_leg():
    s = scenario(3, target="waypoints = [[0.0, 0.0], [0.0, 100.0], [0.0, 100.0]]\nspeed_m_s = 9.0\n")
    assert s.planner.horizon_s == 30.0 and "at 0.81 of stall" in s.planner_choices["horizon_s"].why


def test_a_replan_longer_than_the_chosen_horizon_is_still_refused():
    text = f'duration_s = 10.0\n[planner]\nreplan_s = 25.0\n{vehicles(1)}[[targets]]\nid = "tgt1"\n'
    with pytest.raises(ScenarioError, match=r"planner.replan_s: must be shorter than horizon_s \(20\)"):
        parse(text)


def test_the_paper_cases_keep_the_paper_settings(scenario_dir):
    """case 1, 2, 3 and 5 by the rule; case 4 and two_targets set Simpson's 2 in their files."""
    for case, horizon, samples in (("case1", 20.0, 2), ("case2", 20.0, 2), ("case4", 20.0, 2), ("case5", 30.0, 2),
                                   ("two_targets", 20.0, 2)):
        s = load_scenario(scenario_dir / f"{case}.toml", scheme_names())
        assert (s.planner.horizon_s, s.planner.samples_per_segment) == (horizon, samples), case


@pytest.mark.slow
def test_case4_wind_without_its_planner_table_hands_over(scenario_dir):
    """The issue's user: case4_wind's file with no [planner] table gets the wind settings chosen."""
    from cloverleaf.closed_loop import run_closed_loop
    from cloverleaf.sim.reporting.summary import summarize

    data = tomllib.loads((scenario_dir / "case4_wind.toml").read_text())
    del data["planner"]
    s = parse_scenario(data, "case4_wind_no_planner.toml", scheme_names())
    assert set(s.planner_choices) == {"horizon_s", "samples_per_segment"}
    out = summarize(run_closed_loop(s))
    assert out["planner_choices"]["horizon_s"]["value"] == 30.0
    assert out["coverage"] >= 0.98 and out["overlap"] <= 0.05


def test_the_chosen_settings_are_logged_once_per_command(scenario_dir, caplog):
    """`launch` reads its scenario twice (its size check, then the launch): one set of lines."""
    from cloverleaf.process_entry import scenario_of

    with caplog.at_level("INFO", logger="cloverleaf"):
        scenario_of(str(scenario_dir / "case4.toml"), None, announce=False)
        assert not [r for r in caplog.records if "not set in the file" in r.getMessage()]
        scenario_of(str(scenario_dir / "case4.toml"), None)
    said = [r.getMessage() for r in caplog.records if "not set in the file" in r.getMessage()]
    assert said == ["case4: planner horizon_s = 20 (not set in the file: "
                    "wind 0.0 m/s is 0.00 of stall speed (below 0.5))"]
