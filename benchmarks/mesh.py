"""Mesh figures: plan message size, plan latency on loopback, lockstep launch speed.

- plan_bytes: an 11-node plan as encoded on the wire.
- latency: N agent-like processes (separate OS processes, each its own Zenoh session,
  all connected to a router process) publish plans at 10 Hz each; every receiver
  measures publish-to-decoded latency with the system-wide monotonic clock.
- wall_per_sim_s: `cloverleaf launch scenarios/case4.toml` (lockstep, sequential), wall
  seconds per simulated second, with and without process start-up.

    python benchmarks/mesh.py [--json FILE] [--agents 2,8] [--count 200]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cloverleaf.launch import free_port  # noqa: E402


def sample_plan(sender: str, seq: int, t_s: float):
    from cloverleaf.protocol.messages import PlanMsg

    n = 11
    t = t_s + np.linspace(0, 20, n)
    states = np.column_stack([np.linspace(-100, 100, n), np.zeros(n), np.full(n, 15.0), np.zeros(n)])
    return PlanMsg(sender=sender, seq=seq, t_s=t_s, cycle=seq, round=0, t_nodes_s=t, states=states,
                   controls=np.zeros((n, 2)), wind_ne_m_s=(0.0, 0.0), alt_m=91.44, camera=(2048.0, 1536.0, 2062.2))


def worker(args: argparse.Namespace) -> int:
    """One publisher/receiver; prints its latencies (ms) as JSON on stdout."""
    import queue

    from cloverleaf.protocol.codec import decode, encode
    from cloverleaf.protocol.keys import Keys
    from cloverleaf.protocol.zenoh_transport import ZenohSettings, ZenohTransport

    keys = Keys("bench")
    inbox: queue.Queue = queue.Queue()
    tr = ZenohTransport(ZenohSettings(mode="client", connect=(args.connect,)))  # as agents run
    try:
        tr.subscribe(keys.plan(), lambda k, p: inbox.put((time.monotonic(), p)))
        time.sleep(args.settle)
        lat = []
        period = 0.1
        start = time.monotonic() + 0.2 + args.index * period / args.n
        for k in range(args.count):
            while time.monotonic() < start + k * period:
                try:
                    t_recv, payload = inbox.get(timeout=max(0.0, start + k * period - time.monotonic()))
                    msg = decode(payload)
                    if msg.sender != f"a{args.index}":
                        lat.append((t_recv - msg.t_s) * 1e3)
                except queue.Empty:
                    pass
            tr.publish(keys.plan(f"a{args.index}"), encode(sample_plan(f"a{args.index}", k, time.monotonic())))
        deadline = time.monotonic() + 0.5
        while time.monotonic() < deadline:
            try:
                t_recv, payload = inbox.get(timeout=0.05)
                msg = decode(payload)
                if msg.sender != f"a{args.index}":
                    lat.append((t_recv - msg.t_s) * 1e3)
            except queue.Empty:
                pass
        print(json.dumps(lat))
        return 0
    finally:
        tr.close()


def latency(n: int, count: int) -> dict:
    ep = f"tcp/127.0.0.1:{free_port()}"
    cli = [sys.executable, "-m", "cloverleaf.cli"]
    router = subprocess.Popen([*cli, "router", "--listen", ep], stdout=subprocess.PIPE, text=True)
    try:
        router.stdout.readline()
        workers = [subprocess.Popen([sys.executable, __file__, "--worker", "--index", str(i), "--n", str(n),
                                     "--count", str(count), "--connect", ep, "--settle", "1.5"],
                                    stdout=subprocess.PIPE, text=True) for i in range(n)]
        lat = []
        for w in workers:
            out, _ = w.communicate(timeout=120)
            lat += json.loads(out.strip().splitlines()[-1])
    finally:
        router.terminate()
        router.wait(timeout=10)
    expected = n * (n - 1) * count
    return {"n": n, "received": len(lat), "expected": expected,
            "median": float(np.median(lat)), "p99": float(np.percentile(lat, 99)), "max": float(np.max(lat))}


def launch_speed() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        js = Path(tmp) / "l.json"
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "cloverleaf.cli", "launch", str(ROOT / "scenarios" / "case4.toml"),
                        "--quiet", "--json", str(js)], check=True, capture_output=True, timeout=600)
        total = time.perf_counter() - t0
        out = json.loads(js.read_text())
    return {"total_wall_s": total, "mission_wall_s": out["wall_s"], "duration_s": out["duration_s"],
            "wall_per_sim_s": out["wall_s"] / out["duration_s"], "total_wall_per_sim_s": total / out["duration_s"],
            "coverage": out["coverage"], "overlap": out["overlap"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--agents", default="2,8")
    ap.add_argument("--count", type=int, default=200, help="plans each agent publishes")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--index", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--n", type=int, default=2, help=argparse.SUPPRESS)
    ap.add_argument("--connect", help=argparse.SUPPRESS)
    ap.add_argument("--settle", type=float, default=1.0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return worker(args)

    from cloverleaf.protocol.codec import encode

    plan_bytes = len(encode(sample_plan("uav1", 1, 0.0)))
    rows = [latency(int(n), args.count) for n in args.agents.split(",")]
    speed = launch_speed()
    print(f"plan message: {plan_bytes} bytes (11 nodes)")
    print(f"{'agents':>7}{'received':>10}{'expected':>10}{'median ms':>11}{'p99 ms':>9}{'max ms':>9}")
    for r in rows:
        print(f"{r['n']:>7}{r['received']:>10}{r['expected']:>10}{r['median']:>11.3f}{r['p99']:>9.3f}{r['max']:>9.2f}")
    print(f"case-4 lockstep launch: {speed['total_wall_s']:.1f} s wall in all ({speed['mission_wall_s']:.1f} s "
          f"mission) for {speed['duration_s']:.0f} s simulated -> {speed['wall_per_sim_s']:.3f} wall s per sim s; "
          f"coverage {speed['coverage']:.3f}")
    worst = max(rows, key=lambda r: r["p99"])
    out = {"plan_bytes": plan_bytes,
           "latency_ms": {"median": float(np.median([r["median"] for r in rows])), "p99": worst["p99"]},
           "latency_by_agents": rows, "wall_per_sim_s": speed["wall_per_sim_s"], "launch": speed}
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
