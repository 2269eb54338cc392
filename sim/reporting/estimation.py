"""What the team knew of each target, against the truth (camera detections only, docs/design.md §7).

- `first_detection_s`: the first camera detection the team fused.
- `reacquire_s {n, median, max}`: every gap between consecutive fused detections longer
  than LOSS_S (a loss long enough to matter: longer than a cloverleaf's passes leave the
  target unseen) is one loss; its length, from the last detection before it to the first
  after, is its re-acquisition time. `unrecovered`: losses still open at the end.
- `estimate_err_m {median, p95}`: the distance from the estimate (predicted to each
  simulator step) to the true target, from the first detection on.
- `consistency`: the fraction of those steps at which the truth lies inside the
  estimate's 2-sigma ellipse (Mahalanobis distance ≤ 2; a consistent Gaussian estimate
  reads 1 - e^-2 = 0.865).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

LOSS_S = 5.0


def _gaps(detections: list[float], end_s: float) -> tuple[list[float], int]:
    times = sorted(detections)
    gaps = [b - a for a, b in itertools.pairwise(times) if b - a > LOSS_S]
    open_end = 1 if times and end_s - times[-1] > LOSS_S else 0
    return gaps, open_end


def target_estimation(t_s: np.ndarray, truth_ne: np.ndarray, est: dict[str, Any], end_s: float) -> dict[str, Any]:
    """The figures of one target: truth (2, m) at times t_s, its `estimation` entry."""
    dets: list[float] = est.get("detections", [])
    first = min(dets) if dets else None
    gaps, unrecovered = _gaps(dets, end_s)
    rows = np.asarray(est.get("estimate", []), dtype=float).reshape(-1, 6)
    if first is not None:
        rows = rows[rows[:, 0] >= first - 1e-9]
    err: list[float] = []
    inside = 0
    if rows.size and first is not None:
        tn = np.interp(rows[:, 0], t_s, truth_ne[0])
        te = np.interp(rows[:, 0], t_s, truth_ne[1])
        d = np.stack([tn - rows[:, 1], te - rows[:, 2]], axis=1)
        err = np.hypot(d[:, 0], d[:, 1]).tolist()
        for (dn, de), (pnn, pne, pee) in zip(d, rows[:, 3:6], strict=True):
            P = np.array([[pnn, pne], [pne, pee]]) + np.eye(2) * 1e-9
            inside += float(np.array([dn, de]) @ np.linalg.solve(P, np.array([dn, de]))) <= 4.0
    return {
        "first_detection_s": first,
        "detections": len(dets),
        "reacquire_s": {"n": len(gaps), "median": float(np.median(gaps)) if gaps else None,
                        "max": float(max(gaps)) if gaps else None, "unrecovered": unrecovered},
        "estimate_err_m": {"median": float(np.median(err)) if err else None,
                           "p95": float(np.percentile(err, 95)) if err else None},
        "consistency": inside / len(err) if err else None,
    }


def estimation_figures(t_s: np.ndarray, target_ne: np.ndarray, ids: list[str], estimation: dict[str, Any],
                       end_s: float) -> dict[str, dict[str, Any]]:
    per = estimation.get("targets", {})
    return {tid: target_estimation(t_s, target_ne[j], per.get(tid, {}), end_s) for j, tid in enumerate(ids)}


def _f(v: Any, fmt: str) -> str:
    return "—" if v is None else format(v, fmt)


def estimation_rows(summary: dict[str, Any]) -> list[tuple[str, str, str, str, str, str]]:
    """Per target with camera figures: (id, first detection s, re-acquisitions n/median/max,
    estimate error median/p95 m, consistency, detections)."""
    rows = []
    for tid, t in summary.get("targets", {}).items():
        if "consistency" not in t:
            continue
        r, e = t["reacquire_s"], t["estimate_err_m"]
        lost = f"{r['n']}" + (f" (+{r['unrecovered']} open)" if r["unrecovered"] else "")
        rows.append((tid, _f(t["first_detection_s"], ".1f"),
                     f"{lost} / {_f(r['median'], '.1f')} / {_f(r['max'], '.1f')}",
                     f"{_f(e['median'], '.1f')} / {_f(e['p95'], '.1f')}", _f(t["consistency"], ".3f"),
                     str(t["detections"])))
    return rows


def estimation_text(summary: dict[str, Any]) -> list[str]:
    """The printed summary's lines of what the team knew (camera detections only)."""
    rows = estimation_rows(summary)
    if not rows:
        return []
    d = summary.get("detections") or {}
    out = [f"  camera detections: made {d.get('made')}, false alarms {d.get('false_alarms')}, lost {d.get('lost')}, "
           f"gated {sum((d.get('gated') or {}).values())}",
           f"  {'target':<10}{'first det s':>12}{'losses n/med/max s':>22}{'err med/p95 m':>15}{'consist.':>10}"]
    out += [f"  {tid:<10}{first:>12}{re:>22}{err:>15}{cons:>10}" for tid, first, re, err, cons, _n in rows]
    return out


def estimation_markdown(summary: dict[str, Any]) -> list[str]:
    rows = estimation_rows(summary)
    if not rows:
        return []
    out = ["", "## What the team knew (camera detections only)", "",
           "| target | first detection s | losses n / median / max s | estimate error median / p95 m | "
           "consistency (truth in 2σ) | detections fused |", "|---|---|---|---|---|---|"]
    return out + [f"| {' | '.join(r)} |" for r in rows]
