"""Case 3 study: does the objective or the solver choose the coverage gaps?

Flies case 3 in closed loop and records the replan problems. At the chosen replan times it
solves the same NLP again from many warm starts (random sinusoidal bank profiles flown
forward from the recorded state) and compares, among the converged plans, the one of
lowest cost with the one that keeps the target in view longest over the horizon (exact
indicator). If the lowest-cost plan sees less than the best-coverage one, the objective,
not the solver, prefers the gap.

    python benchmarks/case3_study.py [--times 30,36,40,44] [--starts 40] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import ClassVar

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cloverleaf.agents.runtime import PlanningAgent  # noqa: E402
from cloverleaf.closed_loop import run_closed_loop  # noqa: E402
from cloverleaf.kernel.models import BANK, rk4_step, target_in_view_cost  # noqa: E402
from cloverleaf.kernel.plan import Plan  # noqa: E402
from cloverleaf.kernel.scenario import load_scenario  # noqa: E402


class RecordingAgent(PlanningAgent):
    problems: ClassVar[dict[float, tuple]] = {}

    def replan(self, x0, t0_s, tracks, wind_ne, peer_plans=(), pull=None):
        RecordingAgent.problems[round(t0_s, 3)] = (x0.copy(), list(tracks), wind_ne.copy())
        return super().replan(x0, t0_s, tracks, wind_ne, peer_plans, pull)


def horizon_coverage(plan: Plan, track) -> float:
    t = np.linspace(plan.start_s, plan.end_s, 201)
    x, u = plan.sample(t)
    return float(np.mean(target_in_view_cost(x, u[BANK], plan.alt_m, track.position_at(t), plan.camera) < 1.0))


def weave_guess(x0, t0_s, cfg, amp_rad, omega, phase, wind_ne) -> Plan:
    """A flyable guess: a sinusoidal bank profile flown forward from x0 by RK4."""
    t_nodes = t0_s + np.arange(cfg.n_nodes) * cfg.seg_s
    us = np.array([[0.0, amp_rad * np.sin(omega * (t - t0_s) + phase)] for t in t_nodes])
    xs, x = [x0.copy()], x0.copy()
    for i in range(cfg.n_segments):
        for _ in range(20):
            x = rk4_step(x, lambda _t, u=us[i]: u, 0.0, cfg.seg_s / 20, wind_ne)
            x[2] = np.clip(x[2], cfg.limits.speed_min_m_s, cfg.limits.speed_max_m_s)
        xs.append(x.copy())
    return Plan(t_nodes, np.array(xs), us, tuple(wind_ne), cfg.alt_m, cfg.camera)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--times", default="30,36,40,44", help="replan times to study (s)")
    ap.add_argument("--starts", type=int, default=40, help="random warm starts per replan time")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()

    scenario = load_scenario(ROOT / "scenarios" / "case3.toml")
    run_closed_loop(scenario, agent_factory=RecordingAgent)
    cfg = scenario.planner_config("uav1")
    agent = PlanningAgent("uav1", cfg, scenario.planner.replan_s)
    rng = np.random.default_rng(args.seed)
    rows = []
    print(f"{'t s':>5}{'cold cov':>10}{'min-cost':>10}{'its cov':>9}{'best cov':>10}{'its cost':>10}{'converged':>10}")
    for t0 in [float(t) for t in args.times.split(",")]:
        x0, tracks, wind = RecordingAgent.problems[round(t0, 3)]
        planner = agent.planner
        planner._last_lam = None
        flown = planner.solve(x0, t0, tracks, wind)  # cold, as a reference point
        found = [(flown.cost, horizon_coverage(flown.plan, tracks[0]))] if flown.success else []
        for _ in range(args.starts):
            guess = weave_guess(x0, t0, cfg, rng.uniform(-0.5, 0.5), rng.uniform(0.1, 0.6), rng.uniform(0, 2 * np.pi),
                                wind)
            planner._last_lam = None  # a cold multiplier start from this guess
            res = planner.solve(x0, t0, tracks, wind, warm=guess)
            if res.success:
                found.append((res.cost, horizon_coverage(res.plan, tracks[0])))
        cheapest = min(found)
        best = max(found, key=lambda f: (f[1], -f[0]))
        row = {"t_s": t0, "cold_cost": flown.cost, "min_cost": cheapest[0], "min_cost_coverage": cheapest[1],
               "best_coverage": best[1], "best_coverage_cost": best[0], "converged": len(found)}
        rows.append(row)
        print(f"{t0:>5.0f}{horizon_coverage(flown.plan, tracks[0]):>10.2f}{cheapest[0]:>10.2f}{cheapest[1]:>9.2f}"
              f"{best[1]:>10.2f}{best[0]:>10.2f}{len(found):>10}")
    if args.json:
        out = {"scenario": "case3", "starts": args.starts, "rows": rows}
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
