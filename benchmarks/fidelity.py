"""Kinematic simulator against JSBSim: the J3Cub scenarios flown both ways, side by side.

    python benchmarks/fidelity.py [--link mavlink|direct] [--repeats N] [--scenarios case4_j3cub,...] [--json F]

Each shipped J3Cub scenario (`scenarios/*_j3cub.toml`: the paper's case 2, 4 and 5
geometries with the J3Cub's limits and altitudes) is flown once as written, every vehicle
a JSBSim J3Cub under the simulated ArduPlane inner loop, and once with the same limits,
altitudes and planner but the kinematic airframe. With `--link mavlink` (the default)
every run is `cloverleaf launch --link mavlink`, lockstep: separate agent processes, each
commanding its aircraft through the MAVLink bridge, the simulator's autopilots feeding
JSBSim the same roll stream, speed and guided point they would a kinematic vehicle.
`--link direct` uses `cloverleaf run` (the plan's bank and speed go straight to the inner
loop). Lockstep MAVLink runs differ a little from run to run (the bridge's commands meet
the simulator's steps at wall-clock moments), hence `--repeats`. Prints one row per run
and writes
`rows: [{scenario, flight_model, link, coverage, overlap, max_range_m, clip_count,
footprint_err_m_p95, footprint_err_m_median, solve_ms_median, wall_s}]`.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ("case4_j3cub", "case2_j3cub", "case5_j3cub")
AIRFRAME = re.compile(r'^airframe\s*=\s*"jsbsim:[A-Za-z0-9_]+"\s*$', re.MULTILINE)


def run(name: str, kinematic: bool, link: str) -> dict:
    src = ROOT / "scenarios" / f"{name}.toml"
    text = src.read_text()
    airframes = AIRFRAME.findall(text)
    if not airframes:
        raise SystemExit(f"{src}: no JSBSim airframe to compare")
    with tempfile.TemporaryDirectory(prefix="cloverleaf-fidelity-") as tmp:
        scenario = Path(tmp) / f"{name}.toml"
        scenario.write_text(AIRFRAME.sub('airframe = "kinematic"', text) if kinematic else text)
        out = Path(tmp) / "summary.json"
        cmd = ["launch", str(scenario), "--link", "mavlink"] if link == "mavlink" else ["run", str(scenario)]
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "cloverleaf.cli", "--log-level", "warning", *cmd, "--quiet",
                        "--json", str(out)], cwd=ROOT, check=True, capture_output=True)
        wall = time.perf_counter() - t0
        s = json.loads(out.read_text())
    model = "kinematic" if kinematic else airframes[0].split('"')[1]
    return {"scenario": name, "flight_model": model, "link": link, "coverage": s["coverage"],
            "overlap": s["overlap"], "max_range_m": s["max_range_m"], "clip_count": s["clip_count"],
            "footprint_err_m_p95": s["footprint_err_m"]["p95"],
            "footprint_err_m_median": s["footprint_err_m"]["median"],
            "solve_ms_median": s["solve_ms"]["median"], "wall_s": round(wall, 1)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--link", choices=("mavlink", "direct"), default="mavlink")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS), help="comma-separated names in scenarios/")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    rows = []
    print(f"{'scenario':<14}{'flight model':>14}{'coverage':>10}{'overlap':>9}{'max m':>7}"
          f"{'clip spd/cmd/bank/rate':>24}{'footprint m p50/p95':>21}{'wall s':>8}")
    for name in args.scenarios.split(","):
        for kinematic in (True, False) * args.repeats:
            r = run(name, kinematic, args.link)
            rows.append(r)
            c = r["clip_count"]
            clips = f"{c['speed']}/{c['command']}/{c['bank']}/{c['bank_rate']}"
            print(f"{r['scenario']:<14}{r['flight_model']:>14}{r['coverage']:>10.3f}{r['overlap']:>9.3f}"
                  f"{r['max_range_m'] or 0:>7.0f}{clips:>24}"
                  f"{r['footprint_err_m_median']:>10.1f} /{r['footprint_err_m_p95']:>7.1f}{r['wall_s']:>10.1f}",
                  flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"link": args.link, "rows": rows}, indent=2))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
