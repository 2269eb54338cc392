"""docs/numbers.md's tables of camera detections only (issue 28): families F and G, and the
search benchmark; `benchmarks/docs_numbers.py` renders them."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def f3(x: Any) -> str:
    return "—" if x is None else f"{x:.3f}"


def f1(x: Any) -> str:
    return "—" if x is None else f"{x:.1f}"


def table(head: list[str], rows: list[list[str]]) -> list[str]:
    return [f"| {' | '.join(head)} |", f"|{'---|' * len(head)}", *(f"| {' | '.join(r)} |" for r in rows), ""]


def camera_families(d: dict[str, Any]) -> list[str]:
    rows = []
    for fam, s in d["families"].items():
        rows.append([fam, str(s["n"]), f3(s["coverage_median"]), f3(s["coverage_p10"]), f3(s["overlap_median"]),
                     f"{s['found']}/{s['n']}", f1(s["first_detection_median_s"]),
                     f"{s['reacquired']}/{s['losses']}", f3(s["consistency_median"]),
                     f3(s.get("coverage_truth_median")) if "coverage_truth_median" in s else "—"])
    lo, hi = d["seeds"]
    return ["## Camera detections only: families F and G", "",
            f"`python benchmarks/families.py --families F,G --seeds {hi - lo + 1} --json F` "
            f"(benchmarks/camera_families.py): seeds {lo}–{hi}, {d['duration_s']:.0f} s missions; F a target known "
            "only to a 150–400 m cue, G one that turns 45–120° or stops while every detector is blind "
            "(docs/design.md §13). Coverage from first sight; F is also flown on truth fixes.", "",
            *table(["family", "runs", "coverage median", "p10", "overlap median", "found", "first detection median s",
                    "losses re-acquired", "consistency median", "F on truth: coverage median"], rows)]


def search_patterns(d: dict[str, Any]) -> list[str]:
    lo, hi = d["seeds"]
    rows = [[name, f"{p['found']}/{p['of']}", f1(p["first_detection_median_s"]), f3(p["coverage_median"])]
            for name, p in d["patterns"].items()]
    return ["## Search: cloverleaf's against the expanding square", "",
            f"`python benchmarks/search.py --seeds {hi - lo + 1} --json F`: family F seeds {lo}–{hi}, the same "
            "aircraft, planner and detector; a seed never found counts as found at the mission's end.", "",
            *table(["search", "found", "first detection median s", "coverage median"], rows)]



CAMERA_SECTIONS: list[tuple[str, Callable[[dict[str, Any]], list[str]]]] = [
    ("families_camera.json", camera_families), ("search.json", search_patterns)]
