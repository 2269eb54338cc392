"""Paper-style figure of a run: top-down paths, footprints, first plan, view timeline.

matplotlib (Agg backend, no screen needed) draws it; the layout follows the paper's
Fig. 4–9: target track with 'x' marks, UAV paths dashed, camera footprints dotted at the
same marks, the first plan as '+' symbols, and below, who sees the target when.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cloverleaf.kernel.extras import missing_extra

try:
    import matplotlib
except ImportError as exc:
    raise missing_extra("matplotlib", "plotting a run") from exc

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from cloverleaf.sim.reporting.metrics import footprint_at
from cloverleaf.sim.reporting.record import RunRecord
from cloverleaf.sim.reporting.summary import view_matrix


def _runs(mask: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    """(start, width) spans where mask is True, for broken_barh."""
    spans, start = [], None
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.1
    for i, m in enumerate(mask):
        if m and start is None:
            start = t[i]
        if not m and start is not None:
            spans.append((start, t[i] - start))
            start = None
    if start is not None:
        spans.append((start, t[-1] - start + dt))
    return spans


def mark_indices(rec: RunRecord, every_s: float = 10.0) -> np.ndarray:
    """The samples at whole multiples of `every_s`: the figure's marks (and the map's footprints)."""
    return np.flatnonzero(np.isclose(np.mod(rec.t_s + 1e-9, every_s), 0.0, atol=rec.scenario.step_s / 2))


def plot_run(rec: RunRecord, path: str | Path, mark_every_s: float = 10.0,
             summary: dict[str, Any] | None = None) -> None:
    fig = plt.figure(figsize=(9, 10))
    ax = fig.add_axes((0.1, 0.30, 0.85, 0.65))
    several = len(rec.scenario.targets) > 1
    tl = fig.add_axes((0.16, 0.06, 0.79, 0.17) if several else (0.1, 0.06, 0.85, 0.17))
    t = rec.t_s
    marks = mark_indices(rec, mark_every_s)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j in range(rec.target_ne.shape[0]):
        tgt = rec.target_ne[j]
        ax.plot(tgt[1], tgt[0], "k-", lw=1.5, label="target" if j == 0 else None)
        ax.annotate(rec.scenario.targets[j].id, (tgt[1, 0], tgt[0, 0]), fontsize=8, xytext=(4, 4),
                    textcoords="offset points")
        ax.plot(tgt[1, marks], tgt[0, marks], "kx", ms=8)
    for i, (vid, tr) in enumerate(rec.tracks.items()):
        c = colors[i % len(colors)]
        ax.plot(tr.states[1], tr.states[0], "--", color=c, lw=1.2, label=f"{vid} path")
        ax.plot(tr.states[1, 0], tr.states[0, 0], "o", color=c)
        for k in marks:
            fp = footprint_at(tr, int(k))  # a gimbal's: where it pointed
            fp = np.vstack([fp, fp[:1]])
            ax.plot(fp[:, 1], fp[:, 0], ":", color=c, lw=1.0)
        first = rec.first_plans.get(vid)
        if first is not None:
            ax.plot(first.states[:, 1], first.states[:, 0], "+", color=c, ms=9, label=f"{vid} first plan")
    ax.set_xlabel("East [m]")
    ax.set_ylabel("North [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    title = rec.scenario.name
    if summary:
        title += f" — coverage {summary['coverage']:.3f}, overlap {summary['overlap']:.3f} ({summary['scheme']})"
        if len(summary.get("targets", {})) > 1:
            title += "\n" + ", ".join(f"{tid} {tf['coverage']:.3f}" for tid, tf in summary["targets"].items())
    ax.set_title(title)

    # one row per vehicle and target: who sees which target when
    rows: list[str] = []
    for j, spec in enumerate(rec.scenario.targets):
        views = view_matrix(rec, j)
        for i, vid in enumerate(rec.tracks):
            row = len(rows)
            tl.broken_barh(_runs(views[i], t), (row - 0.4, 0.8), color=colors[i % len(colors)])
            rows.append(f"{vid} → {spec.id}" if several else vid)
    tl.set_yticks(range(len(rows)), rows)
    tl.set_xlim(t[0], t[-1])
    tl.set_xlabel("mission time [s]")
    tl.set_title("target in view", fontsize=9)
    tl.grid(True, axis="x", alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
