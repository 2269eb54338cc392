"""The planner on families of seeded random scenarios it was not tuned on.

    python benchmarks/families.py [--seeds K] [--seed-base B] [--families A,B,C,D,E,I]
                                  [--duration S] [--workers 2] [--defaults] [--camera gimbal] [--json F]

Families (every scenario feasible by construction: every aircraft can reach every target
at its top speed within the first third of the mission):
  A  2-4 UAVs, one stationary target, starts 300-1500 m out, any heading
  B  A in a steady wind of 0-20 kt from any direction
  C  2 or 3 targets (stationary or up to 12 m/s), two UAVs per target
  D  2 UAVs, one target moving at 0-20 m/s in any direction
  E  as many UAVs as targets (2 or 3 of each): every aircraft must take its own
  I  3 or 4 UAVs, one target moving at 0-12 m/s, in a wind of 0-20 kt
  F, G  camera detections only (benchmarks/camera_families.py; not in the default list)
Aircraft fly 100 ft apart from 300 ft, start at 20 m/s. With `--defaults` the scenarios
have no [planner] table at all (what a user who sets nothing gets: the settings are
chosen from the scenario, kernel.planner_choice); without it, the settings the README
recommended before they were chosen: 4 objective samples per segment for any team, and
in wind the 30 s horizon of the paper's wind case.

`--camera gimbal` gives every aircraft a gimballed camera (tilt limit 60 deg, the default
resolution limit, docs/design.md §14) in place of the paper's fixed one; the draws are the same.

Seeds: reported figures use seeds 0..K-1 (the default); tune on others (--seed-base 1000).
Prints per family the median and 10th percentile of per-target coverage, the median
overlap and the failed solves; writes `families: {A: {n, coverage_median, coverage_p10,
overlap_median, failed_solves}, ...}` and every run's row.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.camera_families import CAMERA_FAMILIES, camera_figures, run_camera
from cloverleaf.closed_loop import run_closed_loop
from cloverleaf.coordinator.assignment import intercept_time_s
from cloverleaf.kernel.models import Limits
from cloverleaf.kernel.plan import TargetTrack
from cloverleaf.kernel.scenario import parse_scenario
from cloverleaf.sim.reporting.summary import summarize

KNOT_M_S = 0.514444
FAMILIES = "ABCDEI"


def _target(rng: random.Random, radius_m: float, max_speed: float, stationary_p: float) -> dict[str, Any]:
    r, a = radius_m * math.sqrt(rng.random()), rng.uniform(0, 2 * math.pi)
    speed = 0.0 if rng.random() < stationary_p else rng.uniform(0.0, max_speed)
    d = rng.uniform(0, 2 * math.pi)
    return {"north_m": r * math.cos(a), "east_m": r * math.sin(a), "vel_north_m_s": speed * math.cos(d),
            "vel_east_m_s": speed * math.sin(d)}


def _vehicle(rng: random.Random, k: int) -> dict[str, Any]:
    r, a = rng.uniform(300.0, 1500.0), rng.uniform(0, 2 * math.pi)
    return {"id": f"uav{k + 1}", "alt_m": round(91.44 + 30.48 * k, 2),
            "initial": {"north_m": r * math.cos(a), "east_m": r * math.sin(a), "speed_m_s": 20.0,
                        "heading_deg": rng.uniform(-180.0, 180.0)}}


def _feasible(vehicles: list[dict[str, Any]], targets: list[dict[str, Any]], duration_s: float) -> bool:
    v_max = Limits().speed_max_m_s
    for t in targets:
        track = TargetTrack((t["north_m"], t["east_m"]), (t["vel_north_m_s"], t["vel_east_m_s"]), 0.0)
        for v in vehicles:
            pos = (v["initial"]["north_m"], v["initial"]["east_m"])
            if intercept_time_s(pos, v_max, track, 0.0) > duration_s / 3:
                return False
    return True


def _separated(targets: list[dict[str, Any]], min_m: float = 300.0) -> bool:
    return all(math.dist((a["north_m"], a["east_m"]), (b["north_m"], b["east_m"])) >= min_m
               for i, a in enumerate(targets) for b in targets[i + 1:])


def _wind(rng: random.Random) -> tuple[float, float]:
    """A steady wind of 0-20 kt from any direction (north, east: where the air goes)."""
    speed, frm = rng.uniform(0.0, 20.0) * KNOT_M_S, rng.uniform(0, 2 * math.pi)
    return -speed * math.cos(frm), -speed * math.sin(frm)


GIMBAL = {"mount": "gimbal", "tilt_max_deg": 60.0}


def make_scenario(family: str, seed: int, duration_s: float, defaults: bool = False,
                  camera: str = "fixed") -> dict[str, Any]:
    """One scenario of a family, as the parsed TOML of a scenario file (`defaults`: no
    [planner] table; `camera = "gimbal"`: every aircraft's camera gimballed)."""
    rng = random.Random(f"{family}-{seed}")
    for _ in range(1000):
        wind = (0.0, 0.0)
        if family in "AB":
            n_uav, targets = rng.randint(2, 4), [{"north_m": 0.0, "east_m": 0.0, "vel_north_m_s": 0.0,
                                                   "vel_east_m_s": 0.0}]
            if family == "B":
                wind = _wind(rng)
        elif family == "I":
            n_uav, targets, wind = rng.randint(3, 4), [_target(rng, 0.0, 12.0, 0.0)], _wind(rng)
        elif family == "C":
            m = rng.choice((2, 3))
            n_uav, targets = 2 * m, [_target(rng, 800.0, 12.0, 0.5) for _ in range(m)]
        elif family == "D":
            n_uav, targets = 2, [_target(rng, 0.0, 20.0, 0.0)]
        else:  # E
            m = rng.choice((2, 3))
            n_uav, targets = m, [_target(rng, 800.0, 12.0, 0.5) for _ in range(m)]
        vehicles = [_vehicle(rng, k) for k in range(n_uav)]
        if _separated(targets) and _feasible(vehicles, targets, duration_s):
            break
    else:
        raise RuntimeError(f"family {family} seed {seed}: no feasible scenario in 1000 draws")
    windy = math.hypot(*wind) > 0.5
    # the README's settings for a team: 4 objective samples per segment (hand-overs need
    # sub-second timing); in wind also the 30 s horizon of the paper's wind case
    planner: dict[str, Any] = {"samples_per_segment": 4 if n_uav >= 2 else 2}
    if windy:
        planner["horizon_s"] = 30.0
    data = {"name": f"{family}{seed}", "duration_s": duration_s, "wind": {"north_m_s": wind[0], "east_m_s": wind[1]},
            "planner": planner, "vehicles": vehicles,
            "targets": [{"id": f"tgt{j + 1}", **t} for j, t in enumerate(targets)]}
    if defaults:
        del data["planner"]
    if camera == "gimbal":
        for v in vehicles:
            v["camera"] = dict(GIMBAL)
    return data


def run_one(job: tuple[str, int, float, bool, dict[str, Any], str]) -> dict[str, Any]:
    family, seed, duration_s, defaults, overrides, camera = job
    if family in CAMERA_FAMILIES:
        return run_camera(family, seed, duration_s)
    data = make_scenario(family, seed, duration_s, defaults, camera)
    for key, value in overrides.items():  # --planner KEY=VALUE (weights as weights.NAME)
        if key.startswith("weights."):
            data.setdefault("planner", {}).setdefault("weights", {})[key.split(".", 1)[1]] = value
        else:
            data.setdefault("planner", {})[key] = value
    start = time.perf_counter()
    scenario = parse_scenario(data, f"{family}{seed}")
    out = summarize(run_closed_loop(scenario))
    return {"family": family, "seed": seed, "n_uav": len(data["vehicles"]), "n_targets": len(data["targets"]),
            "wind_m_s": round(math.hypot(data["wind"]["north_m_s"], data["wind"]["east_m_s"]), 2),
            "target_speeds_m_s": [round(math.hypot(t["vel_north_m_s"], t["vel_east_m_s"]), 2) for t in data["targets"]],
            "coverage": [t["coverage"] for t in out["targets"].values()],
            "overlap": [t["overlap"] for t in out["targets"].values()],
            "failed_solves": out["failed_solves"], "wall_s": round(time.perf_counter() - start, 1),
            "planner": {"horizon_s": scenario.planner.horizon_s,
                        "samples_per_segment": scenario.planner.samples_per_segment}}


def family_figures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    cov = [c for r in rows for c in r["coverage"]]
    ovl = [o for r in rows for o in r["overlap"]]
    return {"n": len(rows), "coverage_median": float(np.median(cov)), "coverage_p10": float(np.percentile(cov, 10)),
            "overlap_median": float(np.median(ovl)), "failed_solves": int(sum(r["failed_solves"] for r in rows))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--seed-base", type=int, default=0, help="first seed (reported: 0; tune on 1000 and up)")
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--duration", type=float, default=180.0, help="mission length, s")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--planner", action="append", default=[], metavar="KEY=VALUE",
                    help="override a [planner] setting in every scenario (tuning), e.g. samples_per_segment=4 "
                         "or weights.overlap_pair=1")
    ap.add_argument("--defaults", action="store_true",
                    help="no [planner] table: the settings a user who sets nothing gets")
    ap.add_argument("--camera", choices=("fixed", "gimbal"), default="fixed",
                    help="every aircraft's camera: the paper's fixed one, or gimballed (docs/design.md §14)")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    fams = args.families.split(",")
    overrides = {k: json.loads(v) for k, v in (o.split("=", 1) for o in args.planner)}
    seeds = range(args.seed_base, args.seed_base + args.seeds)
    jobs = [(f, s, args.duration, args.defaults, overrides, args.camera) for f in fams for s in seeds]
    start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(args.workers) as pool:
        futures = [pool.submit(run_one, j) for j in jobs]
        for k, fut in enumerate(as_completed(futures), 1):
            r = fut.result()
            rows.append(r)
            print(f"[{k}/{len(jobs)} {time.perf_counter() - start:5.0f} s] {r['family']}{r['seed']:<4} "
                  f"uav {r['n_uav']} tgt {r['n_targets']} coverage {' '.join(f'{c:.3f}' for c in r['coverage'])} "
                  f"overlap {' '.join(f'{o:.3f}' for o in r['overlap'])} failed {r['failed_solves']}", flush=True)
    rows.sort(key=lambda r: (r["family"], r["seed"]))
    figures = {f: (camera_figures if f in CAMERA_FAMILIES else family_figures)([r for r in rows if r["family"] == f])
               for f in fams}
    elapsed = time.perf_counter() - start
    print(f"\n{'family':<8}{'runs':>5}{'cov median':>12}{'cov p10':>9}{'ovl median':>12}{'failed':>8}")
    for f, g in figures.items():
        print(f"{f:<8}{g['n']:>5}{g['coverage_median']:>12.3f}{g['coverage_p10']:>9.3f}{g['overlap_median']:>12.3f}"
              f"{g['failed_solves']:>8}")
    print(f"{len(rows)} runs in {elapsed / 60:.1f} min on {args.workers} workers")
    if args.json:
        out = {"seeds": [args.seed_base, args.seed_base + args.seeds - 1], "duration_s": args.duration,
               "defaults": args.defaults, "planner_overrides": overrides, "camera": args.camera,
               "elapsed_s": round(elapsed, 1), "families": figures, "runs": rows}
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
