"""Process entry points: `cloverleaf sim`, `cloverleaf agent`, `cloverleaf router`.

Each opens one Zenoh session, serves until done or until SIGTERM/SIGINT, and always
closes the session (an unclosed session hangs interpreter exit). Processes are started
with subprocess by the launcher, never forked after a session is open.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable

from cloverleaf.scenario import Scenario

log = logging.getLogger(__name__)

PARENT_ENV = "CLOVERLEAF_PARENT_PID"


@dataclass(frozen=True, kw_only=True)
class MeshOptions:
    """How a process joins the mesh (Zenoh settings, from the command line)."""

    mission: str
    mode: str
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    zenoh_config: str | None = None
    lease_ms: int | None = 1000  # a silent peer is gone after this: membership reacts within ~1 s
    tls_dir: str | None = None  # certificates from `cloverleaf certs`
    tls_name: str | None = None  # this process's certificate (its common name)

    def settings(self):  # -> ZenohSettings (imported lazily: only protocol.zenoh_transport imports zenoh)
        from protocol.zenoh_transport import ZenohSettings, mission_acl

        acl = None
        if self.tls_dir and self.mode == "router":
            import json
            from pathlib import Path

            names = json.loads((Path(self.tls_dir) / "names.json").read_text())
            acl = mission_acl([n for n in names if n not in ("sim", "router")])
        return ZenohSettings(mode=self.mode, connect=self.connect, listen=self.listen,
                             config_file=self.zenoh_config, lease_ms=self.lease_ms, tls_dir=self.tls_dir,
                             tls_name=self.tls_name, acl=acl)


def on_shutdown(stop: Callable[[], None]) -> None:
    """Call `stop` on SIGTERM or SIGINT, and if the launching parent process goes away."""

    def handler(signum: int, _frame: object) -> None:
        log.info("received %s, shutting down", signal.Signals(signum).name)
        stop()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    parent = os.environ.get(PARENT_ENV)
    if parent:
        def watch() -> None:
            while True:
                time.sleep(0.5)
                if os.getppid() != int(parent):
                    log.warning("launcher (pid %s) is gone, shutting down", parent)
                    stop()
                    return

        threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def serve_sim(scenario: Scenario, mesh: MeshOptions, cfg, record_path: str | None, progress: bool) -> int:
    from protocol.zenoh_transport import ZenohTransport
    from sim.node import SimNode
    from sim.record import save_record

    transport = ZenohTransport(mesh.settings())
    try:
        node = SimNode(scenario, cfg, transport)
        on_shutdown(node.stop)
        for ep in mesh.listen:
            print(f"listening {ep}", flush=True)
        for vid, mep in node.endpoints.items():
            print(f"mavlink {vid} {mep.connection_string} system {mep.sysid}", flush=True)
        print("ready", flush=True)
        report = (lambda t: print(f"progress {t:.1f}", flush=True)) if progress else None
        record = node.run(progress=report)
        if record_path:
            save_record(record, record_path)
            log.info("wrote run record %s", record_path)
        return 0 if not node.stop_event.is_set() else 130
    finally:
        transport.close()


def serve_agent(agent_cfg, mesh: MeshOptions, bridge_cfg=None) -> int:
    from agents.node import AgentNode
    from protocol.zenoh_transport import ZenohTransport

    transport = ZenohTransport(mesh.settings())
    bridge = None
    try:
        if bridge_cfg is not None:
            from agents.mavlink_bridge import MavlinkBridge

            bridge = MavlinkBridge(bridge_cfg)
            bridge.start()
        node = AgentNode(agent_cfg, transport, link=bridge)
        on_shutdown(node.stop)
        log.info("%s: agent up (mission %s, %s, %s)", agent_cfg.vehicle_id, agent_cfg.mission,
                 agent_cfg.scheme, agent_cfg.clock)
        node.run()
        st = node.agent.stats
        log.info("%s: done after %d replans (%d failed, %d fallbacks), %d messages dropped",
                 agent_cfg.vehicle_id, st.replans, st.failed_solves, st.fallbacks, node.dropped)
        return 0
    finally:
        if bridge is not None:
            bridge.close()
        transport.close()


def serve_router(mesh: MeshOptions) -> int:
    """A Zenoh router in a Python process: agents on several hosts meet through it."""
    from protocol.zenoh_transport import ZenohTransport

    stop = threading.Event()
    transport = ZenohTransport(mesh.settings())
    try:
        on_shutdown(stop.set)
        print(f"router {transport.zid} listening on {', '.join(mesh.listen) or 'its configured endpoints'}", flush=True)
        while not stop.wait(0.5):
            pass
        return 0
    finally:
        transport.close()
        sys.stdout.flush()
