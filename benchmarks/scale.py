"""Scale: per-agent solve time against team size, and the centralised joint solve.

For N = 1, 2, 4, 8 UAVs on one stationary target (case2, case4, four_uav, eight_uav):
the distributed schemes (sequential, consensus) and the centralised joint NLP (central),
each flown in closed loop in one process; for the distributed schemes also the lockstep
`cloverleaf launch` (one OS process per agent) for wall seconds per simulated second.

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


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cloverleaf.scenario import load_scenario  # noqa: E402
from sim.closed_loop import run_closed_loop  # noqa: E402
from sim.summary import summarize  # noqa: E402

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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--plot", metavar="FILE.png")
    ap.add_argument("--sizes", default="1,2,4,8")
    ap.add_argument("--no-launch", action="store_true", help="skip the multi-process launches")
    args = ap.parse_args()
    rows = []
    for n in (int(s) for s in args.sizes.split(",")):
        name = SCENARIOS[n]
        for scheme in ("sequential", "consensus", "central"):
            if scheme != "sequential" and n == 1:
                continue  # one aircraft: every scheme is the same single NLP
            scenario = load_scenario(ROOT / "scenarios" / f"{name}.toml").with_scheme(scheme)
            t0 = time.perf_counter()
            out = summarize(run_closed_loop(scenario))
            run_wall = time.perf_counter() - t0
            wall = None
            if scheme != "central" and not args.no_launch:
                wall = launch_wall(name, scheme)
            row = {"n": n, "scheme": scheme, "scenario": name, "solve_ms_median": out["solve_ms"]["median"],
                   "solve_ms_p95": out["solve_ms"]["p95"], "coverage": out["coverage"], "overlap": out["overlap"],
                   "failed_solves": out["failed_solves"], "wall_per_sim_s": wall,
                   "run_wall_per_sim_s": run_wall / scenario.duration_s}
            rows.append(row)
            print(f"N={n} {scheme:<10} solve median {row['solve_ms_median']:8.2f} ms  p95 {row['solve_ms_p95']:8.2f} ms"
                  f"  coverage {row['coverage']:.3f}  overlap {row['overlap']:.3f}  failed {row['failed_solves']}"
                  f"  launch wall/sim {wall if wall is None else round(wall, 3)}", flush=True)
    print()
    print(f"{'N':>3} {'scheme':<11}{'med ms':>9}{'p95 ms':>9}{'coverage':>10}{'overlap':>9}{'wall/sim s':>11}")
    for r in rows:
        w = "—" if r["wall_per_sim_s"] is None else f"{r['wall_per_sim_s']:.3f}"
        print(f"{r['n']:>3} {r['scheme']:<11}{r['solve_ms_median']:>9.2f}{r['solve_ms_p95']:>9.2f}"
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
            print(f"{scheme}: median solve grows {b / a:.2f}x from N=2 to N=8")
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
                ax.loglog(*zip(*pts), marker, label=f"{scheme} ({'joint' if scheme == 'central' else 'per agent'})")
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
