"""The per-agent NLP: cold and warm solves, result objects, fallbacks, peer slots."""

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from cloverleaf.agents.planner import Planner
from cloverleaf.agents.runtime import PlanningAgent
from cloverleaf.agents.transcription import transcribe
from cloverleaf.kernel.collocation import segment_defect
from cloverleaf.kernel.config import PlannerConfig
from cloverleaf.kernel.models import aircraft_rhs, target_in_view_cost
from cloverleaf.kernel.plan import Plan, TargetTrack

STATIONARY = [TargetTrack((0.0, 0.0), (0.0, 0.0), 0.0)]


@pytest.fixture(scope="module")
def planner():
    return Planner(PlannerConfig(n_peer_slots=2))


def test_cold_start_succeeds_from_random_states(planner):
    rng = np.random.default_rng(42)
    for _ in range(8):
        x0 = np.array([*rng.uniform(-800, 800, 2), rng.uniform(12, 26), rng.uniform(-math.pi, math.pi)])
        res = planner.solve(x0, 0.0, STATIONARY, np.zeros(2))
        assert res.success, res.status
        assert res.max_defect < 1e-3  # m/s and rad/s residuals of the dynamics
        assert res.plan.states[0] == pytest.approx(x0)
        lim = planner.cfg.limits
        assert np.all(res.plan.states[:, 2] >= lim.speed_min_m_s - 1e-6)
        assert np.all(np.abs(res.plan.controls[:, 1]) <= lim.bank_max_rad + 1e-6)


def test_solution_defects_match_the_transcription(planner):
    res = planner.solve(np.array([-300.0, 100.0, 20.0, 0.5]), 0.0, STATIONARY, np.zeros(2))
    p = res.plan
    seg = p.t_s[1] - p.t_s[0]
    rhs = lambda x, u: aircraft_rhs(x, u, np.zeros(2))  # noqa: E731
    d = [segment_defect(rhs, p.states[i], p.states[i + 1], p.controls[i], p.controls[i + 1], seg)
         for i in range(len(p.t_s) - 1)]
    assert np.max(np.abs(d)) < 1e-3


def test_warm_start_reuses_previous_plan(planner):
    x0 = np.array([-100.0, -50.0, 15.0, 0.6])
    first = planner.solve(x0, 0.0, STATIONARY, np.zeros(2))
    x2 = first.plan.sample(2.0)[0][:, 0]
    second = planner.solve(x2, 2.0, STATIONARY, np.zeros(2), warm=first.plan)
    assert second.success
    assert second.plan.start_s == 2.0
    assert second.iterations <= max(first.iterations, 30)


def test_plan_that_flies_over_sees_the_target(planner):
    # Heading straight at the target from 200 m: the plan must pass with it in view.
    res = planner.solve(np.array([-200.0, 0.0, 15.0, 0.0]), 0.0, STATIONARY, np.zeros(2))
    t = np.linspace(0, 20, 201)
    x, u = res.plan.sample(t)
    views = target_in_view_cost(x, u[1], planner.cfg.alt_m, np.zeros((2, t.size)), planner.cfg.camera) < 1
    assert views.mean() > 0.2


def test_non_finite_state_is_a_failed_result_not_an_exception(planner):
    res = planner.solve(np.array([np.nan, 0.0, 20.0, 0.0]), 0.0, STATIONARY, np.zeros(2))
    assert not res.success
    assert isinstance(res.status, str)


def test_too_many_peers_is_refused(planner):
    res = planner.solve(np.array([0.0, 0.0, 20.0, 0.0]), 0.0, STATIONARY, np.zeros(2))
    with pytest.raises(ValueError, match="peer slots"):
        planner.peer_profile(0.0, [res.plan] * 3, STATIONARY)


def test_peer_that_sees_the_target_lowers_the_incentive(planner):
    """With a peer watching the whole horizon, the own view term is worth nothing."""
    x0 = np.array([-150.0, 0.0, 15.0, 0.0])
    alone = planner.solve(x0, 0.0, STATIONARY, np.zeros(2))
    # a peer plan that hovers over the target seeing it (slow circle is impossible; use
    # a synthetic plan: level flight directly above the target, heading north, 0 speed
    # drift is not allowed, so instead mark the peer's profile directly)
    prof = planner.peer_profile(0.0, [], STATIONARY)
    assert np.all(prof <= 1.0) and np.all(prof > 0.95)  # two empty slots: soft minimum of 1s
    watcher = Plan(alone.plan.t_s, np.tile([0.0, 0.0, 11.2, 0.0], (11, 1)), np.zeros((11, 2)), (0.0, 0.0), 91.44)
    prof = planner.peer_profile(0.0, [watcher], STATIONARY)
    assert prof[0, 0] < 0.1
    helped = planner.solve(x0, 0.0, STATIONARY, np.zeros(2), peer_plans=[watcher])
    assert helped.success
    assert helped.cost < alone.cost


def test_agent_falls_back_to_last_good_plan():
    agent = PlanningAgent("uav1", PlannerConfig(), replan_s=2.0)
    x0 = np.array([-300.0, 0.0, 20.0, 0.0])
    good = agent.replan(x0, 0.0, STATIONARY, np.zeros(2))
    assert agent.stats.failed_solves == 0
    flown = agent.replan(np.array([np.nan, 0.0, 20.0, 0.0]), 2.0, STATIONARY, np.zeros(2))
    assert flown is good
    assert agent.stats.failed_solves == 1 and agent.stats.fallbacks == 1


def test_wall_time_budget_bounds_a_solve():
    tight = Planner(PlannerConfig(max_wall_s=0.001, max_iter=1000))
    res = tight.solve(np.array([-700.0, 600.0, 12.0, 2.0]), 0.0, STATIONARY, np.zeros(2))
    # the budget, not convergence or the iteration cap, ended it; and it says so
    assert res.status == "Maximum_WallTime_Exceeded" and not res.success
    assert res.iterations < 1000


def _midpoint_speeds(plan):
    t = 0.5 * (plan.t_s[:-1] + plan.t_s[1:])
    return plan.sample(t)[0][2]


def test_midpoint_speed_limits_keep_the_plan_above_stall():
    # Following a target slower than stall: without the midpoint rows the optimiser lets
    # the cubic speed dip below stall between nodes (it wants to be slower than it can).
    slow = [TargetTrack((30.0, 0.0), (9.0, 0.0), 0.0)]
    x0 = np.array([0.0, 0.0, 11.2, 0.0])
    loose = Planner(PlannerConfig(n_peer_slots=1))
    strict = Planner(PlannerConfig(n_peer_slots=1, midpoint_speed_limits=True))
    stall = strict.cfg.limits.speed_min_m_s
    res_loose = loose.solve(x0, 0.0, slow, np.zeros(2))
    res = strict.solve(x0, 0.0, slow, np.zeros(2))
    assert res_loose.success and res.success
    assert _midpoint_speeds(res_loose.plan).min() < stall - 0.05  # the defect this option exists for
    assert _midpoint_speeds(res.plan).min() >= stall - 1e-4
    assert len(strict.lbg) == len(loose.lbg) + strict.cfg.n_segments


def test_fine_quadrature_grid_is_the_plan_peers_reconstruct():
    """With 4 samples per segment the NLP integrates on the same cubic a peer samples."""
    cfg = PlannerConfig(n_peer_slots=2, samples_per_segment=4)
    fine = Planner(cfg)
    res = fine.solve(np.array([-300.0, 100.0, 20.0, 0.5]), 0.0, STATIONARY, np.zeros(2))
    assert res.success, res.status
    assert fine.peer_profile(0.0, [res.plan], STATIONARY).shape == (4 * cfg.n_segments + 1, 1)
    X, U = ca.SX.sym("X", 4, cfg.n_nodes), ca.SX.sym("U", 2, cfg.n_nodes)
    tr = transcribe(X, U, ca.DM.zeros(2), cfg.seg_s, cfg.samples_per_segment)
    grid = ca.Function("grid", [X, U], [ca.horzcat(*tr.grid_x), ca.horzcat(*tr.grid_u)])
    gx, gu = (np.asarray(a) for a in grid(res.plan.states.T, res.plan.controls.T))
    x, u = res.plan.sample(cfg.grid_offsets_s())
    np.testing.assert_allclose(gx, x, atol=1e-9)
    np.testing.assert_allclose(gu, u, atol=1e-12)
    assert len(tr.midpoints) == len(tr.defects) == cfg.n_segments


def test_an_unconverged_iterate_flown_is_counted():
    """No good plan to fall back on, a failed solve with a nearly feasible iterate: the agent
    flies the iterate and counts it (then a safe loiter once the iterate is no good)."""
    agent = PlanningAgent("uav1", PlannerConfig(max_wall_s=0.001, max_iter=1), replan_s=2.0)
    x0 = np.array([-300.0, 0.0, 20.0, 0.0])
    agent.replan(x0, 0.0, STATIONARY, np.zeros(2))
    res = agent.last_result
    assert res is not None and not res.success
    st = agent.stats
    assert st.failed_solves == 1 and st.fallbacks == 0
    assert st.unconverged + st.safe_loiters == 1  # which one depends on how feasible the iterate was
    assert st.unconverged == (1 if np.isfinite(res.max_defect) and res.max_defect <= 1e-2 else 0)


def test_the_overlap_weight_grows_with_holdability_for_any_team(planner):
    """One peer: overlap_pair * h (0 in calm air, case 4). Two or more: the flat weight in calm
    air (three_uav), the held one where it is larger (a strong wind, a target near stall)."""
    w = planner.cfg.weights
    marked = Planner.__new__(Planner)  # the same vehicle with a marker overlap weight, to find its slot
    marked.cfg = replace(planner.cfg, weights=replace(w, overlap=12345.0, overlap_pair=0.0))
    at = int(np.flatnonzero(marked._constants(2, 0.0) == 12345.0)[0])
    assert planner._constants(1, 0.0)[at] == 0.0
    assert planner._constants(1, 0.85)[at] == pytest.approx(w.overlap_pair * 0.85)
    assert planner._constants(2, 0.0)[at] == w.overlap
    assert planner._constants(2, 0.1)[at] == w.overlap  # light wind: the flat weight is larger
    assert planner._constants(2, 0.85)[at] == pytest.approx(w.overlap_pair * 0.85)
    assert planner._constants(0, 0.85)[at] == 0.0
