"""Who watches which target (coordinator.assignment) and the one-peer overlap scaling."""

import math

import numpy as np
import pytest

from cloverleaf.agents.planner import holdability
from cloverleaf.coordinator.assignment import (
    Aircraft,
    TargetAssigner,
    assign_targets,
    intercept_time_s,
    lone_coverage,
    pull_weights,
)
from cloverleaf.kernel.plan import Plan, TargetTrack

A, B = TargetTrack((0.0, 0.0), (0.0, 0.0), 0.0), TargetTrack((0.0, 800.0), (0.0, 0.0), 0.0)


def test_intercept_time_closed_forms():
    assert intercept_time_s((0.0, 0.0), 20.0, TargetTrack((100.0, 0.0), (0.0, 0.0), 0.0), 0.0) == pytest.approx(5.0)
    # a target running away at 10 m/s from 100 m: 100 / (20 - 10)
    assert intercept_time_s((0.0, 0.0), 20.0, TargetTrack((100.0, 0.0), (10.0, 0.0), 0.0), 0.0) == pytest.approx(10.0)
    # coming head-on: 100 / (20 + 10)
    assert intercept_time_s((0.0, 0.0), 20.0, TargetTrack((100.0, 0.0), (-10.0, 0.0), 0.0), 0.0) == pytest.approx(
        100.0 / 30.0)
    assert intercept_time_s((0.0, 0.0), 10.0, TargetTrack((100.0, 0.0), (20.0, 0.0), 0.0), 0.0) > 1e5  # outran


def test_the_team_splits_instead_of_meeting_in_the_middle():
    ac = {f"u{i}": Aircraft((0.0, e), 26.8) for i, e in enumerate((-300.0, -100.0, 500.0, 900.0))}
    got = assign_targets(ac, [A, B], 0.0)
    assert sorted(got.values()) == [0, 0, 1, 1]
    assert got["u0"] == got["u1"] == 0 and got["u2"] == got["u3"] == 1


def test_a_lone_target_gets_the_widest_footprint():
    # three aircraft near A, none near B: one must go; the highest (widest image) holds B alone best
    ac = {"low": Aircraft((0.0, 100.0), 26.8, 90.8), "mid": Aircraft((0.0, 120.0), 26.8, 121.0),
          "high": Aircraft((0.0, 140.0), 26.8, 151.3)}
    got = assign_targets(ac, [A, B], 0.0)
    assert got["high"] == 1 and got["low"] == got["mid"] == 0
    assert lone_coverage(90.8) == pytest.approx(0.5) and lone_coverage(151.3) > 0.6


def test_hysteresis_keeps_the_assignment_against_a_small_gain():
    ac = {"u1": Aircraft((0.0, 390.0), 26.8), "u2": Aircraft((0.0, 420.0), 26.8)}
    fresh = assign_targets(ac, [A, B], 0.0)
    swapped = {a: 1 - j for a, j in fresh.items()}
    assert assign_targets(ac, [A, B], 0.0, previous=swapped) == swapped  # 2 s of flying is not worth a swap
    far = {"u1": Aircraft((0.0, -600.0), 26.8), "u2": Aircraft((0.0, 1400.0), 26.8)}
    assert assign_targets(far, [A, B], 0.0, previous={"u1": 1, "u2": 0}) == {"u1": 0, "u2": 1}


def straight(north, east, t0=0.0):
    t = t0 + np.array([0.0, 20.0])
    return Plan(t, np.array([[north, east, 20.0, 0.0], [north + 400.0, east, 20.0, 0.0]]), np.zeros((2, 2)),
                (0.0, 0.0), 100.0)


def test_a_lost_aircraft_drops_out_and_its_target_is_taken_over():
    starts = {"u1": (0.0, -100.0), "u2": (0.0, 100.0), "u3": (0.0, 700.0), "u4": (0.0, 900.0)}
    assigner = TargetAssigner(starts, dict.fromkeys(starts, 26.8), dict.fromkeys(starts, 90.8))
    first = assigner.update(0.0, {}, [A, B])
    assert first["u3"] == first["u4"] == 1
    plans = {a: straight(0.0, e) for a, (_, e) in starts.items()}
    after = assigner.update(2.0, plans, [A, B], members=["u1", "u2", "u3"])  # u4 is gone
    assert set(after) == {"u1", "u2", "u3"} and after["u3"] == 1


def test_a_target_that_speeds_off_is_left_to_who_can_catch_it():
    fast = TargetTrack((0.0, 800.0), (0.0, 25.0), 0.0)  # away from the team at 25 m/s
    ac = {"slow": Aircraft((0.0, 600.0), 15.0), "quick": Aircraft((0.0, 0.0), 26.8)}
    assert assign_targets(ac, [A, fast], 0.0) == {"slow": 0, "quick": 1}


def test_pull_weights():
    assert pull_weights(1, 3) == (0.0, 1.0, 0.0) and pull_weights(None, 2) == (1.0, 1.0)


def test_holdability_is_zero_in_calm_air_over_a_stationary_target():
    assert holdability([A], np.zeros(2), 11.176) == 0.0
    assert holdability([A], np.array([0.0, 10.289]), 11.176) == pytest.approx((10.289 / 11.176) ** 2)
    fast = TargetTrack((0.0, 0.0), (18.0, 0.0), 0.0)
    assert holdability([fast], np.zeros(2), 11.176) == 1.0
    assert math.isclose(holdability([], np.zeros(2), 11.176), 0.0)


def test_a_gimballed_lone_watcher_is_worth_a_whole_target():
    from cloverleaf.coordinator.assignment import gimbal_lone_coverage

    assert gimbal_lone_coverage(500.0, 22.0) == 1.0  # its tightest orbit inside the reach: held all the time
    assert gimbal_lone_coverage(0.0, 22.0) == 0.0  # out of resolution at its height
    assert 0.5 < gimbal_lone_coverage(60.0, 120.0) < 1.0  # a reach narrower than the orbit: passes only
    # three aircraft near A, none near B: the gimballed one, worth 1 alone, holds B even from the back
    ac = {"g": Aircraft((0.0, 100.0), 26.8, 90.8, lone=1.0), "mid": Aircraft((0.0, 120.0), 26.8, 121.0),
          "high": Aircraft((0.0, 140.0), 26.8, 151.3)}
    got = assign_targets(ac, [A, B], 0.0)
    assert got["g"] == 1 and got["mid"] == got["high"] == 0


def test_team_assigner_gives_gimbals_their_worth(scenario_dir):
    from cloverleaf.coordinator.assignment import team_assigner
    from cloverleaf.kernel.scenario import load_scenario

    gim = team_assigner(load_scenario(scenario_dir / "three_uav_two_targets_gimbal.toml"))
    assert gim.lone == dict.fromkeys(("uav1", "uav2", "uav3"), 1.0)
    assert team_assigner(load_scenario(scenario_dir / "three_uav_two_targets.toml")).lone == {}
