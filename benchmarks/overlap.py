"""Coverage and overlap of an N-UAV scenario over several starting configurations.

The closed loop is chaotic: a change in the last digits of a plan (a reordered sum, a
different weight) changes which aircraft passes when, and a single run's coverage and
overlap move by about +-0.02. This script therefore flies the scenario from the shipped
start and from copies of it rotated about the target (positions and headings turned by
the same angle), and reports each run, the mean and the worst.

    python benchmarks/overlap.py [SCENARIO.toml] [--angles 0,20,...] [--scheme S]
                                 [--workers 2] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cloverleaf.closed_loop import run_closed_loop  # noqa: E402
from cloverleaf.kernel.scenario import Scenario, load_scenario  # noqa: E402
from cloverleaf.sim.reporting.summary import summarize  # noqa: E402

ANGLES_DEG = (0, 20, 45, 70, 100, 140, 200, 260)
FLOOR_COVERAGE, CEILING_OVERLAP = 0.99, 0.10  # issue 6's figures for three or more UAVs


def rotated(scenario: Scenario, angle_deg: float) -> Scenario:
    """The scenario with every vehicle's start turned by `angle_deg` about the first target."""
    a = math.radians(angle_deg)
    tn, te = scenario.targets[0].north_m, scenario.targets[0].east_m
    vehicles = []
    for v in scenario.vehicles:
        dn, de = v.north_m - tn, v.east_m - te
        vehicles.append(replace(
            v,
            north_m=tn + dn * math.cos(a) - de * math.sin(a),
            east_m=te + dn * math.sin(a) + de * math.cos(a),
            heading_rad=v.heading_rad + a,
        ))
    return replace(scenario, name=f"{scenario.name}@{angle_deg:g}deg", vehicles=tuple(vehicles))


def fly(args: tuple[str, float, str]) -> dict:
    path, angle, scheme = args
    scenario = rotated(load_scenario(path).with_scheme(scheme), angle)
    out = summarize(run_closed_loop(scenario))
    return {"angle_deg": angle, "coverage": out["coverage"], "overlap": out["overlap"],
            "failed_solves": out["failed_solves"], "solve_ms_median": out["solve_ms"]["median"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "three_uav.toml"))
    ap.add_argument("--angles", default=",".join(str(a) for a in ANGLES_DEG), help="start rotations, degrees")
    ap.add_argument("--scheme", default="sequential", choices=("sequential", "consensus"))
    ap.add_argument("--workers", type=int, default=2, help="runs in parallel (solve times then share the cores)")
    ap.add_argument("--floor", type=float, default=FLOOR_COVERAGE, help="coverage a run must reach")
    ap.add_argument("--ceiling", type=float, default=CEILING_OVERLAP, help="overlap a run must stay under")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    angles = [float(a) for a in args.angles.split(",")]
    jobs = [(args.scenario, a, args.scheme) for a in angles]
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        rows = list(pool.map(fly, jobs))

    print(f"{Path(args.scenario).stem} ({args.scheme}), one row per start rotation")
    print(f"{'angle':>6}{'coverage':>10}{'overlap':>9}{'failed':>8}  both met")
    for r in rows:
        met = r["coverage"] >= args.floor and r["overlap"] <= args.ceiling
        r["both_met"] = met
        print(f"{r['angle_deg']:>6g}{r['coverage']:>10.3f}{r['overlap']:>9.3f}{r['failed_solves']:>8}"
              f"  {'yes' if met else 'no'}")
    cov = [r["coverage"] for r in rows]
    ovl = [r["overlap"] for r in rows]
    summary = {
        "scenario": Path(args.scenario).stem, "scheme": args.scheme,
        "coverage": {"mean": sum(cov) / len(cov), "min": min(cov)},
        "overlap": {"mean": sum(ovl) / len(ovl), "max": max(ovl)},
        "floor": args.floor, "ceiling": args.ceiling, "both_met": sum(r["both_met"] for r in rows), "runs": len(rows),
        "failed_solves": sum(r["failed_solves"] for r in rows), "rows": rows,
    }
    print(f"mean coverage {summary['coverage']['mean']:.3f} (worst {summary['coverage']['min']:.3f}), "
          f"mean overlap {summary['overlap']['mean']:.3f} (worst {summary['overlap']['max']:.3f}); "
          f"coverage >= {args.floor} and overlap <= {args.ceiling} in {summary['both_met']} of {len(rows)} runs")
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
