"""From an empty compile cache: how soon every agent plans, and when the compiled library
takes over.

    python benchmarks/cold_start.py [--scenario scenarios/three_uav_two_targets.toml] [--busy 2] [--json F]

Runs `cloverleaf launch` once with an empty CLOVERLEAF_CACHE and `--busy` busy loops
(`python3 -c 'while 1: pass'`) on the machine, then once more on the now warm cache without
them. Prints a table and writes JSON: each agent's first plan (wall seconds after the launch
started, from its run log), when the log said the compiled library was swapped in, and the
figures of both runs.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "cloverleaf.cli"]


def launch(scenario: Path, cache: Path, logs: Path, clock: str = "lockstep") -> tuple[dict, float, str]:
    env = {**os.environ, "CLOVERLEAF_CACHE": str(cache)}
    summary = logs / "summary.json"
    t0 = time.time()
    out = subprocess.run([*CLI, "launch", str(scenario), "--quiet", "--json", str(summary), "--log-dir", str(logs),
                          "--clock", clock],
                         env=env, capture_output=True, text=True, timeout=3600)
    if out.returncode != 0:
        raise SystemExit(f"launch failed: {out.stderr[-2000:]}")
    return json.loads(summary.read_text()), t0, out.stderr


def first_plans(logs: Path, t0: float) -> dict[str, float]:
    firsts = {}
    for f in sorted(logs.glob("*.jsonl")):
        for line in f.read_text().splitlines():
            rec = json.loads(line)
            if rec.get("event") == "replan":
                firsts[f.stem] = rec["wall_s"] - t0
                break
    return firsts


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "three_uav_two_targets.toml"))
    ap.add_argument("--busy", type=int, default=2, help="busy loops during the cold run")
    ap.add_argument("--clock", default="lockstep", choices=["lockstep", "realtime"],
                    help="realtime: the mission lasts its duration, so a library that compiles meanwhile is swapped in")
    ap.add_argument("--json", metavar="F")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cache, cold_logs, warm_logs = Path(tmp, "cache"), Path(tmp, "cold"), Path(tmp, "warm")
        for d in (cache, cold_logs, warm_logs):
            d.mkdir()
        loops = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(args.busy)]
        try:
            cold, t0, err = launch(Path(args.scenario), cache, cold_logs, args.clock)
            firsts = first_plans(cold_logs, t0)
        finally:
            for p in loops:
                p.kill()
        swaps = re.findall(r"compiled library (\S+) ready after (\d+) s: switched from the SX functions after (\d+)",
                           err)
        deadline = time.monotonic() + 900  # let the detached compilers finish before the warm run
        while time.monotonic() < deadline and (list(cache.glob("*.c")) or not list(cache.glob("*.so"))):
            time.sleep(2)
        warm, _, _ = launch(Path(args.scenario), cache, warm_logs, args.clock)
    row = {"scenario": Path(args.scenario).stem, "busy_loops": args.busy, "clock": args.clock, "first_plan_s": firsts,
           "swaps": [{"library": s[0], "after_s": int(s[1]), "sx_solves": int(s[2])} for s in swaps],
           "cold": {"coverage": cold["coverage"], "overlap": cold["overlap"], "wall_s": cold["wall_s"]},
           "warm": {"coverage": warm["coverage"], "overlap": warm["overlap"], "wall_s": warm["wall_s"]}}
    print(f"{'agent':<8}{'first plan s':>14}")
    for vid, s in firsts.items():
        print(f"{vid:<8}{s:>14.1f}")
    print(f"compiled library swapped in: {[(s['after_s'], s['sx_solves']) for s in row['swaps']]} (s, SX solves)")
    print(f"cold: coverage {cold['coverage']:.3f} overlap {cold['overlap']:.3f}; "
          f"warm: coverage {warm['coverage']:.3f} overlap {warm['overlap']:.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(row, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
