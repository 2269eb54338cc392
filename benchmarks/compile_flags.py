"""What gcc's optimisation level costs and buys for the compiled NLP.

    python benchmarks/compile_flags.py [--levels O1,O2] [--scenario scenarios/case4.toml] [--json F]

For each level: compile the scenario's planner into an empty cache (wall time of the
compile), then fly the scenario in one process and report the median and p95 solve time
and the coverage (identical coverage means identical iterates). Levels run one after the
other; this machine's speed drifts, so run it twice before trusting a small difference.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import os  # noqa: E402

import numpy as np  # noqa: E402

from cloverleaf.agents import codegen  # noqa: E402
from cloverleaf.agents.planner import Planner  # noqa: E402
from cloverleaf.closed_loop import run_closed_loop  # noqa: E402
from cloverleaf.kernel.scenario import load_scenario  # noqa: E402
from cloverleaf.sim.reporting.summary import summarize  # noqa: E402


def measure(level: str, scenario_path: str) -> dict:
    codegen.CC_FLAGS[0] = f"-{level}"
    scenario = load_scenario(scenario_path)
    with tempfile.TemporaryDirectory() as cache:
        os.environ["CLOVERLEAF_CACHE"] = cache
        start = time.perf_counter()
        Planner(scenario.planner_config(scenario.vehicles[0].id))  # compiles cold and warm (one library)
        compile_s = time.perf_counter() - start
        out = summarize(run_closed_loop(scenario))
    times = [t for pv in out["per_vehicle"].values() for t in [pv["solve_ms"]["median"]]]
    return {"level": level, "compile_s": round(compile_s, 1), "solve_ms_median": out["solve_ms"]["median"],
            "solve_ms_p95": out["solve_ms"]["p95"], "per_vehicle_median_ms": times,
            "coverage": out["coverage"], "overlap": out["overlap"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--levels", default="O1,O2")
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "case4.toml"))
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    rows = [measure(level, args.scenario) for level in args.levels.split(",")]
    print(f"{'level':<6}{'compile s':>10}{'solve med ms':>14}{'p95 ms':>9}{'coverage':>10}{'overlap':>9}")
    for r in rows:
        print(f"{r['level']:<6}{r['compile_s']:>10.1f}{r['solve_ms_median']:>14.2f}{r['solve_ms_p95']:>9.2f}"
              f"{r['coverage']:>10.3f}{r['overlap']:>9.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"scenario": args.scenario, "rows": rows}, indent=2) + "\n")
    return 0 if np.all(np.isfinite([r["solve_ms_median"] for r in rows])) else 1


if __name__ == "__main__":
    sys.exit(main())
