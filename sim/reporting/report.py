"""`cloverleaf report`: the paper's figures and a one-page summary of a run, and the run
on a map.

Figures (matplotlib, PNG): paths with camera footprints and the first plan (paper
Fig. 4–7, 9), controls against time (Fig. 6), each UAV's distance to the target with the
in-view stretches bold (Fig. 8). The summary page lists the docs/design.md §7 figures, as Markdown
(`report.md`) and as one self-contained HTML file (`report.html`, `sim.reporting.html`).
`tracks.geojson` and `tracks.kml` put paths, first plans, footprints and target tracks on
a map (`sim.reporting.geo_export`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from cloverleaf.kernel.extras import missing_extra

try:
    import matplotlib
except ImportError as exc:
    raise missing_extra("matplotlib", "cloverleaf report") from exc

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from cloverleaf.sim.reporting.estimation import estimation_markdown
from cloverleaf.sim.reporting.geo_export import run_geojson, write_kml
from cloverleaf.sim.reporting.html import write_html
from cloverleaf.sim.reporting.metrics import ranges_m
from cloverleaf.sim.reporting.plot import plot_run
from cloverleaf.sim.reporting.record import RunRecord, save_record
from cloverleaf.sim.reporting.summary import summarize, view_matrix


def plot_controls(rec: RunRecord, path: Path) -> None:
    fig, (ax_b, ax_a) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    t = rec.t_s
    for vid, tr in rec.tracks.items():
        ax_b.plot(t, np.degrees(tr.bank_rad), label=vid, lw=1)
        accel = np.gradient(tr.states[2], t)
        ax_a.plot(t, accel, label=vid, lw=1)
    ax_b.set_ylabel("bank [deg]")
    ax_a.set_ylabel("acceleration [m/s²]")
    ax_a.set_xlabel("mission time [s]")
    for ax in (ax_b, ax_a):
        ax.grid(True, alpha=0.3)
    ax_b.legend(fontsize=8, loc="upper right")
    ax_b.set_title(f"{rec.scenario.name}: controls flown")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_ranges(rec: RunRecord, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(8, 4))
    n_targets = len(rec.scenario.targets)
    views = np.any([view_matrix(rec, j) for j in range(n_targets)], axis=0)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (vid, tr) in enumerate(rec.tracks.items()):
        r = np.min([ranges_m(tr, rec.target_ne[j]) for j in range(n_targets)], axis=0)
        c = colors[i % len(colors)]
        ax.plot(rec.t_s, r, color=c, lw=0.8, label=vid)
        ax.plot(rec.t_s, np.where(views[i], r, np.nan), color=c, lw=3.0)
    ax.set_xlabel("mission time [s]")
    ax.set_ylabel("distance to the nearest target [m]")
    ax.set_title("distance to the target; bold where the target is in view (paper Fig. 8)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(v: Any, spec: str = ".3f") -> str:
    return "—" if v is None else format(v, spec)


def _simulated(summary: dict[str, Any]) -> str:
    cut = summary.get("interrupted")
    if cut:
        return (f"**interrupted at {cut['at_s']:g} s of {cut['of_s']:g} s ({cut['why']})**: the run was cut, "
                f"{cut['at_s']:g} s simulated")
    return f"{summary['duration_s']:g} s simulated"


def write_report(rec: RunRecord, out_dir: str | Path, summary: dict[str, Any] | None = None) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = summary or summarize(rec)
    save_record(rec, out / "record.json")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot_run(rec, out / "paths.png", summary=summary)
    plot_controls(rec, out / "controls.png")
    plot_ranges(rec, out / "ranges.png")
    sm = summary["solve_ms"]
    lines = [
        f"# cloverleaf run: {summary['scenario']} ({summary['scheme']})",
        "",
        f"{len(rec.tracks)} UAV(s), {_simulated(summary)} in {summary['wall_s']:.1f} s of wall time.",
        "",
        "| figure | value |",
        "|---|---|",
        f"| coverage after first sight | {_fmt(summary['coverage'])} |",
        f"| overlap (two or more see it) | {_fmt(summary['overlap'])} |",
        f"| first sight | {_fmt(summary['first_sight_s'], '.1f')} s |",
        f"| largest range after first sight | {_fmt(summary['max_range_m'], '.0f')} m |",
        f"| replans / failed solves / fallbacks | {summary['replans']} / {summary['failed_solves']} / "
        f"{summary.get('fallbacks', 0)} |",
        f"| solve time median / p95 / max | {_fmt(sm['median'], '.2f')} / {_fmt(sm['p95'], '.2f')} / "
        f"{_fmt(sm['max'], '.2f')} ms |",
    ]
    if "window" in summary:
        w = summary["window"]
        lines.append(f"| window {w['from_s']:g}–{w['to_s']:g} s coverage / overlap | {w['coverage']:.3f} / "
                     f"{w['overlap']:.3f} |")
    if len(summary.get("targets", {})) > 1:
        lines += ["", f"Worst-served target: coverage {_fmt(summary['coverage_min'])} (the table above gives means).",
                  "", "| target | coverage | overlap | first sight s | max range m |", "|---|---|---|---|---|"]
        lines += [f"| {tid} | {_fmt(tf['coverage'])} | {_fmt(tf['overlap'])} | {_fmt(tf['first_sight_s'], '.1f')} | "
                  f"{_fmt(tf['max_range_m'], '.0f')} |" for tid, tf in summary["targets"].items()]
    lines += ["", "| UAV | coverage | first sight s | max range m | replans | failed | median solve ms |",
              "|---|---|---|---|---|---|---|"]
    for vid, pv in summary["per_vehicle"].items():
        lines.append(f"| {vid} | {_fmt(pv['coverage'])} | {_fmt(pv['first_sight_s'], '.1f')} | "
                     f"{_fmt(pv['max_range_m'], '.0f')} | {pv['replans']} | {pv['failed_solves']} | "
                     f"{_fmt(pv['solve_ms']['median'], '.2f')} |")
    lines += estimation_markdown(summary)
    if summary.get("refused") is not None:
        lines += ["", "## Messages dropped at the door", "", "| process | dropped | reasons |", "|---|---|---|"]
        lines += [f"| {who} | {sum(r.values())} | {', '.join(f'{why}: {n}' for why, n in r.items()) or '—'} |"
                  for who, r in summary["refused"].items()]
    lines += ["", "## Paths, footprints and the first plan", "", "![paths](paths.png)", "",
              "## Controls", "", "![controls](controls.png)", "",
              "## Distance to the target", "", "![ranges](ranges.png)", ""]
    lines += ["## On a map", "", "`tracks.geojson` (QGIS, geojson.io; RFC 7946) and `tracks.kml` (Google Earth: "
              "the time slider replays the run).", ""]
    page = out / "report.md"
    page.write_text("\n".join(lines))
    (out / "tracks.geojson").write_text(json.dumps(run_geojson(rec)))
    write_kml(rec, out / "tracks.kml")
    write_html(page, f"cloverleaf run: {summary['scenario']}")
    return page
