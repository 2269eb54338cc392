"""Process entry points: `cloverleaf sim`, `cloverleaf agent`, `cloverleaf router`.

Each opens one Zenoh session, serves until done or until SIGTERM/SIGINT, and always
closes the session (an unclosed session hangs interpreter exit). Processes are started
with subprocess by the launcher, never forked after a session is open.

Exit status: 0 done (or stopped by a signal); 130 the simulator stopped before the
mission's end (its record says where); 3 the simulator's agents were not ready; 4 an
agent whose simulator went away (its alive/sim token) and did not come back within
--sim-gone seconds; 5 the mesh was not reachable within --connect-timeout
(`protocol.mesh_wait`; the CLI prints the one line).
"""

from __future__ import annotations

import json
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from cloverleaf.agents.config import AgentConfig
from cloverleaf.agents.link import LinkContext, VehicleLink
from cloverleaf.agents.links import open_link
from cloverleaf.agents.node import AgentNode
from cloverleaf.child_events import Announce, NotReady, Progress, Ready, Reporter
from cloverleaf.coordinator.assignment import TargetAssigner
from cloverleaf.kernel.clock import format_utc
from cloverleaf.kernel.scenario import Scenario
from cloverleaf.live_view import ViewConfig
from cloverleaf.mesh_join import join_mesh
from cloverleaf.process_settings import ViewerSettings
from cloverleaf.protocol.mesh_wait import MeshWait
from cloverleaf.protocol.transport import Transport
from cloverleaf.protocol.zenoh_transport import ZenohSettings, mission_acl
from cloverleaf.sim.node import SimConfig, SimNode
from cloverleaf.sim.reporting.record import save_record
from cloverleaf.sim.status import AgentsNotReady
from cloverleaf.target_source import SourceConfig, TargetSource

log = logging.getLogger(__name__)

PARENT_ENV = "CLOVERLEAF_PARENT_PID"
DEATHSIG_ENV = "CLOVERLEAF_PARENT_DEATHSIG"  # SIGKILL or SIGTERM: what this process gets when its launcher dies


def die_with_parent() -> None:
    """Have Linux send this process the signal `DEATHSIG_ENV` names when its launcher dies,
    even by SIGKILL (prctl PR_SET_PDEATHSIG). Set here, in the child, rather than in a
    `preexec_fn` (unsafe in a launcher with threads); a launcher already gone is caught
    by the check that follows. Elsewhere than Linux the parent watch of `on_shutdown` remains."""
    name, parent = os.environ.get(DEATHSIG_ENV), os.environ.get(PARENT_ENV)
    if not name or not parent or not sys.platform.startswith("linux"):
        return
    import ctypes

    sig = signal.Signals[name]
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(sig), 0, 0, 0)  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != int(parent):
        os.kill(os.getpid(), sig)


@dataclass(frozen=True, kw_only=True)
class MeshOptions:
    """How a process joins the mesh (Zenoh settings, from the command line)."""

    mission: str
    mode: str
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    zenoh_config: str | None = None
    # a silent peer is gone after this: membership reacts within ~2 s. Keep-alives go every
    # 250 ms (KEEP_ALIVES per lease), so a busy machine must miss eight in a row to flap
    lease_ms: int | None = 2000
    tls_dir: str | None = None  # certificates from `cloverleaf certs`
    tls_name: str | None = None  # this process's certificate (its common name)
    mode_given: bool = True  # False: `mode` is the process's default, which a --zenoh-config file may override
    connect_timeout_s: float = 0.0  # longest wait for the network at start (0: one attempt; inf: forever)

    def wait(self) -> MeshWait:
        return MeshWait(who=self.tls_name or self.mission, timeout_s=self.connect_timeout_s)

    def settings(self) -> ZenohSettings:
        acl = None
        if self.tls_dir and self.mode == "router":
            names = json.loads((Path(self.tls_dir) / "names.json").read_text())
            acl = mission_acl([n for n in names if n not in ("sim", "router")])
        return ZenohSettings(mode=self.mode, connect=self.connect, listen=self.listen,
                             config_file=self.zenoh_config, lease_ms=self.lease_ms, tls_dir=self.tls_dir,
                             tls_name=self.tls_name, acl=acl, mode_given=self.mode_given)


def launcher_gone() -> bool:
    """Started by a launcher (`PARENT_ENV`) that is no longer this process's parent."""
    parent = os.environ.get(PARENT_ENV)
    return bool(parent) and os.getppid() != int(parent or 0)


def on_shutdown(stop: Callable[[], None], why: Callable[[str], None] | None = None) -> None:
    """Call `stop` on SIGTERM or SIGINT, and if the launching parent process goes away;
    `why`, if given, hears the reason first ("received SIGTERM", "launcher gone")."""

    def handler(signum: int, _frame: object) -> None:
        log.info("received %s, shutting down", signal.Signals(signum).name)
        if why is not None:
            # the launcher's death signal comes as its first thread exits, while the parent
            # may still look alive: a moment to tell its death from its SIGTERM
            deadline = time.monotonic() + (0.5 if os.environ.get(DEATHSIG_ENV) == "SIGTERM" else 0.0)
            while not launcher_gone() and time.monotonic() < deadline:
                time.sleep(0.02)
            why("launcher gone" if launcher_gone() else f"received {signal.Signals(signum).name}")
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
                    if why is not None:
                        why("launcher gone")
                    stop()
                    return

        threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def serve_sim(scenario: Scenario, mesh: MeshOptions, cfg: SimConfig, record_path: str | None, report: Reporter,
              progress: bool, mission_start_unix_s: float | None = None, viewer: ViewerSettings | None = None) -> int:
    """The simulator on the mesh; `report` tells the launcher (or the person) how to reach
    it, when it is ready and, with `progress`, how far the mission is."""
    die_with_parent()
    transport = join_mesh(mesh.settings(), mesh.wait())
    if transport is None:
        return 0
    view = None
    try:
        node = SimNode(scenario, cfg, transport)
        if viewer is not None:  # `sim --view`: the viewer beside it, ready before the agents can start
            import tempfile

            from cloverleaf.view_launch import start_view

            config = Path(tempfile.mkdtemp(prefix="cloverleaf-view-")) / "viewer.json"
            view = start_view([sys.executable, "-m", "cloverleaf.cli", "--log-level", "warning"], viewer, config,
                              dict(os.environ), 120.0)
        on_shutdown(node.stop, node.stop)
        transport.declare_token(node.keys.alive("sim"))  # agents watch it: their state source is here
        for ep in mesh.listen:
            report(Announce(f"listening {ep}"))
        if mission_start_unix_s is not None:
            report(Announce(f"mission-start {mission_start_unix_s:.3f} ({format_utc(mission_start_unix_s)})"))
        for line in [*node.fleet.announce(), *node.fixes.announce()]:
            report(Announce(line))
        report(Ready())
        try:  # mission time to 0.1 s, as the launcher's fault schedule has always seen it
            record = node.run(progress=(lambda t: report(Progress(float(f"{t:.1f}")))) if progress else None)
        except AgentsNotReady as exc:
            log.error("%s", exc)
            report(NotReady(tuple(exc.missing)))
            return 3
        if record_path:
            save_record(record, record_path)
            log.info("wrote run record %s", record_path)
        return 0 if not node.stop_event.is_set() else 130
    finally:
        if view is not None:
            view.terminate()
            view.wait(timeout=30)
        transport.close()


def serve_agent(agent_cfg: AgentConfig, mesh: MeshOptions, link_name: str,
                link_ctx: Callable[[Transport], LinkContext], assigner: TargetAssigner | None = None) -> int:
    """One agent on the mesh, flying its vehicle through the link `link_name`
    (`agents.links`); `link_ctx(transport)` says where the vehicle is."""
    die_with_parent()
    transport = join_mesh(mesh.settings(), mesh.wait())
    if transport is None:
        return 0
    link: VehicleLink | None = None
    try:
        link = open_link(link_name, link_ctx(transport))
        node = AgentNode(agent_cfg, transport, link, assigner)
        on_shutdown(node.stop)
        log.info("%s: agent up (mission %s, %s, %s, link %s)", agent_cfg.vehicle_id, agent_cfg.mission,
                 agent_cfg.scheme, agent_cfg.clock, link_name)
        node.run()
        if node.sim_gone:
            return 4  # the simulator went away and did not come back: documented in --sim-gone
        st = node.agent.stats
        log.info("%s: done after %d replans (%d failed, %d fallbacks), %d messages dropped",
                 agent_cfg.vehicle_id, st.replans, st.failed_solves, st.fallbacks, node.dropped)
        return 0
    finally:
        if link is not None:
            link.close()
        transport.close()


def serve_target(cfg: SourceConfig, mesh: MeshOptions) -> int:
    """A target source on the mesh until SIGTERM/SIGINT (or, replaying a file against the
    simulator's ticks, the mission's final tick)."""
    die_with_parent()
    transport = join_mesh(mesh.settings(), mesh.wait())
    if transport is None:
        return 0
    try:
        source = TargetSource(cfg, transport)
        on_shutdown(source.stop)
        source.run()
        log.info("%s: published %d fixes, dropped %d messages", source.sender, source.published, source.dropped)
        return 0
    finally:
        transport.close()


def serve_view(scenario: Scenario, cfg: ViewConfig, mesh: MeshOptions, report: Reporter) -> int:
    """The read-only viewer on the mesh until the mission's final tick or SIGTERM/SIGINT."""
    from cloverleaf.live_view import LiveView

    die_with_parent()
    transport = join_mesh(mesh.settings(), mesh.wait())
    if transport is None:
        return 0
    view = None
    try:
        view = LiveView(scenario, cfg, transport)
        on_shutdown(view.stop_event.set)
        view.subscribe()
        if view.server is not None:
            log.info("view: Foxglove WebSocket on ws://%s:%d (Open connection -> Foxglove WebSocket)", cfg.host,
                     view.server.port)
        if cfg.wait_client_s > 0 and not view.client.wait(cfg.wait_client_s):
            log.warning("view: no Foxglove client within %.0f s; the mission starts anyway", cfg.wait_client_s)
        report(Ready())
        view.run()
        return 0
    finally:
        if view is not None:
            view.close()
        transport.close()


def serve_router(mesh: MeshOptions) -> int:
    """A Zenoh router in a Python process: agents on several hosts meet through it."""
    stop = threading.Event()
    transport = join_mesh(mesh.settings(), mesh.wait())
    if transport is None:
        return 0
    try:
        on_shutdown(stop.set)
        print(f"router {transport.zid} listening on {', '.join(mesh.listen) or 'its configured endpoints'}", flush=True)
        while not stop.wait(0.5):
            pass
        return 0
    finally:
        transport.close()
        sys.stdout.flush()
