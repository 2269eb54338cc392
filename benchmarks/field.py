"""The field rehearsal, repeated: `cloverleaf launch --field` on case 4's geometry, still
and with the target driving north at 8 m/s, and once with a pilot override.

    python benchmarks/field.py [--repeats 3] [--json F]

Every run is separate processes on this machine: the simulator with two simulated
autopilots stamping telemetry as ArduPlane does (booted 40 s apart) and a MAVLink rover
carrying the target (5 m noise, 1 Hz), one agent per aircraft behind `--link mavlink`,
a `cloverleaf target --mavlink` process, mission time from UTC. MAVLink runs are not
bitwise reproducible, hence repeats. The override run adds a ground station
(tests/field/gcs_override.py) switching uav1 to FBWA at 40 s and back at 60 s.
Prints one row per run and writes them as JSON.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = {"still": "scenarios/case4.toml", "north_8m_s": "scenarios/case4_target_north.toml"}


def run(scenario: str, override: bool) -> dict:
    with tempfile.TemporaryDirectory(prefix="cloverleaf-field-") as tmp:
        out, logs = Path(tmp) / "summary.json", Path(tmp) / "logs"
        gcs = None
        if override:
            gcs = subprocess.Popen([sys.executable, str(ROOT / "tests/field/gcs_override.py"), str(logs), "uav1",
                                    "FBWA@40", "GUIDED@60"], stdout=subprocess.PIPE, text=True)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "cloverleaf.cli", "--log-level", "warning", "launch", scenario,
                        "--field", "--quiet", "--json", str(out), "--log-dir", str(logs), "--window", "41:60"],
                       cwd=ROOT, check=True, capture_output=True)
        wall = time.perf_counter() - t0
        if gcs is not None:
            gcs.wait(timeout=30)
        s = json.loads(out.read_text())
    modes = {v: e["modes"] for v, e in s["mesh"]["vehicle_modes"].items()}
    return {"scenario": Path(scenario).stem, "override": override, "coverage": s["coverage"], "overlap": s["overlap"],
            "coverage_41_60": s["window"]["coverage"], "wall_s": round(wall, 1), "modes": modes}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    rows = [run(path, False) for _ in range(args.repeats) for path in CASES.values()]
    rows.append(run(CASES["still"], True))
    print(f"{'scenario':<22}{'override':>9}{'coverage':>10}{'overlap':>9}{'cov 41-60':>11}{'wall s':>8}")
    for r in rows:
        print(f"{r['scenario']:<22}{r['override']!s:>9}{r['coverage']:>10.3f}{r['overlap']:>9.3f}"
              f"{r['coverage_41_60']:>11.3f}{r['wall_s']:>8.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
