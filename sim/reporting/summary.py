"""The docs/design.md §7 summary of a run record (exact indicator, sampled at the simulator step).

Every target is reported on its own (`targets: {id: {coverage, overlap, first_sight_s,
max_range_m}}`, each from that target's own first sight); the team's `coverage` and
`overlap` are the means over targets and `coverage_min` the worst-served target.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cloverleaf.sim.reporting.estimation import estimation_figures
from cloverleaf.sim.reporting.metrics import coverage_overlap, first_sight_index, in_view, percentiles_ms, ranges_m
from cloverleaf.sim.reporting.record import RunRecord


def view_matrix(rec: RunRecord, target: int = 0) -> np.ndarray:
    """(n_vehicles, m) booleans, vehicles in scenario order."""
    return np.array([in_view(tr, rec.target_ne[target]) for tr in rec.tracks.values()])


def _target_figures(rec: RunRecord, j: int, views: np.ndarray) -> dict[str, Any]:
    first = first_sight_index(views)
    cov, ovl = coverage_overlap(views, first)
    after = slice(first, None) if first is not None else slice(0, 0)
    # how far the nearest aircraft strayed from this target once it had been seen
    nearest = np.min([ranges_m(tr, rec.target_ne[j]) for tr in rec.tracks.values()], axis=0)[after]
    return {"coverage": cov, "overlap": ovl, "first_sight_s": None if first is None else float(rec.t_s[first]),
            "max_range_m": float(nearest.max()) if nearest.size else None}


def _window(rec: RunRecord, all_views: list[np.ndarray], window: tuple[float, float]) -> dict[str, Any]:
    a, b = int(np.searchsorted(rec.t_s, window[0])), int(np.searchsorted(rec.t_s, window[1]))
    per = {spec.id: dict(zip(("coverage", "overlap"), coverage_overlap(v, a, b), strict=True))
           for spec, v in zip(rec.scenario.targets, all_views, strict=True)}
    return {"from_s": window[0], "to_s": window[1], "coverage": float(np.mean([p["coverage"] for p in per.values()])),
            "overlap": float(np.mean([p["overlap"] for p in per.values()])),
            "coverage_min": min(p["coverage"] for p in per.values()), "targets": per}


def _median_p95(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"median": None, "p95": None}
    return {"median": float(np.median(values)), "p95": float(np.percentile(values, 95))}


def summarize(rec: RunRecord, window: tuple[float, float] | None = None) -> dict[str, Any]:
    """The docs/design.md §7 figures (exact indicator, sampled at the simulator step)."""
    all_views = [view_matrix(rec, j) for j in range(len(rec.scenario.targets))]
    targets = {spec.id: _target_figures(rec, j, v)
               for j, (spec, v) in enumerate(zip(rec.scenario.targets, all_views, strict=True))}
    seen_any = np.any(all_views, axis=0)  # (n_vehicles, m): the vehicle sees some target
    first = first_sight_index(seen_any)
    after = slice(first, None) if first is not None else slice(0, 0)
    per_vehicle: dict[str, dict[str, Any]] = {}
    all_times: list[float] = []
    for i, (vid, tr) in enumerate(rec.tracks.items()):
        st = rec.stats[vid]
        all_times += st.solve_times_s
        rng = np.min([ranges_m(tr, rec.target_ne[j]) for j in range(len(all_views))], axis=0)[after]
        own_first = first_sight_index(seen_any[i : i + 1])
        per_vehicle[vid] = {
            "coverage": coverage_overlap(seen_any[i : i + 1], first)[0],
            "first_sight_s": None if own_first is None else float(rec.t_s[own_first]),
            "max_range_m": float(rng.max()) if rng.size else None,  # from its nearest target
            "replans": st.replans,
            "failed_solves": st.failed_solves,
            "fallbacks": st.fallbacks,
            "safe_loiters": st.safe_loiters,
            "unconverged": st.unconverged,
            "iterations_median": float(np.median(st.iterations)) if st.iterations else None,
            "solve_ms": percentiles_ms(st.solve_times_s),
            "limit_violations": rec.limit_violations.get(vid, 0),
            "speed_saturations": rec.speed_saturations.get(vid, 0),
        }
    inner = rec.extra.mavlink or {}  # the simulated autopilots' inner loops, when flown through MAVLink
    flight = rec.extra.flight_model or {}  # flight-model airframes: their own inner loop
    footprint = rec.extra.footprint_err_m or {}
    for vid, pv in per_vehicle.items():
        pv["airframe"] = rec.scenario.vehicle(vid).airframe
        pv["clip_count"] = {"speed": pv["speed_saturations"], "command": pv["limit_violations"],
                            "bank": inner.get(vid, {}).get("bank_clips", 0),
                            "speed_refused": inner.get(vid, {}).get("speed_refused", 0),
                            "bank_rate": inner.get(vid, {}).get("bank_rate_clips", 0)
                            + flight.get(vid, {}).get("bank_rate_clips", 0)}
        pv["footprint_err_m"] = _median_p95(footprint.get(vid, []))
    rng_all = [pv["max_range_m"] for pv in per_vehicle.values() if pv["max_range_m"] is not None]
    firsts = [t["first_sight_s"] for t in targets.values() if t["first_sight_s"] is not None]
    out: dict[str, Any] = {
        "scenario": rec.scenario.name,
        "scheme": rec.scenario.planner.scheme,
        # the planner settings the scenario left unset, as chosen from it (kernel.planner_choice)
        "planner_choices": {k: c.as_dict() for k, c in rec.scenario.planner_choices.items()},
        "duration_s": rec.scenario.duration_s,
        "coverage": float(np.mean([t["coverage"] for t in targets.values()])),
        "overlap": float(np.mean([t["overlap"] for t in targets.values()])),
        "coverage_min": min(t["coverage"] for t in targets.values()),
        "first_sight_s": min(firsts) if firsts else None,
        "max_range_m": max(rng_all) if rng_all else None,
        "targets": targets,
        "replans": sum(pv["replans"] for pv in per_vehicle.values()),
        "failed_solves": sum(pv["failed_solves"] for pv in per_vehicle.values()),
        "fallbacks": sum(pv["fallbacks"] for pv in per_vehicle.values()),
        "safe_loiters": sum(pv["safe_loiters"] for pv in per_vehicle.values()),
        "unconverged": sum(pv["unconverged"] for pv in per_vehicle.values()),
        "solve_ms": percentiles_ms(all_times),
        "wall_s": rec.wall_s,
        "wall_per_sim_s": rec.wall_s / rec.scenario.duration_s,
        "per_vehicle": per_vehicle,
        # how often the simulator or the inner loop had to clip what it was asked to fly: steps
        # ending outside the speed band, accel/bank commands outside the envelope, roll
        # commands beyond the bank limit and steps held back by the roll-rate limit
        "clip_count": {k: sum(pv["clip_count"][k] for pv in per_vehicle.values())
                       for k in ("speed", "command", "bank", "bank_rate")},
        # the planner's predicted footprint centre (roll-and-heading camera, planned height)
        # against the true one (full attitude, true height), over every vehicle's samples
        "footprint_err_m": _median_p95([e for errs in footprint.values() for e in errs]),
    }
    cut = rec.extra.interruption(rec.scenario.duration_s)
    if cut:  # the record ends before the mission's duration: say so wherever its duration is said
        out["interrupted"] = cut
    if window is not None:
        out["window"] = _window(rec, all_views, window)
    if rec.extra.estimation is not None:  # camera detections only: what the team knew of each target
        est = estimation_figures(rec.t_s, rec.target_ne, list(targets), rec.extra.estimation,
                                 float(rec.t_s[-1]) if rec.t_s.size else 0.0)
        for tid, figs in est.items():
            targets[tid].update(figs)
        out["detections"] = {k: rec.extra.estimation.get(k) for k in ("made", "false_alarms", "lost", "gated")}
    if rec.extra.sim_refused is not None:  # a run over the mesh: what each process refused, by reason
        out["refused"] = {"sim": rec.extra.sim_refused, **(rec.extra.agent_refused or {})}
    if rec.extra.commands:  # agents flying through autopilots: their commands, confirmed or not
        out["commands"] = rec.extra.commands
    return out
