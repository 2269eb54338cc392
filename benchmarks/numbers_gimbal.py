"""docs/numbers.md's tables of the gimballed camera (issue 29): the shipped gimbal scenarios
and family E with gimbals; `benchmarks/docs_numbers.py` renders them."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.numbers_camera import f3, table  # one table format for docs/numbers.md

RUNS = {"gimbal_case2.json": ("case2_gimbal", 0.95), "gimbal_three_uav_two_targets.json":
        ("three_uav_two_targets_gimbal", 0.90)}


def gimbal_runs(res: dict[str, Any]) -> list[str]:
    rows = []
    for name, (scenario, floor) in RUNS.items():
        d = res.get(name)
        if d is not None:
            met = "met" if d["coverage_min"] >= floor else "**not met**"
            rows.append([f"`scenarios/{scenario}.toml`", f3(d["coverage"]), f3(d["coverage_min"]), f3(d["overlap"]),
                         f"{d['first_sight_s']:.1f}", f"{d['max_range_m']:.0f}", str(d["failed_solves"]),
                         f"≥ {floor} {met}"])
    return ["## Gimballed camera: shipped scenarios", "",
            "`cloverleaf run scenarios/NAME.toml --json F` (one process, lockstep): every aircraft's camera on a "
            "gimbal (tilt limit 60°, the default 0.25 m/px resolution limit, docs/design.md §14); coverage counted "
            "from the gimbal's actual angles. Floors from issue 29 (worst-served target).", "",
            *table(["scenario", "coverage", "worst target", "overlap", "first sight s", "max range m", "failed solves",
                    "floor"], rows)]


def gimbal_families(d: dict[str, Any]) -> list[str]:
    lo, hi = d["seeds"]
    rows = [[fam, str(s["n"]), f3(s["coverage_median"]), f3(s["coverage_p10"]), f3(s["overlap_median"]),
             str(s["failed_solves"])] for fam, s in d["families"].items()]
    return ["## Gimballed camera: scenario families", "",
            f"`python benchmarks/families.py --families E --camera gimbal --seeds {hi - lo + 1} --workers 1 --json F`: "
            f"seeds {lo}–{hi}, {d['duration_s']:.0f} s missions, the same draws as the fixed camera's family E, "
            "every camera gimballed (tilt limit 60°). Per-target coverage; issue 29 asks a median ≥ 0.90.", "",
            *table(["family", "runs", "coverage median", "p10", "overlap median", "failed solves"], rows)]


SECTIONS: list[tuple[str, Callable[[dict[str, Any]], list[str]]]] = [("gimbal_families.json", gimbal_families)]
GROUPS: list[tuple[Callable[[str], bool], Callable[[dict[str, Any]], list[str]]]] = [
    (lambda n: n in RUNS, gimbal_runs)]
