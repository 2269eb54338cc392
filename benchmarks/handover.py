"""Hand-overs in wind: case 4's geometry in a 20 kt wind from each compass direction.

    python benchmarks/handover.py [--scenario scenarios/case4_wind.toml] [--knots 20]
                                  [--directions N,NE,...] [--overlap-pair W] [--json F]

Each run is one closed loop in one process (`cloverleaf run`), two at a time. Prints one
row per direction (coverage, overlap) and their worst, and writes them as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cloverleaf.closed_loop import run_closed_loop
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.sim.reporting.summary import summarize

KNOT_M_S = 0.514444
COMPASS = {"N": 0, "NE": 45, "E": 90, "SE": 135, "S": 180, "SW": 225, "W": 270, "NW": 315}


def wind_from(direction_deg: float, speed_m_s: float) -> tuple[float, float]:
    """Air velocity (north, east) of a wind blowing FROM `direction_deg`."""
    a = math.radians(direction_deg)
    return (-speed_m_s * math.cos(a), -speed_m_s * math.sin(a))


def one(args: tuple[str, str, float, float | None]) -> dict:
    path, name, knots, overlap_pair = args
    s = load_scenario(path)
    s = replace(s, wind_ne_m_s=wind_from(COMPASS[name], knots * KNOT_M_S))
    if overlap_pair is not None:
        s = replace(s, planner=replace(s.planner, weights=replace(s.planner.weights, overlap_pair=overlap_pair)))
    out = summarize(run_closed_loop(s))
    return {"from": name, "coverage": out["coverage"], "overlap": out["overlap"], "failed_solves": out["failed_solves"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default=str(Path(__file__).resolve().parents[1] / "scenarios" / "case4_wind.toml"))
    ap.add_argument("--knots", type=float, default=20.0)
    ap.add_argument("--directions", default=",".join(COMPASS))
    ap.add_argument("--overlap-pair", type=float, help="override [planner.weights] overlap_pair")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    names = args.directions.split(",")
    start = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, [(args.scenario, n, args.knots, args.overlap_pair) for n in names]))
    print(f"{'from':>5}{'coverage':>10}{'overlap':>9}{'failed':>8}")
    for r in rows:
        print(f"{r['from']:>5}{r['coverage']:>10.3f}{r['overlap']:>9.3f}{r['failed_solves']:>8}")
    worst = {"coverage_min": min(r["coverage"] for r in rows), "overlap_max": max(r["overlap"] for r in rows)}
    print(f"worst: coverage {worst['coverage_min']:.3f}, overlap {worst['overlap_max']:.3f} "
          f"({time.perf_counter() - start:.0f} s)")
    if args.json:
        Path(args.json).write_text(json.dumps({"knots": args.knots, "rows": rows, **worst}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
