"""Per-agent NLP solve time: IPOPT (compiled, warm-started) against SciPy SLSQP.

Flies cases 2 and 4 in closed loop, records every replan's problem (state, target
tracks, peers' plans, warm start), then solves the recorded NLPs again in order with a
fresh planner, timing each IPOPT solve. A subset is also solved with SLSQP using
finite-difference gradients — a stand-in for the paper's MATLAB fmincon — on exactly
the same objective, constraints, bounds and starting point.

    python benchmarks/solve.py [--json FILE] [--slsqp-every N]
"""

from __future__ import annotations

import os

# One thread per BLAS: SciPy's threads would otherwise compete with IPOPT for 2 cores.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from recording import RecordingAgent  # noqa: E402  (benchmarks/recording.py)

from cloverleaf.agents.planner import Planner  # noqa: E402
from cloverleaf.closed_loop import run_closed_loop  # noqa: E402
from cloverleaf.kernel.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def record(case: str):
    agents = {}

    def factory(vid, cfg, replan_s):
        agents[vid] = RecordingAgent(vid, cfg, replan_s)
        return agents[vid]

    scenario = load_scenario(ROOT / "scenarios" / f"{case}.toml")
    run_closed_loop(scenario, agent_factory=factory)
    return scenario, agents


def slsqp_solve(planner: Planner, inst) -> tuple[float, bool, int]:
    f = lambda w: float(planner.objective_fn(w, inst.par))  # noqa: E731
    g = lambda w: np.asarray(planner.constraints_fn(w, inst.par)).ravel()  # noqa: E731
    eq = planner.lbg == planner.ubg  # the defects; any other rows are two-sided limits
    cons = [{"type": "eq", "fun": lambda w: g(w)[eq]}]
    if not eq.all():
        cons.append({"type": "ineq", "fun": lambda w: np.concatenate(
            [g(w)[~eq] - planner.lbg[~eq], planner.ubg[~eq] - g(w)[~eq]])})
    bounds = [(lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None)
              for lo, hi in zip(inst.lbw, inst.ubw, strict=True)]
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = minimize(f, inst.w0, method="SLSQP", bounds=bounds, constraints=cons,
                       options={"maxiter": 300, "ftol": 1e-6})
    return time.perf_counter() - start, bool(res.success), int(res.nit)


def bench_case(case: str, slsqp_every: int) -> dict:
    scenario, agents = record(case)
    ipopt_ms, iters, slsqp_ms, paired_ipopt_ms, slsqp_ok, failures = [], [], [], [], 0, 0
    for vid, agent in agents.items():
        planner = Planner(scenario.planner_config(vid))
        for k, (x0, t0, tracks, wind, peers, warm) in enumerate(agent.problems):
            inst = planner.instance(x0, t0, tracks, wind, peers, warm)
            res = planner.solve(x0, t0, tracks, wind, peers, warm)
            ipopt_ms.append(res.solve_time_s * 1e3)
            iters.append(res.iterations)
            failures += not res.success
            if slsqp_every and k % slsqp_every == 0:
                dt, ok, _ = slsqp_solve(planner, inst)
                slsqp_ms.append(dt * 1e3)
                paired_ipopt_ms.append(res.solve_time_s * 1e3)
                slsqp_ok += ok
    return {
        "case": case,
        "solves": len(ipopt_ms),
        "failed": failures,
        "solve_ms": {"median": float(np.median(ipopt_ms)), "p95": float(np.percentile(ipopt_ms, 95)),
                     "max": float(np.max(ipopt_ms))},
        "iterations": {"median": float(np.median(iters)), "p95": float(np.percentile(iters, 95))},
        "slsqp_solves": len(slsqp_ms),
        "slsqp_converged": slsqp_ok,
        "slsqp_ms": {"median": float(np.median(slsqp_ms)) if slsqp_ms else None},
        "paired_ipopt_ms_median": float(np.median(paired_ipopt_ms)) if paired_ipopt_ms else None,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    ap.add_argument("--cases", default="case2,case4")
    ap.add_argument("--slsqp-every", type=int, default=5,
                    help="solve every N-th recorded NLP with SLSQP too (0: never)")
    args = ap.parse_args()
    rows = [bench_case(c, args.slsqp_every) for c in args.cases.split(",")]
    print(f"{'case':<7}{'solves':>7}{'failed':>7}{'med ms':>8}{'p95 ms':>8}{'max ms':>8}{'med it':>7}"
          f"{'slsqp n':>8}{'slsqp ms':>10}{'speedup':>9}")
    for r in rows:
        sp = r["slsqp_ms"]["median"] / r["paired_ipopt_ms_median"] if r["slsqp_solves"] else float("nan")
        r["speedup"] = sp
        print(f"{r['case']:<7}{r['solves']:>7}{r['failed']:>7}{r['solve_ms']['median']:>8.2f}{r['solve_ms']['p95']:>8.2f}"
              f"{r['solve_ms']['max']:>8.2f}{r['iterations']['median']:>7.0f}{r['slsqp_solves']:>8}"
              f"{(r['slsqp_ms']['median'] or float('nan')):>10.1f}{sp:>9.1f}")
    med = float(np.median([r["solve_ms"]["median"] for r in rows]))
    p95 = float(max(r["solve_ms"]["p95"] for r in rows))
    sl = [r["slsqp_ms"]["median"] for r in rows if r["slsqp_solves"]]
    pi = [r["paired_ipopt_ms_median"] for r in rows if r["slsqp_solves"]]
    summary = {
        "solve_ms": {"median": med, "p95": p95},
        "slsqp_ms": {"median": float(np.median(sl)) if sl else None},
        "speedup": float(np.median(sl) / np.median(pi)) if sl else None,
        "cases": rows,
    }
    speedup = summary["speedup"] or float("nan")
    print(f"overall: median {med:.2f} ms, worst-case p95 {p95:.2f} ms, SLSQP/IPOPT {speedup:.1f}x")
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
