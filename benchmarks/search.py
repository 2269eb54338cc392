"""cloverleaf's own search against a standard search pattern, same aircraft, seeds and detector.

    python benchmarks/search.py [--seeds K] [--seed-base B] [--duration S] [--workers 2] [--json F]

On family F (a target known only to a 150-400 m cue, `benchmarks/camera_families.py`) the
team is flown twice per seed, camera detections only, by the same planner:
- cloverleaf: each aircraft's aim spirals out from the cue's centre once the aircraft
  reaches the cue (`kernel.search`), its rings its own footprint across apart (70 m at
  300 ft, scaled with its height), so whoever arrives first covers the disc on its own;
  the aircraft are phased evenly round it;
- expanding square: the standard pattern of IAMSAR Manual Vol. II (§5), unchanged: each
  aircraft's aim flies it from the cue's centre (the datum) from the start, at 20 m/s,
  legs 1, 1, 2, 2, 3, 3, ... track spacings (70 m, one footprint at 300 ft) long, turning
  right. IAMSAR defines one searcher's square; giving aircraft i the square turned
  360 i / n degrees is this benchmark's choice, and a weak one for two aircraft: a half
  turn maps the square's track lines onto themselves, so both fly the same lines (phased apart).
  The aircraft follow their aims as the planner follows a target.
Both drop back to tracking at the first detection (the planner then solves from a cold start
as well as from its last plan, and flies the cheaper). Reported: first detection (median,
and how many seeds found the target at all) and coverage after first sight.

Seeds: reported figures use seeds 0..K-1 (the default); tune on others (--seed-base 1000).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.camera_families import run_camera
from cloverleaf.kernel.search import SearchSettings

PATTERNS = {"cloverleaf": SearchSettings(), "expanding_square": SearchSettings(pattern="expanding_square")}


def run_pair(job: tuple[int, float]) -> dict[str, Any]:
    seed, duration_s = job
    row: dict[str, Any] = {"seed": seed}
    for name, s in PATTERNS.items():
        r = run_camera("F", seed, duration_s, search=s, truth_too=False)
        row[name] = {"first_detection_s": r["first_detection_s"], "coverage": r["coverage"][0]}
        row["n_uav"], row["cue_radius_m"] = r["n_uav"], r["cue_radius_m"]
    return row


def summary(rows: list[dict[str, Any]], name: str, duration_s: float) -> dict[str, Any]:
    firsts = [r[name]["first_detection_s"] for r in rows]
    found = [f for f in firsts if f is not None]
    # a seed that never found it counts as found at the end, so the median is not flattered
    padded = [duration_s if f is None else f for f in firsts]
    return {"found": len(found), "of": len(rows), "first_detection_median_s": float(np.median(padded)),
            "coverage_median": float(np.median([r[name]["coverage"] for r in rows]))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seed-base", type=int, default=0)
    ap.add_argument("--duration", type=float, default=180.0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    start = time.perf_counter()
    jobs = [(s, args.duration) for s in range(args.seed_base, args.seed_base + args.seeds)]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(run_pair, jobs))
    for r in rows:
        print(f"F{r['seed']:<5} uav {r['n_uav']} cue {r['cue_radius_m']:5.0f} m  " + "  ".join(
            f"{n}: first {r[n]['first_detection_s'] if r[n]['first_detection_s'] is not None else '-'} "
            f"cov {r[n]['coverage']:.3f}" for n in PATTERNS), flush=True)
    figs = {n: summary(rows, n, args.duration) for n in PATTERNS}
    for n, g in figs.items():
        print(f"{n:<18} found {g['found']}/{g['of']}  first detection median {g['first_detection_median_s']:.1f} s  "
              f"coverage median {g['coverage_median']:.3f}")
    if args.json:
        out = {"seeds": [args.seed_base, args.seed_base + args.seeds - 1], "duration_s": args.duration,
               "elapsed_s": round(time.perf_counter() - start, 1), "patterns": figs, "runs": rows}
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
