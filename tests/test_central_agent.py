"""The central scheme's agent follows the one agent's fallback rule (`agents.runtime`):
the last good plans while they cover the next replan period, a cold start after a
failure, a safe loiter when nothing flyable is left, the unconverged iterate otherwise."""

import numpy as np
import pytest

from cloverleaf.agents.central import JointResult
from cloverleaf.agents.runtime import CentralAgent, loiter_plan
from cloverleaf.kernel.scenario import load_scenario

HORIZON = np.arange(0.0, 10.01, 1.0)  # each stub plan covers 10 s from its start


class StubJointPlanner:
    """Answers each solve with the next scripted outcome: (success, max defect)."""

    def __init__(self, cfgs, outcomes):
        self.cfgs, self.outcomes, self.warm = cfgs, list(outcomes), []

    def solve(self, x0s, t0_s, tracks, wind_ne, warm=None):
        self.warm.append(warm)
        ok, defect = self.outcomes.pop(0)
        plans = {vid: loiter_plan(x0, t0_s, HORIZON, wind_ne, self.cfgs[vid], bank_rad=0.0) for vid, x0 in x0s.items()}
        return JointResult(ok, "Solve_Succeeded" if ok else "Maximum_Iterations_Exceeded", 0.0, 7, 0.01, plans, defect)


@pytest.fixture
def central(scenario_dir):
    s = load_scenario(scenario_dir / "case4.toml")
    cfgs = {v.id: s.planner_config(v.id) for v in s.vehicles}
    x0s = {v.id: v.initial_state() for v in s.vehicles}
    return cfgs, x0s


def test_central_agent_falls_back_loiters_and_recovers(central):
    cfgs, x0s = central
    outcomes = [(True, 0.0), (False, 1e-3), (False, 1e-3), (False, 1e-3), (True, 0.0), (False, 1e-3), (False, 1e-3)]
    stub = StubJointPlanner(cfgs, outcomes)
    agent = CentralAgent(cfgs, replan_s=2.0, planner=stub)
    wind = np.zeros(2)

    good = agent.replan(x0s, 0.0, [], wind)
    assert agent.replan(x0s, 2.0, [], wind) is good  # failed: the last good plans still cover 2..4 s
    assert agent.replan(x0s, 4.0, [], wind) is good
    assert stub.warm[1] is good and stub.warm[2] is None  # after a failure the solve starts cold
    # a third failure in a row and the last good plans end at 10 s < 11 s: every aircraft loiters
    loiter = agent.replan(x0s, 9.0, [], wind)
    assert agent.loitering and set(loiter) == set(cfgs)
    for vid, p in loiter.items():
        assert p.start_s == 9.0 and np.all(p.controls[:, 1] > 0.0)  # a steady turn, not the failed iterate
        assert p.states[0, 2] >= cfgs[vid].limits.speed_min_m_s
    fresh = agent.replan(x0s, 11.0, [], wind)
    assert not agent.loitering and fresh is not good
    assert agent.replan(x0s, 13.0, [], wind) is fresh  # fresh covers 13..15 s
    # one failure after another, nothing covers 30..32 s, the iterate is nearly flyable: it flies
    iterate = agent.replan(x0s, 30.0, [], wind)
    assert not agent.loitering and iterate is not fresh and iterate["uav1"].start_s == 30.0
    st = agent.stats
    assert (st.replans, st.failed_solves, st.fallbacks, st.safe_loiters, st.unconverged) == (7, 5, 3, 1, 1)
    assert len(st.solve_times_s) == len(st.iterations) == 7


def test_central_agent_loiters_at_once_when_the_iterate_is_unusable(central):
    cfgs, x0s = central
    stub = StubJointPlanner(cfgs, [(False, float("inf"))])
    agent = CentralAgent(cfgs, replan_s=2.0, planner=stub)
    plans = agent.replan(x0s, 0.0, [], np.zeros(2))
    assert agent.loitering and agent.stats.safe_loiters == 1 and agent.stats.unconverged == 0
    assert all(np.all(np.isfinite(p.states)) for p in plans.values())
