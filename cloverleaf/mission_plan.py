"""What `cloverleaf launch` will run, as data, built once before any process starts: who
runs (the simulator, a viewer, a target source, one agent per vehicle), each with its
typed settings (`cloverleaf.process_settings`, written to a file in the work directory
and passed as `--config`), and which faults happen when. `cloverleaf.supervisor` carries
it out.
"""

from __future__ import annotations

import os
import socket
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from cloverleaf.agents.faults import PlanFaultSettings
from cloverleaf.kernel.tables import ScenarioError
from cloverleaf.process_settings import (
    AgentSettings,
    FixSettings,
    MeshSettings,
    SimSettings,
    TargetSettings,
    ViewerSettings,
    ViewSettings,
)
from cloverleaf.protocol.mavlink.signing import write_new_key
from cloverleaf.view_launch import viewer_settings


@dataclass(frozen=True)
class Fault:
    kind: str  # "kill", "freeze" or "join"
    agent: str
    t_s: float

    @staticmethod
    def parse(kind: str, text: str) -> Fault:
        agent, sep, when = text.partition("@")
        try:
            t = float(when)
        except ValueError:
            t = -1.0
        if not sep or not agent or t < 0:
            raise ScenarioError(f"--{kind}: expected AGENT@SECONDS, got {text!r}")
        return Fault(kind, agent, t)


@dataclass(frozen=True, kw_only=True)
class LaunchConfig:
    scenario: str
    scheme: str | None = None
    clock: str = "lockstep"
    speed: float = 1.0
    log_level: str = "warning"
    timeout_s: float | None = None  # whole-mission wall limit (default: generous)
    quiet: bool = False
    grace_s: float = 5.0
    link: str = "direct"
    faults: tuple[Fault, ...] = ()
    plan_faults: PlanFaultSettings = field(default_factory=PlanFaultSettings)  # every agent's, on received plans
    log_dir: str | None = None
    keep_workdir: bool = False  # else the work directory goes when the launch ends (the logs too, without log_dir)
    tls_dir: str | None = None
    view: ViewSettings = field(default_factory=ViewSettings)  # a `cloverleaf view` process (Foxglove, MCAP)
    target_file: str | None = None  # fixes from `cloverleaf target --file` instead of the simulator
    target_fixes: str = "mesh"  # "camera": only each aircraft's simulated detector finds the target
    field: bool = False  # field rehearsal: ArduPlane-like telemetry, a MAVLink rover as the target source, UTC
    reboots: tuple[tuple[str, float, float], ...] = ()  # simulated autopilot reboots (vehicle, at s, GPS gone s)
    signing: bool = False  # MAVLink 2 signing: a fresh key in the work directory for the sim and every bridge


CHILD_CONNECT_TIMEOUT_S = 60.0  # a launched agent's or target source's longest wait for the simulator's mesh

ProcessSettings = SimSettings | AgentSettings | TargetSettings | ViewerSettings


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass(frozen=True, kw_only=True)
class Child:
    """One process: `cloverleaf ARGV...`, after its settings (if any) are written to `config`."""

    name: str  # "sim", "viewer", "target" or a vehicle id; its run log is LOGS/<name>.jsonl
    argv: tuple[str, ...]
    settings: ProcessSettings | None = None
    config: Path | None = None


@dataclass(frozen=True, kw_only=True)
class MissionPlan:
    mission: str
    endpoint: str  # the simulator's mesh endpoint, every other process connects to it
    start_unix_s: float  # the team's one time base
    duration_s: float
    workdir: Path  # the children's settings files, and the record unless told otherwise
    logs: Path
    record_file: Path
    log_level: str  # the children's
    sim: Child
    viewer: Child | None
    viewer_ready_s: float  # how long the viewer may take to be ready
    target: Child | None
    agents: tuple[Child, ...]  # in the scenario's order
    faults: tuple[Fault, ...]  # by mission time; a join starts its agent then
    wall_limit_s: float
    grace_s: float
    quiet: bool

    @property
    def joining(self) -> frozenset[str]:
        return frozenset(f.agent for f in self.faults if f.kind == "join")


def _child(name: str, command: str, settings: ProcessSettings, workdir: Path) -> Child:
    config = workdir / f"{name}.json"
    return Child(name=name, argv=(command, "--config", str(config)), settings=settings, config=config)


def plan_mission(cfg: LaunchConfig, scenario: Any, mission: str, record_path: str | None = None) -> MissionPlan:
    """The mission `cfg` describes for `scenario` (validated, under its final scheme):
    free ports and the time base are chosen here, once."""
    if cfg.signing and not (cfg.link == "mavlink" or cfg.field):
        raise ScenarioError("--signing signs MAVLink: it needs --link mavlink (or --field)")
    if cfg.reboots and not (cfg.link == "mavlink" or cfg.field):
        raise ScenarioError("--reboot: the simulated autopilots are there only with --link mavlink")
    ids = [v.id for v in scenario.vehicles]
    scheme = scenario.planner.scheme
    endpoint = f"{'tls' if cfg.tls_dir else 'tcp'}/127.0.0.1:{free_port()}"
    workdir = Path(tempfile.mkdtemp(prefix="cloverleaf-launch-"))
    logs = Path(cfg.log_dir) if cfg.log_dir else workdir
    logs.mkdir(parents=True, exist_ok=True)
    record_file = Path(record_path) if record_path else workdir / "record.json"
    late = {f.agent: f.t_s for f in cfg.faults if f.kind == "join"}
    mavlink = cfg.link == "mavlink" or cfg.field
    key_file = str(workdir / "signing.key") if cfg.signing else None
    if key_file:
        write_new_key(key_file)  # mode 0600, in the launch's own (0700) work directory
    udp_ports = [free_port(socket.SOCK_DGRAM) for _ in scenario.vehicles] if mavlink else []
    start = float(int(time.time()))  # the team's one time base, set once here for every process
    start_text = f"{start:.0f}"
    rover_port = free_port(socket.SOCK_DGRAM) if cfg.field else 0
    sim = SimSettings(scenario=cfg.scenario, clock=cfg.clock, scheme=scheme, speed=cfg.speed,
                      run_record=str(record_file), events=True, event_log=str(logs / "sim.jsonl"),
                      join=tuple(sorted(late.items())), mavlink_ports=tuple(udp_ports), mission_start=start_text,
                      reboot=cfg.reboots,
                      signing_key=key_file,
                      mesh=MeshSettings(mission=mission, listen=(endpoint,), tls=cfg.tls_dir))
    if cfg.field:  # autopilots powered up 40 s apart, stamping as ArduPlane does; the target on a rover
        sim = replace(sim, stamping="ardupilot", fixes=FixSettings(target_fixes="rover", rover_ports=(rover_port,)),
                      boot_s=tuple(60.0 + 40 * (len(ids) - 1 - i) for i in range(len(ids))))
    elif cfg.target_file:
        sim = replace(sim, fixes=FixSettings(target_fixes="none"))
    elif cfg.target_fixes == "camera":
        sim = replace(sim, fixes=FixSettings(target_fixes="camera"))
    agent_fixes = "camera" if cfg.target_fixes == "camera" and not (cfg.field or cfg.target_file) else "mesh"
    # the simulator listens before anyone else starts: a child that cannot reach it within
    # CHILD_CONNECT_TIMEOUT_S has a broken mesh, and exits (status 5) rather than wait forever
    mesh = MeshSettings(mission=mission, connect=(endpoint,), tls=cfg.tls_dir,
                        connect_timeout_s=CHILD_CONNECT_TIMEOUT_S)
    agents = []
    for i, vid in enumerate(ids):
        link: dict[str, Any] = ({"mavlink": f"udpout:127.0.0.1:{udp_ports[i]}", "engage": True,
                                 "tlog": str(logs / f"{vid}.tlog"), "signing_key": key_file} if udp_ports else {})
        agents.append(_child(vid, "agent", AgentSettings(
            vehicle_id=vid, scenario=cfg.scenario, clock=cfg.clock, scheme=scheme, mission_start=start_text,
            event_log=str(logs / f"{vid}.jsonl"), faults=cfg.plan_faults, mesh=mesh, target_fixes=agent_fixes,
            **link), workdir))
    target = None
    if cfg.field or cfg.target_file:  # the target source: the rover over MAVLink, or a track file
        source: dict[str, Any] = ({"mavlink": f"udpout:127.0.0.1:{rover_port}", "sysid": 10,
                                   "signing_key": key_file} if cfg.field else
                                  {"file": cfg.target_file, "follow": "ticks" if cfg.clock == "lockstep" else "utc"})
        target = _child("target", "target", TargetSettings(scenario=cfg.scenario, mission_start=start_text, mesh=mesh,
                                                          **source), workdir)
    view = viewer_settings(cfg.scenario, mission, endpoint, start, cfg.view, cfg.tls_dir)
    return MissionPlan(
        mission=mission, endpoint=endpoint, start_unix_s=start, duration_s=scenario.duration_s, workdir=workdir,
        logs=logs, record_file=record_file, log_level=cfg.log_level, sim=_child("sim", "sim", sim, workdir),
        viewer=_child("viewer", "view", view, workdir) if view else None, viewer_ready_s=60.0 + cfg.view.view_wait_s,
        target=target, agents=tuple(agents), faults=tuple(sorted(cfg.faults, key=lambda f: f.t_s)),
        wall_limit_s=cfg.timeout_s or 300.0 + 5.0 * scenario.duration_s / max(cfg.speed, 1e-3),
        grace_s=cfg.grace_s, quiet=cfg.quiet)


def mission_name(scenario_name: str) -> str:
    return f"{scenario_name}-{os.getpid()}"
