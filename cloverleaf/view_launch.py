"""How a launcher (`launch`, `sim`) starts `cloverleaf view` beside a mission: the
`--view` / `--view-port` / `--view-wait` / `--record-mcap` settings
(`process_settings.ViewSettings`) and the process."""

from __future__ import annotations

import subprocess
import time

from cloverleaf.child_events import Ready, decode
from cloverleaf.process_settings import ViewSettings


def view_command(base: list[str], scenario: str, mission: str, endpoint: str, start_s: float, view: ViewSettings,
                 tls: str | None) -> list[str] | None:
    """The `cloverleaf view` command a launcher starts for `--view` / `--record-mcap` (None: neither)."""
    if not (view.view or view.record_mcap):
        return None
    cmd = [*base, "view", scenario, "--mission", mission, "--connect", endpoint, "--mission-start", f"{start_s:.0f}",
           "--port", str(view.view_port if view.view else 0), "--events"]
    if view.view and view.view_wait_s:
        cmd += ["--wait-client", str(view.view_wait_s)]
    if view.record_mcap:
        cmd += ["--record-mcap", str(view.record_mcap)]
    if tls:
        cmd += ["--tls", str(tls)]
    return cmd


def sim_view_command(view: ViewSettings, scenario: str, mission: str, listen: tuple[str, ...], start_s: float,
                     tls: str | None) -> list[str] | None:
    """`cloverleaf sim --view`: the viewer connects to the simulator's first listen endpoint."""
    import sys

    endpoint = (listen[0] if listen else "tcp/127.0.0.1:7447").replace("0.0.0.0", "127.0.0.1")
    return view_command([sys.executable, "-m", "cloverleaf.cli", "--log-level", "warning"], scenario, mission,
                        endpoint, start_s, view, tls)


def start_view(cmd: list[str], env: dict[str, str], timeout_s: float) -> subprocess.Popen[str]:
    """Start the viewer and wait for its ready event (it has subscribed; with --wait-client,
    a Foxglove client is there too), so it sees the mission from its first message."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + timeout_s
    assert proc.stdout is not None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            raise RuntimeError(f"the viewer exited with code {proc.returncode} before it was ready")
        if isinstance(decode(line), Ready):
            return proc
    raise RuntimeError(f"the viewer was not ready within {timeout_s:.0f} s")
