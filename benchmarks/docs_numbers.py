"""Render docs/numbers.md from the measured figures in benchmarks/results/*.json.

    python benchmarks/docs_numbers.py                    # rewrite docs/numbers.md
    python benchmarks/docs_numbers.py --check            # exit 1 if docs/numbers.md is out of date
    python benchmarks/docs_numbers.py --results DIR --out FILE

A pure function of the results directory (no dates, clocks or machine names): tests/test_docs.py
regenerates and compares it. A missing results file is left out; an unknown one is listed, unrendered.
"""

from __future__ import annotations

import argparse
import json
import runpy
import statistics
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
COMMAND = "python benchmarks/docs_numbers.py"

# the floors of docs/design.md §8: (coverage at least, overlap at most)
FLOORS: dict[str, tuple[float, float | None]] = {
    "case1": (0.99, None), "case2": (0.45, None), "case3": (0.86, None), "case4": (0.95, 0.03), "case5": (0.55, None)}


def f3(x: Any) -> str:
    return "—" if x is None else f"{x:.3f}"


def f1(x: Any) -> str:
    return "—" if x is None else f"{x:.1f}"


def span(values: list[float], fmt: Callable[[Any], str] = f3, median: bool = True) -> str:
    lo, hi = min(values), max(values)
    text = fmt(lo) if fmt(lo) == fmt(hi) else f"{fmt(lo)}–{fmt(hi)}"
    return f"{text} ({fmt(statistics.median(values))})" if median and len(values) > 2 else text


def count(values: list[int]) -> str:
    return f"{min(values)}" if min(values) == max(values) else f"{min(values)}–{max(values)}"


def table(head: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head), *("| " + " | ".join(r) + " |" for r in rows), ""]


def ok(flag: bool) -> str:
    return "✔" if flag else "✘"


def paper_cases(res: dict[str, Any]) -> list[str]:
    rows = []
    for name, (cov_floor, ovl_ceiling) in FLOORS.items():
        d = res.get(f"{name}.json")
        if d is None:
            continue
        met = d["coverage"] >= cov_floor and (ovl_ceiling is None or d["overlap"] <= ovl_ceiling)
        floor = f"≥ {cov_floor}" + ("" if ovl_ceiling is None else f", ≤ {ovl_ceiling}")
        clips = sum(v.get("speed_saturations", 0) for v in d["per_vehicle"].values())
        rows.append([name, f3(d["coverage"]), f3(d["overlap"]), f1(d["first_sight_s"]), f"{d['max_range_m']:.0f}",
                     f"{f1(d['solve_ms']['median'])} / {f1(d['solve_ms']['p95'])}", str(d["replans"]),
                     str(d["failed_solves"]), str(clips), f"{d['wall_per_sim_s']:.3f}", f"{floor} {ok(met)}"])
    return [
        "## Paper cases", "",
        "`cloverleaf run scenarios/caseN.toml --json benchmarks/results/caseN.json` (one process, lockstep, "
        "the exact indicator at the 0.1 s simulator step; docs/design.md §7 defines the figures, §8 the cases "
        "and floors). Speed clips: simulator steps held at the edge of the speed band.", "",
        *table(["case", "coverage", "overlap", "first sight s", "max range m", "solve ms median / p95", "replans",
                "failed solves", "speed clips", "wall s per sim s", "floor"], rows),
    ]


def solve(d: dict[str, Any]) -> list[str]:
    rows = [[c["case"], str(c["solves"]), f1(c["solve_ms"]["median"]), f1(c["solve_ms"]["p95"]),
             f1(c["iterations"]["median"]), f"{c['slsqp_ms']['median']:.0f}", f"{c['speedup']:.0f}×"]
            for c in d["cases"]]
    return [
        "## Solve time", "",
        "`python benchmarks/solve.py --json F`: every recorded NLP of cases 2 and 4 solved again; SLSQP "
        "(finite differences) on a sample of the same NLPs, paired.", "",
        *table(["case", "NLPs", "median ms", "p95 ms", "median iterations", "SLSQP median ms", "speed-up"], rows),
        f"All: median {f1(d['solve_ms']['median'])} ms, p95 {f1(d['solve_ms']['p95'])} ms; "
        f"SLSQP {d['slsqp_ms']['median']:.0f} ms, {d['speedup']:.0f}× slower.", "",
    ]


def compile_flags(d: dict[str, Any]) -> list[str]:
    rows = [[r["level"], f1(r["compile_s"]), f1(r["solve_ms_median"]), f1(r["solve_ms_p95"]), f3(r["coverage"]),
             f3(r["overlap"])] for r in d["rows"]]
    return ["## Compiler flags", "", "`python benchmarks/compile_flags.py --levels O1,O2,O1,O2` (case 4; "
            "gcc optimisation level of the compiled NLP, run alternately).", "",
            *table(["level", "compile s", "solve median ms", "p95 ms", "coverage", "overlap"], rows)]


def mesh(d: dict[str, Any]) -> list[str]:
    rows = [[str(r["n"]), f"{r['received']} / {r['expected']}", f"{r['median']:.2f}", f"{r['p99']:.2f}",
             f"{r['max']:.2f}"] for r in d["latency_by_agents"]]
    la = d["launch"]
    return ["## Mesh", "", "`python benchmarks/mesh.py --json F`: plan latency on loopback through the router, "
            "publication to intake.", "",
            *table(["agents", "plans received / expected", "median ms", "p99 ms", "max ms"], rows),
            f"Plan message: {d['plan_bytes']} bytes. Lockstep case-4 launch: {la['mission_wall_s']:.1f} s of "
            f"wall time for the {la['duration_s']:.0f} s mission ({la['total_wall_s']:.1f} s with start-up), "
            f"coverage {f3(la['coverage'])}, overlap {f3(la['overlap'])}.", ""]


def scale(d: dict[str, Any]) -> list[str]:
    rows = [[str(r["n"]), r["scheme"], r["scenario"], f1(r["solve_ms_median"]), f1(r["solve_ms_p95"]),
             f1(r.get("iterations_median")), f"{r['ms_per_iteration']:.2f}" if "ms_per_iteration" in r else "—",
             f3(r["coverage"]), f3(r["overlap"]),
             "—" if r.get("wall_per_sim_s") is None else f"{r['wall_per_sim_s']:.3f}"] for r in d["rows"]]
    g = d["growth_2_to_8"]
    return ["## Scale", "", "`python benchmarks/scale.py --json F --plot P`: distributed solve times re-solved "
            "from the recorded NLPs, interleaved across rows; central = the joint NLP timed in its run; wall = the "
            "lockstep `cloverleaf launch`, start-up included.", "",
            *table(["N", "scheme", "scenario", "solve median ms", "p95 ms", "median iterations", "ms per iteration",
                    "coverage", "overlap", "launch wall s per sim s"], rows),
            "Median solve growth from N = 2 to 8: " + ", ".join(f"{k} {v:.2f}×" for k, v in g.items()) + ".", ""]


def overlap(res: dict[str, Any]) -> list[str]:
    rows = []
    for name in sorted(n for n in res if n.startswith("overlap_")):
        d = res[name]
        rows.append([d["scenario"], d["scheme"], f"{f3(d['coverage']['mean'])} ({f3(d['coverage']['min'])})",
                     f"{f3(d['overlap']['mean'])} ({f3(d['overlap']['max'])})",
                     f"≥ {d.get('floor', 0.99)}, ≤ {d.get('ceiling', 0.10)}", f"{d['both_met']} of {d['runs']}",
                     str(d["failed_solves"])])
    if not rows:
        return []
    return ["## Several UAVs on one target", "", "`python benchmarks/overlap.py SCENARIO --angles 0,22.5,…,337.5 "
            "--json F`: the shipped start and its copies rotated about the target, one closed-loop run each; "
            "met: runs with coverage and overlap both within the criterion.", "",
            *table(["scenario", "scheme", "coverage mean (worst)", "overlap mean (worst)", "criterion", "met",
                    "failed solves"], rows)]


def families(d: dict[str, Any]) -> list[str]:
    runs = {fam: [r for r in d["runs"] if r["family"] == fam] for fam in d["families"]}
    rows = [[fam, count([r["n_uav"] for r in runs[fam]]), count([r["n_targets"] for r in runs[fam]]),
             f1(max(r["wind_m_s"] for r in runs[fam])), str(s["n"]),
             *(f3(s[k]) for k in ("coverage_median", "coverage_p10", "overlap_median")), str(s["failed_solves"])]
            for fam, s in d["families"].items()]
    lo, hi = d["seeds"]
    what = (("what a user gets", " --defaults", "no `[planner]` table: every setting chosen from the scenario")
            if d.get("defaults") else ("as the README recommended", "", "4 samples per team, 30 s in wind"))
    return [f"## Scenario families: {what[0]}", "", f"`python benchmarks/families.py{what[1]} --json F`: seeded "
            f"random scenarios, seeds {lo}–{hi} per family, {d['duration_s']:.0f} s missions, per-target coverage; "
            f"{what[2]}; planner overrides: {d['planner_overrides'] or 'none'}. Wall time "
            f"{d['elapsed_s'] / 60:.1f} min.", "",
            *table(["family", "UAVs", "targets", "wind up to m/s", "runs", "coverage median", "p10",
                    "overlap median", "failed solves"], rows)]


def handover(d: dict[str, Any]) -> list[str]:
    rows = [[r["from"], f3(r["coverage"]), f3(r["overlap"]), str(r["failed_solves"])] for r in d["rows"]]
    return ["## Wind from every side", "", f"`python benchmarks/handover.py --json F`: case 4 in a "
            f"{d['knots']:.0f} kt wind from each compass point, with `case4_wind`'s settings.", "",
            *table(["wind from", "coverage", "overlap", "failed solves"], rows),
            f"Worst coverage {f3(d['coverage_min'])}, largest overlap {f3(d['overlap_max'])}.", ""]


def fidelity(d: dict[str, Any]) -> list[str]:
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in d["rows"]:
        groups.setdefault((r["scenario"], r["flight_model"]), []).append(r)
    rows = []
    for (scen, model), rs in groups.items():
        rows.append([scen, model, str(len(rs)), span([r["coverage"] for r in rs]),
                     span([r["overlap"] for r in rs], median=False),
                     span([r["max_range_m"] for r in rs], lambda x: f"{x:.0f}", median=False),
                     span([r["clip_count"]["bank_rate"] for r in rs], lambda x: f"{x:.0f}", median=False),
                     span([r["clip_count"]["speed"] for r in rs], lambda x: f"{x:.0f}", median=False),
                     span([r["footprint_err_m_median"] for r in rs], f1, median=False) + " / "
                     + span([r["footprint_err_m_p95"] for r in rs], lambda x: f"{x:.0f}", median=False)])
    return ["## Kinematic model against JSBSim", "", f"`python benchmarks/fidelity.py --repeats 3 --json F`: every "
            f"run `cloverleaf launch SCENARIO --link {d['link']}`, lockstep; the kinematic rows fly the same files "
            "with `airframe = \"kinematic\"`. Ranges over the runs, median in brackets (docs/flight-model.md).", "",
            *table(["scenario", "flight model", "runs", "coverage", "overlap", "max range m", "bank-rate clips",
                    "speed clips", "footprint err m p50 / p95"], rows)]


def field(d: dict[str, Any]) -> list[str]:
    groups: dict[tuple[str, bool], list[dict[str, Any]]] = {}
    for r in d["rows"]:
        groups.setdefault((r["scenario"], r["override"]), []).append(r)
    rows = []
    for (scen, override), rs in groups.items():
        rows.append([scen, "uav1 in FBWA 40–60 s" if override else "—", str(len(rs)),
                     span([r["coverage"] for r in rs]), span([r["overlap"] for r in rs], median=False),
                     span([r["coverage_41_60"] for r in rs], median=False),
                     span([r["wall_s"] for r in rs], f1, median=False)])
    return ["## Field rehearsal", "", "`python benchmarks/field.py --repeats 5 --json F`: `cloverleaf launch "
            "SCENARIO --field` (docs/field.md §4); override: a ground station takes uav1 to FBWA at 40 s "
            "and back to GUIDED at 60 s.", "",
            *table(["scenario", "override", "runs", "coverage", "overlap", "coverage 41–60 s", "wall s"], rows)]


def case3_study(d: dict[str, Any]) -> list[str]:
    rows = [[f1(r["t_s"]), f"{r['cold_cost']:.2f}", f"{r['min_cost']:.2f}", f3(r["min_cost_coverage"]),
             f3(r["best_coverage"]), f"{r['best_coverage_cost']:.2f}", str(r["converged"])] for r in d["rows"]]
    return ["## Case 3: objective or solver?", "", f"`python benchmarks/case3_study.py --json F`: recorded "
            f"replans of {d['scenario']} re-solved from {d['starts']} random warm starts each; coverage is the "
            "fraction of the horizon with the target in view.", "",
            *table(["replan at s", "cold-start cost", "lowest cost", "its coverage", "best coverage",
                    "its cost", "converged"], rows)]


def flood(d: dict[str, Any]) -> list[str]:
    rows = [[r["run"], f"{r['mission_wall_s']:.2f}", f3(r["coverage"]), f3(r["overlap"]), f"{r['flood_rate_hz']:.0f}",
             " / ".join(str(sum((r["refused"] or {}).get(w, {}).values())) for w in ("sim", "uav1", "uav2")),
             " / ".join(str(r["logs_bytes"][w]) for w in ("uav1", "uav2"))] for r in d["rows"]]
    return ["## A flood of plans", "", f"`python benchmarks/flood.py --rate {d['rate']:g} --seconds {d['seconds']:g} "
            "--json F`: case 4, lockstep, the simulator and two agents on a real mesh; a forger outside the team "
            "publishes copies of a plausible plan (the rate column is what it reached).", "",
            *table(["run", "mission wall s", "coverage", "overlap", "flood /s", "dropped sim / uav1 / uav2",
                    "log bytes uav1 / uav2"], rows)]


def cold_start(d: dict[str, Any]) -> list[str]:
    firsts = ", ".join(f"{v} {s:.1f}" for v, s in d["first_plan_s"].items())
    swaps = ", ".join(f"{s['after_s']} s ({s['sx_solves']} SX solves)" for s in d["swaps"]) or "none in the run"
    return ["## From an empty compile cache", "", f"`python benchmarks/cold_start.py --busy {d['busy_loops']} "
            f"--clock {d.get('clock', 'lockstep')} --json F`: `cloverleaf launch scenarios/{d['scenario']}.toml` "
            "with an empty cache and "
            f"{d['busy_loops']} busy loops, then again warm.", "",
            *table(["first plan after launch start, s", "compiled library swapped in", "cold coverage / overlap",
                    "warm coverage / overlap"],
                   [[firsts, swaps, f"{f3(d['cold']['coverage'])} / {f3(d['cold']['overlap'])}",
                     f"{f3(d['warm']['coverage'])} / {f3(d['warm']['overlap'])}"]])]


SECTIONS: list[tuple[str, Callable[[dict[str, Any]], list[str]]]] = [
    ("solve.json", solve), ("compile_flags.json", compile_flags), ("mesh.json", mesh), ("scale.json", scale),
    ("families_defaults.json", families), ("families.json", families), ("handover.json", handover),
    ("fidelity.json", fidelity), ("field.json", field), ("case3_study.json", case3_study), ("flood.json", flood),
    ("cold_start.json", cold_start),
]
SECTIONS += runpy.run_path(str(ROOT / "benchmarks" / "numbers_camera.py"))["CAMERA_SECTIONS"]  # F, G, search
_GIMBAL = runpy.run_path(str(ROOT / "benchmarks" / "numbers_gimbal.py"))  # issue 29
GROUPS: list[tuple[Callable[[str], bool], Callable[[dict[str, Any]], list[str]]]] = [
    (lambda n: n in {f"{c}.json" for c in FLOORS}, paper_cases), (lambda n: n.startswith("overlap_"), overlap),
    *_GIMBAL["GROUPS"]]
SECTIONS += _GIMBAL["SECTIONS"]


def render(results: Path) -> str:
    """The whole of docs/numbers.md from the JSON files in `results`."""
    res = {p.name: json.loads(p.read_text()) for p in sorted(Path(results).glob("*.json"))}
    out = ["# Numbers", "",
           f"<!-- GENERATED by `{COMMAND}` from benchmarks/results/*.json: do not edit by hand. -->", "",
           f"Generated by `{COMMAND}` from the JSON files in `benchmarks/results/`; `tests/test_docs.py` "
           "fails when this page and those files disagree. To update a figure, re-run the benchmark that "
           "writes its JSON (the command above each table, with `--json benchmarks/results/NAME.json`), then "
           "this script. Timings are from the 2-core development machine, whose speed drifts by up to 2× "
           "within the hour: compare them only within one table. The closed loop is sensitive to small "
           "numerical differences, so a single run's coverage moves by about ±0.02 between settings.", ""]
    used: set[str] = set()
    for match, fn in GROUPS:
        names = [n for n in res if match(n)]
        if names:
            out += fn({n: res[n] for n in names})
            used |= set(names)
    for name, fn in SECTIONS:
        if name in res:
            out += fn(res[name])
            used.add(name)
    rest = sorted(set(res) - used)
    if rest:
        out += ["## Not rendered", "", "Results files this script has no table for: "
                + ", ".join(f"`{n}`" for n in rest) + ".", ""]
    return "\n".join(out).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", type=Path, default=ROOT / "benchmarks" / "results")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "numbers.md")
    ap.add_argument("--check", action="store_true", help="exit 1 if --out differs from what would be written")
    args = ap.parse_args(argv)
    text = render(args.results)
    if args.check:
        same = args.out.exists() and args.out.read_text() == text
        print(f"{args.out}: {'up to date' if same else 'out of date; run ' + COMMAND}")
        return 0 if same else 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
