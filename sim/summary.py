"""The SPEC §7 summary of a run record (exact indicator, sampled at the simulator step)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.metrics import coverage_overlap, first_sight_index, in_view, percentiles_ms, ranges_m
from sim.record import RunRecord


def view_matrix(rec: RunRecord, target: int = 0) -> np.ndarray:
    """(n_vehicles, m) booleans, vehicles in scenario order."""
    return np.array([in_view(tr, rec.target_ne[target]) for tr in rec.tracks.values()])


def summarize(rec: RunRecord, window: tuple[float, float] | None = None) -> dict[str, Any]:
    """The SPEC §7 figures (exact indicator, sampled at the simulator step)."""
    views = view_matrix(rec, 0)
    first = first_sight_index(views)
    cov, ovl = coverage_overlap(views, first)
    after = slice(first, None) if first is not None else slice(0, 0)
    per_vehicle: dict[str, dict[str, Any]] = {}
    all_times: list[float] = []
    for i, (vid, tr) in enumerate(rec.tracks.items()):
        st = rec.stats[vid]
        all_times += st.solve_times_s
        rng = ranges_m(tr, rec.target_ne[0])[after]
        own_first = first_sight_index(views[i : i + 1])
        per_vehicle[vid] = {
            "coverage": coverage_overlap(views[i : i + 1], first)[0],
            "first_sight_s": None if own_first is None else float(rec.t_s[own_first]),
            "max_range_m": float(rng.max()) if rng.size else None,
            "replans": st.replans,
            "failed_solves": st.failed_solves,
            "fallbacks": st.fallbacks,
            "iterations_median": float(np.median(st.iterations)) if st.iterations else None,
            "solve_ms": percentiles_ms(st.solve_times_s),
            "limit_violations": rec.limit_violations.get(vid, 0),
            "speed_saturations": rec.speed_saturations.get(vid, 0),
        }
    rng_all = [pv["max_range_m"] for pv in per_vehicle.values() if pv["max_range_m"] is not None]
    out: dict[str, Any] = {
        "scenario": rec.scenario.name,
        "scheme": rec.scenario.planner.scheme,
        "duration_s": rec.scenario.duration_s,
        "coverage": cov,
        "overlap": ovl,
        "first_sight_s": None if first is None else float(rec.t_s[first]),
        "max_range_m": max(rng_all) if rng_all else None,
        "replans": sum(pv["replans"] for pv in per_vehicle.values()),
        "failed_solves": sum(pv["failed_solves"] for pv in per_vehicle.values()),
        "fallbacks": sum(pv["fallbacks"] for pv in per_vehicle.values()),
        "solve_ms": percentiles_ms(all_times),
        "wall_s": rec.wall_s,
        "wall_per_sim_s": rec.wall_s / rec.scenario.duration_s,
        "per_vehicle": per_vehicle,
    }
    if window is not None:
        a, b = np.searchsorted(rec.t_s, window[0]), np.searchsorted(rec.t_s, window[1])
        wc, wo = coverage_overlap(views, int(a), int(b))
        out["window"] = {"from_s": window[0], "to_s": window[1], "coverage": wc, "overlap": wo}
    return out
