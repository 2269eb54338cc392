"""From a process's settings (`cloverleaf.process_settings`, from flags or a configuration
file) to its runtime configuration, and the process itself (`cloverleaf.processes`):
the one place `cloverleaf sim` and `cloverleaf agent` are built, launched or deployed.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import replace
from typing import Any

from cloverleaf.kernel.tables import NAME_RE, NAME_RULE, ScenarioError
from cloverleaf.process_settings import AgentSettings, MeshSettings, SimSettings, TargetSettings, ViewerSettings

log = logging.getLogger("cloverleaf")


def scenario_of(path: str, scheme: str | None, announce: bool = True) -> Any:
    """The scenario file, under `scheme` if given; `announce`: log the planner settings
    chosen for what the file left unset (once per command: a second read stays quiet)."""
    from cloverleaf.coordinator import scheme_names
    from cloverleaf.kernel.scenario import load_scenario

    if not path:
        raise ScenarioError("no scenario file (give one, or `scenario` in --config)")
    scenario = load_scenario(path, scheme_names())
    # what the file left unset, and what was chosen
    for key, choice in scenario.planner_choices.items() if announce else ():
        log.info("%s: planner %s = %g (not set in the file: %s)", scenario.name, key, choice.value, choice.why)
    return scenario.with_scheme(scheme, scheme_names()) if scheme else scenario


def mission_start(given: str | None, scenario: Any, default_now: bool = False) -> float | None:
    """The mission's start (UTC): `given` (--mission-start), else the mission file's
    start_utc, else (for the simulator) now, whole seconds."""
    from cloverleaf.kernel.clock import parse_utc

    if given:
        try:
            return parse_utc(given)
        except ValueError as exc:
            raise ScenarioError(f"--mission-start: {exc}") from None
    if scenario.start_unix_s is not None:
        return float(scenario.start_unix_s)
    return float(int(time.time())) if default_now else None


def default_endpoint(tls: str | None) -> str:
    return ("tls" if tls else "tcp") + "/127.0.0.1:7447"


def connect_timeout(given: float | None, default: float) -> float:
    """--connect-timeout checked: seconds >= 0, or inf (forever)."""
    value = default if given is None else given
    if math.isnan(value) or value < 0:
        raise ScenarioError(f"--connect-timeout: expected seconds >= 0 or inf, got {value}")
    return value


def mesh_options(m: MeshSettings, scenario_name: str, mode: str, name: str, wait_s: float = 0.0) -> Any:
    """How the process `name` joins the mesh; `mode` is its default Zenoh mode and
    `wait_s` how long it waits for its network unless told (agents and target sources on a
    companion computer: forever). A router listens, anyone else connects, on the default
    endpoint unless told otherwise."""
    from cloverleaf.processes import MeshOptions
    from cloverleaf.protocol.mesh_wait import endpoint_problem

    mission = m.mission or scenario_name
    if not NAME_RE.match(mission):  # it prefixes every key: no wildcards, no separators
        raise ScenarioError(f"mission name {mission!r} (--mission or the scenario's name) must be {NAME_RULE}")
    for ep in m.connect + m.listen:  # a mistyped endpoint is an error now, not a network to wait for
        problem = endpoint_problem(ep)
        if problem:
            raise ScenarioError(problem)
    opts = MeshOptions(mission=mission, mode=m.mode or mode, connect=m.connect, listen=m.listen,
                       zenoh_config=m.zenoh_config, tls_dir=m.tls, tls_name=name, mode_given=m.mode is not None,
                       connect_timeout_s=connect_timeout(m.connect_timeout_s, wait_s))
    if not m.zenoh_config:
        if mode == "router" and not m.listen:
            opts = replace(opts, listen=(default_endpoint(m.tls),))
        elif mode != "router" and not m.connect:
            opts = replace(opts, connect=(default_endpoint(m.tls),))
    return opts


def _count(values: tuple[Any, ...], what: str, n: int) -> tuple[Any, ...]:
    if values and len(values) != n:
        raise ScenarioError(f"{what}: {len(values)} values for {n}")
    return values


def vehicle_key(path: str | None) -> Any:
    """The simulated vehicles' signing key from `path` (None: no signing); a bad file is one line."""
    from cloverleaf.protocol.mavlink.signing import SigningKeyError, load_key
    from cloverleaf.sim.ardupilot.signing import VehicleKey

    if not path:
        return None
    try:
        return VehicleKey(load_key(path), path)
    except SigningKeyError as exc:
        raise ScenarioError(str(exc)) from None


def check_key(path: str | None) -> str | None:
    """`path` if it holds a usable signing key (a bad one is one line before anything starts)."""
    from cloverleaf.protocol.mavlink.signing import SigningKeyError, load_key

    try:
        if path:
            load_key(path)
    except SigningKeyError as exc:
        raise ScenarioError(str(exc)) from None
    return path or None


def source_sysid(s: TargetSettings, target_index: int, n_vehicles: int) -> int:
    """The target source's own system id: given, or 200 + the target's place; never 255
    (the ground station's), the tracked system's or a vehicle's default (1..n)."""
    own = s.own_sysid if s.own_sysid is not None else 200 + target_index
    if not 1 <= own <= 254 or own == s.sysid or own <= n_vehicles:
        raise ScenarioError(f"--own-sysid {own}: must be 1..254 and neither the tracked system ({s.sysid}) nor a "
                            f"vehicle's (1..{n_vehicles})")
    return own


def run_sim(s: SimSettings) -> int:
    from cloverleaf.child_events import Reporter
    from cloverleaf.processes import serve_sim
    from cloverleaf.sim.ardupilot.rover import RoverOptions
    from cloverleaf.sim.fleet import FleetOptions
    from cloverleaf.sim.node import SimConfig
    from cloverleaf.sim.truth.fixes import FixOptions
    from cloverleaf.view_launch import sim_viewer

    scenario = scenario_of(s.scenario, s.scheme)
    mesh = mesh_options(s.mesh, scenario.name, "router", "sim")
    n = len(scenario.vehicles)
    if s.mavlink_ports and len(s.mavlink_ports) != n:
        raise ScenarioError(f"--mavlink-ports: {len(s.mavlink_ports)} ports for {n} vehicles")
    ports = s.mavlink_ports or (tuple(14560 + i for i in range(1, n + 1)) if s.link == "mavlink" else ())
    start = mission_start(s.mission_start, scenario, default_now=True)
    assert start is not None
    key = vehicle_key(s.signing_key)
    fleet = FleetOptions(host=s.mavlink_host, ports=ports, roll_tau_s=s.roll_tau_s, stamping=s.stamping,
                         boot_s=_count(s.boot_s, "--boot-s", n), start_unix_s=start, reboots=s.reboot,
                         signing_key=key)
    unknown = sorted({vid for vid, _, _ in s.reboot} - {v.id for v in scenario.vehicles})
    if unknown or (s.reboot and not ports):
        raise ScenarioError(f"--reboot: {'no vehicle ' + ', '.join(unknown) if unknown else 'needs --link mavlink'}")
    late = [f"{vid}@{at:g}" for vid, at, _ in s.reboot if at > scenario.duration_s]  # (it would never happen)
    if late:
        raise ScenarioError(f"--reboot {', '.join(late)}: after the mission's end ({scenario.duration_s:g} s)")
    f = s.fixes
    fixes = FixOptions(source=f.target_fixes, noise_m=f.fix_noise_m, rate_hz=f.fix_rate_hz, dropout=f.fix_dropout,
                       outages=f.fix_outages, rover_ports=_count(f.rover_ports, "--rover-ports", len(scenario.targets)),
                       rover=RoverOptions(host=s.mavlink_host, rate_hz=f.fix_rate_hz or 1.0,
                                          noise_m=f.fix_noise_m or 5.0, start_unix_s=start, signing_key=key))
    cfg = SimConfig(mission=mesh.mission, clock=s.clock, speed=s.speed, scheme=scenario.planner.scheme,
                    consensus_rounds=scenario.planner.consensus_rounds, plan_timeout_s=s.plan_timeout_s,
                    ready_timeout_s=s.ready_timeout_s, wait_for_agents=not s.no_agents,
                    link="mavlink" if ports else "direct", fleet=fleet, fixes=fixes, late=s.join,
                    event_log=s.event_log)
    viewer = sim_viewer(s.view, s.scenario, mesh.mission, mesh.listen, start, s.mesh.tls)
    return serve_sim(scenario, mesh, cfg, s.run_record, Reporter(s.events), s.progress or s.events, start, viewer)


def run_agent(s: AgentSettings) -> int:
    from cloverleaf.agents.config import MISSION_START_NEEDED, AgentConfig
    from cloverleaf.agents.link import LinkContext
    from cloverleaf.coordinator.assignment import team_assigner
    from cloverleaf.kernel.search import SearchSettings, camera_filter, target_starts, team_search
    from cloverleaf.processes import serve_agent
    from cloverleaf.protocol.door import Bounds
    from cloverleaf.protocol.keys import Keys
    from cloverleaf.protocol.mavlink.connection import check_connection
    from cloverleaf.protocol.transport import Transport

    if not s.vehicle_id:
        raise ScenarioError("agent: no vehicle id (--id, or vehicle_id in --config)")
    scenario = scenario_of(s.scenario, s.scheme)
    scenario.vehicle(s.vehicle_id)  # a clear error for an unknown id
    # A client routes everything through its router (the simulator or `cloverleaf router`),
    # which also enforces the TLS access rules; `--mode peer` builds a router-less mesh.
    mesh = mesh_options(s.mesh, scenario.name, "client", s.vehicle_id, wait_s=math.inf)
    ps = scenario.planner
    team = tuple(v.id for v in scenario.vehicles)
    sysid = s.sysid if s.sysid is not None else team.index(s.vehicle_id) + 1
    key_file = check_key(s.signing_key)
    if s.mavlink:  # what the link will refuse, refused now: before the wait for the network
        check_connection(s.mavlink)
        if mission_start(s.mission_start, scenario) is None:
            raise ValueError(MISSION_START_NEEDED)

    def link_ctx(transport: Transport) -> LinkContext:
        return LinkContext.for_vehicle(scenario, s.vehicle_id, Keys(mesh.mission), transport, s.mavlink,
                                       mission_start_unix_s=mission_start(s.mission_start, scenario), sysid=sysid,
                                       engage=s.engage, time_source=s.time_source, tlog=s.tlog,
                                       signing_key=key_file)

    camera = s.target_fixes == "camera"
    cfg = AgentConfig(vehicle_id=s.vehicle_id, mission=mesh.mission, team=team,
                      planner=scenario.planner_config(s.vehicle_id), replan_s=ps.replan_s, scheme=ps.scheme,
                      consensus_rounds=ps.consensus_rounds, clock=s.clock, peer_wait_s=s.peer_wait_s,
                      stale_after_s=s.stale_after_s, faults=s.faults, event_log=s.event_log,
                      targets=tuple(t.id for t in scenario.targets),
                      estimation=camera_filter(scenario.filter) if camera else scenario.filter,
                      target_starts=target_starts(scenario) if camera else (),
                      search=team_search(SearchSettings(), scenario) if camera else None,
                      bounds=Bounds.for_scenario(scenario),
                      sim_gone_timeout_s=s.sim_gone_s)
    return serve_agent(cfg, mesh, "mavlink" if s.mavlink else "mesh", link_ctx, team_assigner(scenario))


def run_target(s: TargetSettings) -> int:
    from cloverleaf.processes import serve_target
    from cloverleaf.target_source import SourceConfig

    sources = [k for k, given in (("mavlink", s.mavlink), ("file", s.file), ("detections", s.detections)) if given]
    if len(sources) != 1:
        raise ScenarioError("target: exactly one source: --mavlink, --file or --detections"
                            + (f" (given: {', '.join(sources)})" if sources else ""))
    scenario = scenario_of(s.scenario, None)
    ids = [t.id for t in scenario.targets]
    target = s.target or (ids[0] if ids else "")
    if target not in ids:
        raise ScenarioError(f"--target: no target {target!r} in {scenario.name} ({ids})")
    mesh = mesh_options(s.mesh, scenario.name, "client", f"source-{target}", wait_s=math.inf)
    cfg = SourceConfig(kind=sources[0], target=target, mission=mesh.mission, home_lat_deg=scenario.home_lat_deg,
                       home_lon_deg=scenario.home_lon_deg,
                       mission_start_unix_s=mission_start(s.mission_start, scenario), connection=s.mavlink,
                       sysid=s.sysid, component=s.component, message=s.message, time_source=s.time_source,
                       tlog=s.tlog, file=s.file, follow=s.follow, sigma_m=s.sigma_m,
                       own_sysid=source_sysid(s, ids.index(target), len(scenario.vehicles)),
                       signing_key=check_key(s.signing_key))
    return serve_target(cfg, mesh)


def run_view(s: ViewerSettings) -> int:
    from cloverleaf.child_events import Reporter
    from cloverleaf.live_view import ViewConfig
    from cloverleaf.processes import serve_view

    scenario = scenario_of(s.scenario, None)
    mesh = mesh_options(s.mesh, scenario.name, "client", "viewer")
    cfg = ViewConfig(mission=mesh.mission, host=s.host, port=s.port or None, record_mcap=s.record_mcap,
                     wait_client_s=s.wait_client_s, mission_start_unix_s=mission_start(s.mission_start, scenario))
    return serve_view(scenario, cfg, mesh, Reporter(s.events))
