"""How a launcher (`launch`, `sim`) starts `cloverleaf view` beside a mission: the
`--view` / `--view-port` / `--view-wait` / `--record-mcap` options and the process."""

from __future__ import annotations

import argparse
import subprocess
import time


def add_launch_view_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("live view and recording")
    g.add_argument("--view", action="store_true", help="serve the mission to Foxglove (ws://127.0.0.1:--view-port)")
    g.add_argument("--view-port", type=int, default=8765)
    g.add_argument("--view-wait", type=float, default=0.0, metavar="S",
                   help="with --view: hold the mission's start up to S seconds for a Foxglove client")
    g.add_argument("--record-mcap", metavar="FILE", help="record the mission's channels to an MCAP file")


def view_command(base: list[str], scenario: str, mission: str, endpoint: str, start_s: float, *, view: bool,
                 port: int, wait_s: float, record: str | None, tls: str | None) -> list[str] | None:
    """The `cloverleaf view` command a launcher starts for `--view` / `--record-mcap` (None: neither)."""
    if not (view or record):
        return None
    cmd = [*base, "view", scenario, "--mission", mission, "--connect", endpoint, "--mission-start", f"{start_s:.0f}",
           "--port", str(port if view else 0)]
    if view and wait_s:
        cmd += ["--wait-client", str(wait_s)]
    if record:
        cmd += ["--record", str(record)]
    if tls:
        cmd += ["--tls", str(tls)]
    return cmd


def sim_view_command(args: argparse.Namespace, scenario: str, mission: str, listen: tuple[str, ...],
                     start_s: float) -> list[str] | None:
    """`cloverleaf sim --view`: the viewer connects to the simulator's first listen endpoint."""
    import sys

    endpoint = (listen[0] if listen else "tcp/127.0.0.1:7447").replace("0.0.0.0", "127.0.0.1")
    return view_command([sys.executable, "-m", "cloverleaf.cli", "--log-level", "warning"], scenario, mission,
                        endpoint, start_s, view=args.view, port=args.view_port, wait_s=args.view_wait,
                        record=args.record_mcap, tls=args.tls)


def start_view(cmd: list[str], env: dict[str, str], timeout_s: float) -> subprocess.Popen[str]:
    """Start the viewer and wait for its "ready" line (it has subscribed; with --wait-client,
    a Foxglove client is there too), so it sees the mission from its first message."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + timeout_s
    assert proc.stdout is not None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            raise RuntimeError(f"the viewer exited with code {proc.returncode} before it was ready")
        if line.strip() == "ready":
            return proc
    raise RuntimeError(f"the viewer was not ready within {timeout_s:.0f} s")
