"""The planner with a gimballed camera: its smooth view against the exact pointed cost, the
NLP's parameters, one gimbal on one target, and the must-show closed loops (slow)."""

import math

import casadi as ca
import numpy as np
import pytest

from cloverleaf.agents.planner import N_CONSTANTS, Planner
from cloverleaf.kernel.config import PlannerConfig
from cloverleaf.kernel.gimbal import Gimbal, gimbal_aim, pointed_in_view_cost
from cloverleaf.kernel.gimbal_surrogate import gimbal_view_parts, gimbal_view_surrogate
from cloverleaf.kernel.models import Camera, Surrogate
from cloverleaf.kernel.plan import Plan, TargetTrack

CAM, SUR, G = Camera(), Surrogate(), Gimbal()
H = 91.44
TWO = [TargetTrack((0.0, 0.0), (0.0, 0.0), 0.0), TargetTrack((0.0, 800.0), (0.0, 0.0), 0.0)]


def _exact(x, tgt, g):
    tilt, pan = gimbal_aim(x[:2], H, x[3], tgt, g)
    return float(pointed_in_view_cost(x[:2], H, x[3], tilt, pan, tgt, CAM, g))


@pytest.mark.parametrize("g", [G, Gimbal(tilt_max_rad=math.radians(30.0), gsd_max_m=5.0),
                               Gimbal(pan_min_rad=-math.pi / 2, pan_max_rad=math.pi / 2)])
def test_the_smooth_view_agrees_with_the_exact_one_away_from_the_edge(g):
    rng = np.random.default_rng(1002)
    checked = 0
    for _ in range(400):
        r, a = rng.uniform(0.0, 1.6 * _reach(g)), rng.uniform(-math.pi, math.pi)
        x = np.array([r * math.cos(a), r * math.sin(a), 20.0, rng.uniform(-math.pi, math.pi)])
        tgt = np.zeros(2)
        exact, (smooth, _guide) = _exact(x, tgt, g), gimbal_view_parts(x, H, tgt, CAM, g, SUR)
        if exact >= 1.0:
            # unseen: the smooth view says so too, unless the target is just inside the reach
            assert float(smooth) > 0.6 or math.hypot(*x[:2]) < 1.1 * _reach(g)
        elif exact < 0.3:
            assert float(smooth) < 0.5  # seen well: the smooth view is well below 1
            checked += 1
    assert checked > 20


def _reach(g):
    from cloverleaf.kernel.gimbal import ground_reach_m

    return ground_reach_m(H, CAM, g)


def test_the_smooth_view_is_symbolic_and_has_a_gradient_from_far_away():
    x, k = ca.SX.sym("x", 4), ca.SX.sym("g", Gimbal.size())
    view = gimbal_view_surrogate(x, H, ca.DM([0.0, 0.0]), CAM, Gimbal.unpack([k[i] for i in range(5)]), SUR,
                                 pan_limited=False)
    f = ca.Function("f", [x, k], [view, ca.gradient(view, x)])
    value, grad = f([-2000.0, 0.0, 20.0, 0.0], G.pack())
    assert float(value) > 1.0 and float(grad[0]) < 0.0  # beyond the limit: closer still pays (the guide)
    value, _ = f([-50.0, 0.0, 20.0, 0.0], G.pack())
    assert float(value) < 0.1


def test_the_fixed_camera_nlp_keeps_its_parameters_and_a_gimbal_adds_its_own():
    fixed, gim = PlannerConfig(n_peer_slots=1), PlannerConfig(n_peer_slots=1, gimbal=G)
    assert len(Planner(fixed)._constants()) == N_CONSTANTS
    assert len(Planner(gim)._constants()) == N_CONSTANTS + Gimbal.size()


def test_a_gimballed_plan_watches_only_the_target_it_aims_at():
    t = np.arange(11) * 2.0
    states = np.tile([0.0, 300.0, 20.0, 0.0], (11, 1))
    plan = Plan(t, states, np.zeros((11, 2)), (0.0, 0.0), H, CAM, gimbal=G)
    assert plan.watches(0, TWO) and plan.watches(1, TWO)  # no aim yet
    on_b = plan.aimed(states[0, :2], 0.0, TWO, (0.0, 1.0))
    assert on_b.aim == (0.0, 800.0, 0.0, 0.0) and not on_b.watches(0, TWO) and on_b.watches(1, TWO)
    nearest = plan.aimed(states[0, :2], 0.0, TWO)
    assert nearest.watches(0, TWO) and not nearest.watches(1, TWO)
    fixed = Plan(t, states, np.zeros((11, 2)), (0.0, 0.0), H, CAM)
    assert fixed.aimed(states[0, :2], 0.0, TWO).aim is None and fixed.watches(1, TWO)


def test_a_peer_gimbal_on_the_other_target_leaves_this_one_unwatched():
    planner = Planner(PlannerConfig(n_peer_slots=1, n_targets=2, gimbal=G, compiled=False))
    t = np.arange(11) * 2.0
    peer = Plan(t, np.tile([0.0, 400.0, 20.0, 0.0], (11, 1)), np.zeros((11, 2)), (0.0, 0.0), H, CAM, gimbal=G)
    both = planner.peer_profile(0.0, [peer], TWO)  # no aim: it could watch either (both within reach)
    on_b = planner.peer_profile(0.0, [peer.aimed(peer.states[0, :2], 0.0, TWO, (0.0, 1.0))], TWO)
    assert both[:, 0].max() < 0.5 and on_b[:, 0].min() > 0.95 and on_b[:, 1].max() < 0.5


def test_a_gimballed_planner_solves_cold_and_closes_in():
    planner = Planner(PlannerConfig(gimbal=G, n_peer_slots=1, compiled=False))
    res = planner.solve(np.array([-1200.0, -400.0, 20.0, 0.5]), 0.0, TWO[:1], np.zeros(2))
    assert res.success, res.status
    assert math.hypot(*res.plan.states[-1, :2]) < math.hypot(-1200.0, -400.0) - 300.0
    assert res.plan.gimbal == G


@pytest.mark.slow
@pytest.mark.parametrize("name, floor", [("case2_gimbal", 0.95), ("three_uav_two_targets_gimbal", 0.90)])
def test_gimballed_scenarios_reach_the_issue_floors(scenario_dir, name, floor):
    from cloverleaf.closed_loop import run_closed_loop
    from cloverleaf.kernel.scenario import load_scenario
    from cloverleaf.sim.reporting.summary import summarize

    out = summarize(run_closed_loop(load_scenario(scenario_dir / f"{name}.toml")))
    assert out["coverage_min"] >= floor


@pytest.mark.slow
def test_a_gimbal_searches_a_cue_and_finds_the_target(scenario_dir, tmp_path):
    """Camera detections only, the target somewhere in a 350 m cue: the gimbal looks where the
    aircraft searches (the plan's aim is the search aim) and finds it (measured: 19.6 s, 0.938)."""
    from cloverleaf.closed_loop import run_closed_loop
    from cloverleaf.kernel.scenario import load_scenario
    from cloverleaf.sim.reporting.summary import summarize

    cue = 'north_m = 150.0\neast_m = -120.0\ncue = { north_m = 0.0, east_m = 0.0, radius_m = 350.0 }'
    text = (scenario_dir / "case2_gimbal.toml").read_text().replace('id = "tgt1"', f'id = "tgt1"\n{cue}')
    path = tmp_path / "cue_gimbal.toml"
    path.write_text(text)
    rec = run_closed_loop(load_scenario(path), target_fixes="camera")
    out = summarize(rec)
    assert rec.extra.estimation["made"] > 100
    assert out["coverage"] >= 0.85
