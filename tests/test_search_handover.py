"""The search's own spacing per aircraft and the hand-over from search to tracking (issue 28)."""

import math
from dataclasses import replace

import numpy as np

from cloverleaf.agents.planner import PlanResult
from cloverleaf.agents.runtime import PlanningAgent
from cloverleaf.agents.targets import TargetBook
from cloverleaf.kernel.eventlog import EventLog
from cloverleaf.kernel.models import Camera
from cloverleaf.kernel.plan import Plan
from cloverleaf.kernel.scenario import parse_scenario
from cloverleaf.kernel.search import SearchSettings, TargetStart, camera_filter, spiral_arm, team_search
from cloverleaf.kernel.stats import SolveStats
from cloverleaf.kernel.target_filter import UNKNOWN_VELOCITY, FilterSettings, Fix


def test_spiral_arms_lie_the_mean_of_their_spacings_apart():
    s = SearchSettings(spacings_m=(70.0, 90.0, 110.0), interleave=True)
    arms = [spiral_arm(i, 3, s) for i in range(3)]
    k = arms[0][0]
    assert math.isclose(2 * math.pi * k, 270.0)  # one turn of every arm: the sum of the strips
    gaps = [k * (arms[i + 1][1] - arms[i][1]) for i in range(2)]
    assert np.allclose(gaps, [80.0, 100.0])
    assert math.isclose(2 * math.pi * k - k * arms[2][1], 90.0)  # the last arm to the first, round the turn
    even = [spiral_arm(i, 2, SearchSettings(interleave=True)) for i in range(2)]  # no spacings: phased evenly
    assert np.allclose(even, [(140.0 / (2 * math.pi), 0.0), (140.0 / (2 * math.pi), math.pi)])
    own = [spiral_arm(i, 3, SearchSettings(spacings_m=(70.0, 90.0, 110.0))) for i in range(3)]  # not interleaved
    assert np.allclose([2 * math.pi * k for k, _ in own], [70.0, 90.0, 110.0])  # each covers the disc alone
    assert np.allclose([p for _, p in own], [0.0, 2 * math.pi / 3, 4 * math.pi / 3])


def test_each_aircraft_sweeps_a_strip_as_wide_as_its_footprint():
    vehicles = [{"id": f"uav{k}", "alt_m": alt, "initial": {"north_m": 0.0, "east_m": 100.0 * k,
                                                            "speed_m_s": 20.0, "heading_deg": 0.0}}
                for k, alt in enumerate((91.44, 182.88))]
    sc = parse_scenario({"name": "t", "duration_s": 10.0, "vehicles": vehicles,
                         "targets": [{"id": "tgt1"}]}, "t")
    s = team_search(SearchSettings(spacing_m=70.0), sc)
    assert np.allclose(s.spacings_m, (70.0, 140.0))
    assert team_search(replace(s, spacings_m=(1.0, 2.0)), sc).spacings_m == (1.0, 2.0)  # given: kept


def test_the_book_says_when_a_search_hands_over_to_tracking():
    book = TargetBook("uav1", ["tgt1"], camera_filter(FilterSettings()), EventLog(None, "t"),
                      [TargetStart(id="tgt1", north_m=0.0, east_m=0.0, radius_m=300.0)], SearchSettings())
    book.plan_tracks(10.0, 0, 2)
    assert not book.handed_over(10.0)  # searching
    book.add("tgt1", Fix(t_s=10.5, pos_ne_m=(120.0, -40.0), sigma_m=3.0, vel_sigma_m_s=UNKNOWN_VELOCITY), 10.5)
    book.plan_tracks(12.0, 0, 2)
    assert book.handed_over(12.0)
    book.plan_tracks(14.0, 0, 2)
    assert not book.handed_over(14.0)  # tracking on: the last plan is a guess for this aim again


class _Planner:
    """Answers a warm start with `warm_cost`, a cold one with `cold_cost`."""

    def __init__(self, warm_cost: float, cold_cost: float) -> None:
        self.costs, self.calls = {True: warm_cost, False: cold_cost}, []

    def solve(self, x0, t0_s, tracks, wind_ne, peers, warm=None, pull=None, limits=None):
        self.calls.append(warm is not None)
        t = np.array([t0_s, t0_s + 20.0])
        plan = Plan(t, np.zeros((2, 4)), np.zeros((2, 2)), (0.0, 0.0), 91.44, Camera())
        return PlanResult(True, "ok", self.costs[warm is not None], 5, 0.01, plan, 0.0)


def _agent(warm_cost: float, cold_cost: float) -> PlanningAgent:
    """An agent whose planner is `_Planner` (no NLP is built)."""
    agent = PlanningAgent.__new__(PlanningAgent)
    agent.vehicle_id, agent.cfg, agent.replan_s, agent.limits = "uav1", None, 2.0, None
    agent.planner = _Planner(warm_cost, cold_cost)
    agent.last_good, agent.last_result, agent.consecutive_failures, agent.loitering = None, None, 0, False
    agent.stats = SolveStats()
    return agent


def test_at_a_hand_over_the_agent_also_starts_cold_and_keeps_the_cheaper_plan():
    agent = _agent(warm_cost=5.0, cold_cost=3.0)
    x0 = np.array([0.0, 0.0, 20.0, 0.0])
    agent.replan(x0, 0.0, [], np.zeros(2))
    assert agent.planner.calls == [False]  # nothing to warm-start from
    agent.replan(x0, 2.0, [], np.zeros(2))
    assert agent.planner.calls[1:] == [True]  # tracking on: warm only
    agent.replan(x0, 4.0, [], np.zeros(2), fresh=True)
    assert agent.planner.calls[2:] == [True, False] and agent.last_result.cost == 3.0
    assert math.isclose(agent.stats.solve_times_s[-1], 0.02)  # both solves are the replan's time
    agent.planner.costs[False] = 9.0
    agent.replan(x0, 6.0, [], np.zeros(2), fresh=True)
    assert agent.last_result.cost == 5.0  # the warm start was cheaper: kept
