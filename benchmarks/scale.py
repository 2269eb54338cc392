"""Scale: per-agent solve time against team size, and the centralised joint solve.

For N = 1, 2, 4, 8 UAVs on one stationary target (case2, case4, four_uav, eight_uav):
the distributed schemes (sequential, consensus) and the centralised joint NLP (central),
each flown in closed loop in one process; for the distributed schemes also the lockstep
`cloverleaf launch` (one OS process per agent) for wall seconds per simulated second.

Per-agent solve times are not taken from the closed-loop runs: this machine's speed drifts
by tens of per cent within minutes, which would show up as growth with N. Every agent's
recorded NLPs are solved again afterwards, interleaved across all team sizes and schemes
(each agent's own problems in order, so its warm starts are the ones it had), and the
medians come from those re-solves. The central scheme's joint solve is timed in its run.

    python benchmarks/scale.py [--json FILE] [--plot FILE.png] [--sizes 1,2,4,8] [--no-launch]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from recording import RecordingAgent  # noqa: E402  (benchmarks/recording.py)

from cloverleaf.agents.planner import Planner  # noqa: E402
from cloverleaf.closed_loop import run_closed_loop  # noqa: E402
from cloverleaf.kernel.scenario import load_scenario  # noqa: E402
from cloverleaf.sim.reporting.summary import summarize  # noqa: E402

SCENARIOS = {1: "case2", 2: "case4", 4: "four_uav", 8: "eight_uav"}


def launch_wall(name: str, scheme: str) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        js = Path(tmp) / "o.json"
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "cloverleaf.cli", "launch", str(ROOT / "scenarios" / f"{name}.toml"),
                        "--scheme", scheme, "--quiet", "--json", str(js)], check=True, capture_output=True, timeout=900)
        total = time.perf_counter() - t0
        out = json.loads(js.read_text())
    return total / out["duration_s"]


def resolve_interleaved(recorded: list[list[tuple]]) -> list[dict]:
    """Solve every recorded agent's problems again, round-robin over all agents of all rows.

    `recorded[r]` is row r's list of (planner config, problems); returns per row the solve
    times (ms) and iteration counts."""
    jobs = [(r, Planner(cfg), problems) for r, agents in enumerate(recorded) for cfg, problems in agents]
    out = [{"ms": [], "iterations": []} for _ in recorded]
    for k in range(max((len(p) for _, _, p in jobs), default=0)):
        for r, planner, problems in jobs:
            if k < len(problems):
                x0, t0, tracks, wind, peers, warm = problems[k]
                res = planner.solve(x0, t0, tracks, wind, peers, warm)
                out[r]["ms"].append(res.solve_time_s * 1e3)
                out[r]["iterations"].append(res.iterations)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--plot", metavar="FILE.png")
    ap.add_argument("--sizes", default="1,2,4,8")
    ap.add_argument("--no-launch", action="store_true", help="skip the multi-process launches")
    args = ap.parse_args()
    rows, recorded = [], []
    for n in (int(s) for s in args.sizes.split(",")):
        name = SCENARIOS[n]
        for scheme in ("sequential", "consensus", "central"):
            if scheme != "sequential" and n == 1:
                continue  # one aircraft: every scheme is the same single NLP
            scenario = load_scenario(ROOT / "scenarios" / f"{name}.toml").with_scheme(scheme)
            agents: dict[str, RecordingAgent] = {}

            def factory(vid, cfg, replan_s, agents=agents):
                agents[vid] = RecordingAgent(vid, cfg, replan_s)
                return agents[vid]

            t0 = time.perf_counter()
            out = summarize(run_closed_loop(scenario, agent_factory=factory))
            run_wall = time.perf_counter() - t0
            recorded.append([(a.cfg, a.problems) for a in agents.values()])
            wall = None
            if scheme != "central" and not args.no_launch:
                wall = launch_wall(name, scheme)
            row = {"n": n, "scheme": scheme, "scenario": name, "solve_ms_median": out["solve_ms"]["median"],
                   "solve_ms_p95": out["solve_ms"]["p95"], "closed_loop_solve_ms_median": out["solve_ms"]["median"],
                   "coverage": out["coverage"], "overlap": out["overlap"],
                   "failed_solves": out["failed_solves"], "wall_per_sim_s": wall,
                   "run_wall_per_sim_s": run_wall / scenario.duration_s}
            rows.append(row)
            print(f"N={n} {scheme:<10} closed-loop solve median {row['solve_ms_median']:8.2f} ms"
                  f"  coverage {row['coverage']:.3f}  overlap {row['overlap']:.3f}  failed {row['failed_solves']}"
                  f"  launch wall/sim {wall if wall is None else round(wall, 3)}", flush=True)
    print("solving the recorded per-agent NLPs again, interleaved ...", flush=True)
    for row, again in zip(rows, resolve_interleaved(recorded), strict=True):
        if row["scheme"] == "central":
            continue
        ms, its = again["ms"], again["iterations"]
        row.update(solve_ms_median=float(np.median(ms)), solve_ms_p95=float(np.percentile(ms, 95)),
                   iterations_median=float(np.median(its)), ms_per_iteration=float(np.sum(ms) / max(np.sum(its), 1)))
    print()
    print(f"{'N':>3} {'scheme':<11}{'med ms':>9}{'p95 ms':>9}{'med it':>7}{'ms/it':>7}{'coverage':>10}"
          f"{'overlap':>9}{'wall/sim s':>11}")
    for r in rows:
        w = "—" if r["wall_per_sim_s"] is None else f"{r['wall_per_sim_s']:.3f}"
        it = (f"{r['iterations_median']:>7.0f}{r['ms_per_iteration']:>7.3f}" if "iterations_median" in r
              else f"{'—':>7}{'—':>7}")
        print(f"{r['n']:>3} {r['scheme']:<11}{r['solve_ms_median']:>9.2f}{r['solve_ms_p95']:>9.2f}{it}"
              f"{r['coverage']:>10.3f}{r['overlap']:>9.3f}{w:>11}")

    def med(scheme: str, n: int) -> float | None:
        for r in rows:
            if r["scheme"] == scheme and r["n"] == n:
                return r["solve_ms_median"]
        return None

    growth = {}
    for scheme in ("sequential", "consensus", "central"):
        a, b = med(scheme, 2), med(scheme, 8)
        if a and b:
            growth[scheme] = b / a
            line = f"{scheme}: median solve grows {b / a:.2f}x from N=2 to N=8"
            r2, r8 = (next(r for r in rows if r["scheme"] == scheme and r["n"] == n) for n in (2, 8))
            if "iterations_median" in r2:
                line += (f" (median iterations {r2['iterations_median']:.0f} -> {r8['iterations_median']:.0f},"
                         f" time per iteration {r8['ms_per_iteration'] / r2['ms_per_iteration']:.2f}x)")
            print(line)
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "growth_2_to_8": growth}, indent=2) + "\n")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4.5))
        for scheme, marker in (("sequential", "o-"), ("consensus", "s-"), ("central", "^--")):
            pts = sorted((r["n"], r["solve_ms_median"]) for r in rows if r["scheme"] == scheme)
            if pts:
                kind = "joint" if scheme == "central" else "per agent"
                ax.loglog(*zip(*pts, strict=True), marker, label=f"{scheme} ({kind})")
        ax.axhline(2000.0, color="gray", ls=":", lw=1)
        ax.text(1.05, 2100.0, "replan period 2 s", color="gray", fontsize=8)
        ax.set_xlabel("UAVs in the team, N")
        ax.set_ylabel("median solve time [ms]")
        ax.set_xticks([1, 2, 4, 8], ["1", "2", "4", "8"])
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        ax.set_title("Solve time against team size")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main())
