"""How a launcher (`launch`, `sim`) starts `cloverleaf view` beside a mission: from the
`--view` / `--view-port` / `--view-wait` / `--record-mcap` settings
(`process_settings.ViewSettings`) to the viewer's own (`ViewerSettings`), and the process."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

from cloverleaf.child_events import Ready, decode
from cloverleaf.process_settings import MeshSettings, ViewerSettings, ViewSettings


def viewer_settings(scenario: str, mission: str, endpoint: str, start_s: float, view: ViewSettings,
                    tls: str | None) -> ViewerSettings | None:
    """The `cloverleaf view` a launcher starts for `--view` / `--record-mcap` (None: neither)."""
    if not (view.view or view.record_mcap):
        return None
    return ViewerSettings(scenario=scenario, port=view.view_port if view.view else 0, record_mcap=view.record_mcap,
                          wait_client_s=view.view_wait_s if view.view else 0.0, events=True,
                          mission_start=f"{start_s:.0f}",
                          mesh=MeshSettings(mission=mission, connect=(endpoint,), tls=tls))


def sim_viewer(view: ViewSettings, scenario: str, mission: str, listen: tuple[str, ...], start_s: float,
               tls: str | None) -> ViewerSettings | None:
    """`cloverleaf sim --view`: the viewer connects to the simulator's first listen endpoint."""
    endpoint = (listen[0] if listen else "tcp/127.0.0.1:7447").replace("0.0.0.0", "127.0.0.1")
    return viewer_settings(scenario, mission, endpoint, start_s, view, tls)


def start_view(base: list[str], settings: ViewerSettings, config: Path, env: dict[str, str],
               timeout_s: float) -> subprocess.Popen[str]:
    """Start the viewer from its settings (written to `config`) and wait for its ready event
    (it has subscribed; with --wait-client, a Foxglove client is there too), so it sees the
    mission from its first message."""
    from cloverleaf.kernel.settings import save

    save(settings, config)
    proc = subprocess.Popen([*base, "view", "--config", str(config)], stdout=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + timeout_s
    assert proc.stdout is not None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            raise RuntimeError(f"the viewer exited with code {proc.returncode} before it was ready")
        if isinstance(decode(line), Ready):
            return proc
    raise RuntimeError(f"the viewer was not ready within {timeout_s:.0f} s")
