"""Families F and G (issue 28): the team finds and keeps its target with its own cameras.

  F  2 or 3 UAVs; one target known only to a cue of radius 150-400 m (uniform inside it,
     standing or walking at up to 1.5 m/s, the cue's speed bound 2 m/s), camera detections
     only (a faster target leaves the cue faster than two aircraft can sweep its growth).
     Each seed is also flown with fixes from the truth: F's "coverage after first detection"
     is compared with that run's coverage.
  G  2 UAVs; one target handed over driving at 5-10 m/s that, at 50-90 s, turns 45-120 deg
     either way or stops, while every detector is blind (4 s either side of the manoeuvre),
     so the team cannot see it happen; camera detections only.
Aircraft start 300-1000 m out (F: from the cue's centre; G: from the target), at 20 m/s,
100 ft apart from 300 ft. `families.py --families F,G` runs them (one run per seed, F two).
"""

from __future__ import annotations

import math
import random
from typing import Any

from cloverleaf.closed_loop import run_closed_loop
from cloverleaf.kernel.scenario import parse_scenario
from cloverleaf.kernel.search import SearchSettings
from cloverleaf.sim.reporting.summary import summarize

CAMERA_FAMILIES = "FG"


def _vehicles(rng: random.Random, n: int, near: float = 300.0, far: float = 1000.0) -> list[dict[str, Any]]:
    out = []
    for k in range(n):
        r, a = rng.uniform(near, far), rng.uniform(0, 2 * math.pi)
        out.append({"id": f"uav{k + 1}", "alt_m": round(91.44 + 30.48 * k, 2),
                    "initial": {"north_m": r * math.cos(a), "east_m": r * math.sin(a), "speed_m_s": 20.0,
                                "heading_deg": rng.uniform(-180.0, 180.0)}})
    return out


def camera_scenario(family: str, seed: int, duration_s: float) -> dict[str, Any]:
    rng = random.Random(f"{family}-{seed}")
    planner = {"samples_per_segment": 4}
    if family == "F":
        radius = rng.uniform(150.0, 400.0)
        r, a = radius * math.sqrt(rng.random()), rng.uniform(0, 2 * math.pi)
        speed = 0.0 if rng.random() < 0.5 else rng.uniform(0.0, 1.5)
        d = rng.uniform(0, 2 * math.pi)
        target = {"id": "tgt1", "north_m": r * math.cos(a), "east_m": r * math.sin(a),
                  "vel_north_m_s": speed * math.cos(d), "vel_east_m_s": speed * math.sin(d),
                  "cue": {"north_m": 0.0, "east_m": 0.0, "radius_m": radius, "vel_bound_m_s": 2.0}}
        return {"name": f"F{seed}", "duration_s": duration_s, "planner": planner,
                "vehicles": _vehicles(rng, rng.choice((2, 3))), "targets": [target]}
    speed, heading = rng.uniform(5.0, 10.0), rng.uniform(0, 2 * math.pi)
    t_m = rng.uniform(50.0, 90.0)
    p0 = (0.0, 0.0)
    p1 = (speed * t_m * math.cos(heading), speed * t_m * math.sin(heading))
    if rng.random() < 0.25:  # it stops
        pts = [p0, p1]
        what = "stops"
    else:
        turn = math.radians(rng.uniform(45.0, 120.0)) * rng.choice((-1, 1))
        far = speed * (duration_s - t_m + 10.0)
        pts = [p0, p1, (p1[0] + far * math.cos(heading + turn), p1[1] + far * math.sin(heading + turn))]
        what = f"turns {math.degrees(turn):+.0f} deg"
    target = {"id": "tgt1", "vel_north_m_s": speed * math.cos(heading), "vel_east_m_s": speed * math.sin(heading),
              "waypoints": [list(p) for p in pts], "speed_m_s": speed}
    return {"name": f"G{seed}", "duration_s": duration_s, "planner": planner,
            "estimation": {"accel_sigma_m_s2": 1.5},
            "detection": {"blind": [[t_m - 4.0, t_m + 4.0]]},
            "vehicles": _vehicles(rng, 2, 300.0, 600.0), "targets": [target], "what": what}


def run_camera(family: str, seed: int, duration_s: float, search: SearchSettings | None = None,
               truth_too: bool = True) -> dict[str, Any]:
    """One seed of F or G: the camera run's figures (and, for F, the same scenario on the truth)."""
    data = camera_scenario(family, seed, duration_s)
    what = data.pop("what", "")
    sc = parse_scenario(data, data["name"])
    out = summarize(run_closed_loop(sc, target_fixes="camera", search=search))
    t = out["targets"]["tgt1"]
    row: dict[str, Any] = {"family": family, "seed": seed, "n_uav": len(data["vehicles"]), "n_targets": 1, "what": what,
                           "coverage": [t["coverage"]], "overlap": [t["overlap"]],
                           "first_detection_s": t["first_detection_s"], "reacquire_s": t["reacquire_s"],
                           "estimate_err_m": t["estimate_err_m"], "consistency": t["consistency"],
                           "failed_solves": out["failed_solves"]}
    if family == "F":
        row["cue_radius_m"] = round(data["targets"][0]["cue"]["radius_m"], 1)
        if truth_too:
            truth = summarize(run_closed_loop(sc))
            row["coverage_truth"] = truth["targets"]["tgt1"]["coverage"]
    return row


def camera_figures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per family: the coverage figures, the first detection and the re-acquisitions."""
    import numpy as np

    cov = [c for r in rows for c in r["coverage"]]
    firsts = [r["first_detection_s"] for r in rows if r["first_detection_s"] is not None]
    losses = sum(r["reacquire_s"]["n"] + r["reacquire_s"]["unrecovered"] for r in rows)
    regained = sum(r["reacquire_s"]["n"] for r in rows)
    cons = [r["consistency"] for r in rows if r["consistency"] is not None]
    out: dict[str, Any] = {
        "n": len(rows), "coverage_median": float(np.median(cov)), "coverage_p10": float(np.percentile(cov, 10)),
        "overlap_median": float(np.median([o for r in rows for o in r["overlap"]])),
        "failed_solves": int(sum(r["failed_solves"] for r in rows)),
        "found": len(firsts), "first_detection_median_s": float(np.median(firsts)) if firsts else None,
        "losses": losses, "reacquired": regained, "reacquired_fraction": regained / losses if losses else None,
        "consistency_median": float(np.median(cons)) if cons else None}
    gaps = [r["coverage_truth"] - r["coverage"][0] for r in rows if "coverage_truth" in r]
    if gaps:
        out["coverage_truth_median"] = float(np.median([r["coverage_truth"] for r in rows if "coverage_truth" in r]))
        out["coverage_gap_median"] = float(np.median(gaps))  # truth minus camera, per seed
    return out
