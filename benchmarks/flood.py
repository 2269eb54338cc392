"""A flood of valid-looking plans against a lockstep mission: what it costs.

    python benchmarks/flood.py [--rate 10000] [--seconds 20] [--json F]

Flies case 4 by hand-started processes (simulator + two agents on a real Zenoh mesh) twice:
undisturbed, and with a forger publishing `--rate` copies of a plausible plan a second from
a participant outside the team (plan/uav9) for `--seconds`. Prints a table and writes JSON:
mission wall time, coverage, overlap, what each process refused, the rate the forger reached,
and each agent's log size.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
THREADS = 2  # one publishing thread does not reach 10^4 a second in Python
sys.path.insert(0, str(ROOT / "tests"))  # the forger and the hand-started mission of tests/_attack.py

from _attack import fly  # noqa: E402

from cloverleaf.protocol.codec import encode  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rate", type=float, default=10_000.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--json", metavar="F")
    args = ap.parse_args()
    scenario = ROOT / "scenarios" / "case4.toml"
    sent = {"n": 0, "s": 0.0}

    def flood(f):
        import threading

        payload = encode(f.plan_like("uav1", sender="uav9"))
        key, start = f.keys.plan("uav9"), time.monotonic()
        batch = max(1, int(args.rate / 100 / THREADS))

        def one() -> None:  # each thread: its share, 100 batches a second
            while time.monotonic() - start < args.seconds:
                t0 = time.monotonic()
                for _ in range(batch):
                    f.mesh.publish(key, payload)
                with lock:
                    sent["n"] += batch
                time.sleep(max(0.0, 0.01 - (time.monotonic() - t0)))

        lock = threading.Lock()
        threads = [threading.Thread(target=one) for _ in range(THREADS)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        sent["s"] = time.monotonic() - start

    rows = []
    for name, attack in (("undisturbed", lambda f: None), ("flood", flood)):
        with tempfile.TemporaryDirectory() as tmp:
            out = fly(Path(tmp), scenario, attack)
        rows.append({"run": name, "mission_wall_s": out["wall_s"], "coverage": out["coverage"],
                     "overlap": out["overlap"], "refused": out.get("refused"), "logs_bytes": out["logs_bytes"],
                     "exit_codes": out["exit_codes"],
                     "flood_rate_hz": sent["n"] / sent["s"] if name == "flood" and sent["s"] else 0.0})
    print(f"{'run':<12}{'wall s':>8}{'coverage':>10}{'overlap':>9}{'flood /s':>10}{'refused (sim/uav1/uav2)':>28}")
    for r in rows:
        ref = "/".join(str(sum((r["refused"] or {}).get(w, {}).values())) for w in ("sim", "uav1", "uav2"))
        print(f"{r['run']:<12}{r['mission_wall_s']:>8.2f}{r['coverage']:>10.3f}{r['overlap']:>9.3f}"
              f"{r['flood_rate_hz']:>10.0f}{ref:>28}")
    if args.json:
        Path(args.json).write_text(json.dumps({"rate": args.rate, "seconds": args.seconds, "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
