"""The `cloverleaf` sub-commands: each turns parsed arguments into one typed configuration
and calls one function of the package, so the same behaviour is reachable from Python.

Heavy modules (CasADi, Zenoh, matplotlib) are imported inside the command that needs
them, so `cloverleaf --help` stays instant.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Any

from cloverleaf.coordinator import scheme_names
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.kernel.tables import NAME_RE, NAME_RULE, ScenarioError
from cloverleaf.text import format_summary, membership_summary

log = logging.getLogger("cloverleaf")


def cmd_run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from cloverleaf.closed_loop import run_closed_loop
    from cloverleaf.sim.reporting.summary import summarize

    check_outputs(args)
    scenario = load_scenario(args.scenario, scheme_names())
    if args.scheme:
        scenario = scenario.with_scheme(args.scheme, scheme_names())
    log.info("running %s: %d vehicle(s), %g s, scheme %s", scenario.name, len(scenario.vehicles),
             scenario.duration_s, scenario.planner.scheme)
    with tqdm(total=scenario.duration_s, unit="sim s", disable=args.quiet, file=sys.stderr,
              bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]") as bar:
        record = run_closed_loop(scenario, progress=lambda t: bar.update(min(t, bar.total) - bar.n))
    _write_outputs(args, record, summarize(record, window=args.window))
    return 0


def check_outputs(args: argparse.Namespace) -> None:
    """Before a run: the figures it is asked for need the [report] extra (say so now, not after it)."""
    if getattr(args, "plot", None) or getattr(args, "report", None):
        import cloverleaf.sim.reporting.report  # noqa: F401


def _write_outputs(args: argparse.Namespace, record: Any, summary: dict[str, Any]) -> None:
    print(format_summary(summary))
    if getattr(args, "report", None):
        from cloverleaf.sim.reporting.report import write_report

        page = write_report(record, args.report, summary)
        log.info("wrote report %s", page)
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
        log.info("wrote %s", args.json)
    if args.plot:
        from cloverleaf.sim.reporting.plot import plot_run

        plot_run(record, args.plot, summary=summary)
        log.info("wrote %s", args.plot)


def cmd_report(args: argparse.Namespace) -> int:
    from cloverleaf.sim.reporting.record import load_record
    from cloverleaf.sim.reporting.report import write_report
    from cloverleaf.sim.reporting.summary import summarize

    path = Path(args.run)
    if path.is_dir():
        path = path / "record.json"
    if not path.exists():
        print(f"cloverleaf report: no run record at {path} (write one with --report DIR)", file=sys.stderr)
        return 2
    record = load_record(path)
    out = Path(args.out) if args.out else path.parent
    page = write_report(record, out, summarize(record, window=args.window))
    print(page)
    return 0


def _mesh(args: argparse.Namespace, scenario_name: str, mode: str, name: str = "sim") -> Any:
    from cloverleaf.processes import MeshOptions

    tls = getattr(args, "tls", None)
    mission = args.mission or scenario_name
    if not NAME_RE.match(mission):  # it prefixes every key: no wildcards, no separators
        raise ScenarioError(f"mission name {mission!r} (--mission or the scenario's name) must be {NAME_RULE}")
    return MeshOptions(mission=mission, mode=args.mode or mode,
                       connect=tuple(args.connect), listen=tuple(args.listen), zenoh_config=args.zenoh_config,
                       lease_ms=getattr(args, "lease_ms", 1000), tls_dir=tls, tls_name=name,
                       mode_given=args.mode is not None)


def _default_endpoint(args: argparse.Namespace) -> str:
    return ("tls" if getattr(args, "tls", None) else "tcp") + "/127.0.0.1:7447"


def cmd_certs(args: argparse.Namespace) -> int:
    from cloverleaf.certs import make_mission_certs

    agents = [a for a in args.agents.split(",") if a]
    for a in agents:  # each names a certificate file in DIR
        if not NAME_RE.match(a):
            raise ScenarioError(f"--agents: {a!r} must be {NAME_RULE}")
    out = make_mission_certs(args.dir, ["sim", "router", *agents], tuple(args.hosts.split(",")))
    print(f"wrote a test CA and certificates for sim, router, {', '.join(agents)} to {out}")
    return 0


def _late(text: str) -> tuple[str, float]:
    agent, _, when = text.partition("@")
    try:
        return agent, float(when or 0.0)
    except ValueError:
        raise ScenarioError(f"--late: expected AGENT@SECONDS, got {text!r}") from None


def _start(args: argparse.Namespace, scenario: Any, default_now: bool = False) -> float | None:
    """The mission's start (UTC): --mission-start, else the mission file's start_utc, else
    (for the simulator) now, whole seconds."""
    import time

    from cloverleaf.kernel.clock import parse_utc

    if getattr(args, "mission_start", None):
        try:
            return parse_utc(args.mission_start)
        except ValueError as exc:
            raise ScenarioError(f"--mission-start: {exc}") from None
    if scenario.start_unix_s is not None:
        return float(scenario.start_unix_s)
    return float(int(time.time())) if default_now else None


def _floats(text: str | None, what: str, n: int) -> tuple[float, ...]:
    if not text:
        return ()
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise ScenarioError(f"{what}: expected comma-separated numbers, got {text!r}") from None
    if len(vals) != n:
        raise ScenarioError(f"{what}: {len(vals)} values for {n}")
    return vals


def cmd_sim(args: argparse.Namespace) -> int:
    from cloverleaf.processes import serve_sim
    from cloverleaf.sim.ardupilot.rover import RoverOptions
    from cloverleaf.sim.fleet import FleetOptions
    from cloverleaf.sim.node import SimConfig
    from cloverleaf.sim.truth.fixes import FixOptions
    from cloverleaf.view_launch import sim_view_command

    scenario = load_scenario(args.scenario, scheme_names())
    if args.scheme:
        scenario = scenario.with_scheme(args.scheme, scheme_names())
    mesh = _mesh(args, scenario.name, "router", "sim")
    if not mesh.listen and not mesh.zenoh_config:
        mesh = type(mesh)(**{**mesh.__dict__, "listen": (_default_endpoint(args),)})
    ports = tuple(int(p) for p in args.mavlink_ports.split(",")) if args.mavlink_ports else ()
    if ports and len(ports) != len(scenario.vehicles):
        raise ScenarioError(f"--mavlink-ports: {len(ports)} ports for {len(scenario.vehicles)} vehicles")
    if args.mavlink and not ports:
        ports = tuple(14560 + i for i in range(1, len(scenario.vehicles) + 1))
    start = _start(args, scenario, default_now=True)
    assert start is not None
    fleet = FleetOptions(host=args.mavlink_host, ports=ports, roll_tau_s=args.roll_tau, stamping=args.stamping,
                         boot_s=_floats(args.boot_s, "--boot-s", len(scenario.vehicles)), start_unix_s=start)
    rover_ports = tuple(int(x) for x in _floats(args.rover_ports, "--rover-ports", len(scenario.targets)))
    fixes = FixOptions(source=args.target_fixes, noise_m=args.fix_noise, rate_hz=args.fix_rate,
                       dropout=args.fix_dropout, outages=tuple(args.fix_outage), rover_ports=rover_ports,
                       rover=RoverOptions(host=args.mavlink_host, rate_hz=args.fix_rate or 1.0,
                                          noise_m=args.fix_noise or 5.0, start_unix_s=start))
    cfg = SimConfig(mission=mesh.mission, clock=args.clock, speed=args.speed, scheme=scenario.planner.scheme,
                    consensus_rounds=scenario.planner.consensus_rounds, plan_timeout_s=args.plan_timeout,
                    ready_timeout_s=args.ready_timeout, wait_for_agents=not args.no_agents,
                    link="mavlink" if (args.mavlink or ports) else "direct", fleet=fleet, fixes=fixes,
                    late=tuple(_late(x) for x in args.late), event_log=args.event_log)
    view = sim_view_command(args, args.scenario, mesh.mission, mesh.listen, start)
    return serve_sim(scenario, mesh, cfg, args.record, args.progress, start, view)


def cmd_agent(args: argparse.Namespace) -> int:
    from cloverleaf.agents.config import AgentConfig
    from cloverleaf.agents.link import LinkContext
    from cloverleaf.coordinator.assignment import team_assigner
    from cloverleaf.processes import serve_agent
    from cloverleaf.protocol.keys import Keys
    from cloverleaf.protocol.transport import Transport

    scenario = load_scenario(args.scenario, scheme_names())
    if args.scheme:
        scenario = scenario.with_scheme(args.scheme, scheme_names())
    scenario.vehicle(args.id)  # a clear error for an unknown id
    # A client routes everything through its router (the simulator or `cloverleaf router`),
    # which also enforces the TLS access rules; `--mode peer` builds a router-less mesh.
    mesh = _mesh(args, scenario.name, "client", args.id)
    if not mesh.connect and not mesh.zenoh_config:
        mesh = type(mesh)(**{**mesh.__dict__, "connect": (_default_endpoint(args),)})
    ps = scenario.planner

    sysid = args.sysid if args.sysid is not None else [v.id for v in scenario.vehicles].index(args.id) + 1

    def link_ctx(transport: Transport) -> LinkContext:
        return LinkContext.for_vehicle(scenario, args.id, Keys(mesh.mission), transport, args.mavlink,
                                       mission_start_unix_s=_start(args, scenario), sysid=sysid, engage=args.engage,
                                       time_source=args.time_source, tlog=args.tlog)

    cfg = AgentConfig(vehicle_id=args.id, mission=mesh.mission, team=tuple(v.id for v in scenario.vehicles),
                      planner=scenario.planner_config(args.id), replan_s=ps.replan_s, scheme=ps.scheme,
                      consensus_rounds=ps.consensus_rounds, clock=args.clock, peer_wait_s=args.peer_wait,
                      stale_after_s=args.stale_after, plan_loss=args.plan_loss, plan_delay_s=args.plan_delay,
                      event_log=args.event_log, targets=tuple(t.id for t in scenario.targets),
                      estimation=scenario.filter)
    return serve_agent(cfg, mesh, "mavlink" if args.mavlink else "mesh", link_ctx, team_assigner(scenario))


def cmd_target(args: argparse.Namespace) -> int:
    from cloverleaf.processes import serve_target
    from cloverleaf.target_source import SourceConfig

    scenario = load_scenario(args.scenario, scheme_names())
    ids = [t.id for t in scenario.targets]
    target = args.target or (ids[0] if ids else "")
    if target not in ids:
        raise ScenarioError(f"--target: no target {target!r} in {scenario.name} ({ids})")
    mesh = _mesh(args, scenario.name, "client", f"source-{target}")
    if not mesh.connect and not mesh.zenoh_config:
        mesh = type(mesh)(**{**mesh.__dict__, "connect": (_default_endpoint(args),)})
    kind = "mavlink" if args.mavlink else "file" if args.file else "detections"
    cfg = SourceConfig(kind=kind, target=target, mission=mesh.mission, home_lat_deg=scenario.home_lat_deg,
                       home_lon_deg=scenario.home_lon_deg, mission_start_unix_s=_start(args, scenario),
                       connection=args.mavlink, sysid=args.sysid, component=args.component, message=args.message,
                       time_source=args.time_source, tlog=args.tlog, file=args.file, follow=args.follow,
                       sigma_m=args.sigma)
    return serve_target(cfg, mesh)


def cmd_router(args: argparse.Namespace) -> int:
    from cloverleaf.processes import MeshOptions, serve_router

    listen = tuple(args.listen) or (() if args.zenoh_config else (_default_endpoint(args),))
    mesh = MeshOptions(mission="router", mode="router", connect=tuple(args.connect), listen=listen,
                       zenoh_config=args.zenoh_config, tls_dir=args.tls, tls_name="router")
    return serve_router(mesh)


def cmd_launch(args: argparse.Namespace) -> int:
    from cloverleaf.launch import Fault, LaunchConfig, LaunchError, launch
    from cloverleaf.sim.reporting.summary import summarize

    check_outputs(args)
    faults = tuple(Fault.parse(kind, text) for kind in ("kill", "freeze", "join") for text in getattr(args, kind))
    cfg = LaunchConfig(scenario=args.scenario, scheme=args.scheme, clock=args.clock, speed=args.speed,
                       log_level=args.child_log_level, quiet=args.quiet, timeout_s=args.timeout, link=args.link,
                       faults=faults, plan_loss=args.plan_loss, plan_delay_s=args.plan_delay, log_dir=args.log_dir,
                       tls_dir=args.tls, field=args.field, target_file=args.target_file, view=args.view,
                       view_port=args.view_port, view_wait_s=args.view_wait, record_mcap=args.record_mcap)
    try:
        record, failures = launch(cfg)
    except LaunchError as exc:
        print(f"cloverleaf launch: {exc}", file=sys.stderr)
        return 1
    summary = summarize(record, window=args.window)
    summary["membership"] = membership_summary(record.extra.membership_observed or [], record.extra.faults or [],
                                               record.scenario.duration_s)
    summary["mesh"] = {**record.extra.mesh_figures(), "failures": failures}
    _write_outputs(args, record, summary)
    for who, why in failures.items():
        print(f"cloverleaf launch: {who} {why}", file=sys.stderr)
    return 1 if failures else 0


def cmd_prepare(args: argparse.Namespace) -> int:
    """Build (and so compile and cache) the planner of every vehicle of every scenario given:
    each distinct problem structure compiles once, and later processes load it at once."""
    import time

    from cloverleaf.agents.planner import Planner

    for path in args.scenario:
        scenario = load_scenario(path, scheme_names())
        seen = set()
        start = time.perf_counter()
        for v in scenario.vehicles:
            cfg = scenario.planner_config(v.id)
            if cfg in seen:
                continue
            seen.add(cfg)
            Planner(cfg).solvers.wait_compiled()  # prepare is for waiting: the compiled library, now
        print(f"{path}: {len(scenario.vehicles)} planner(s) ready in {time.perf_counter() - start:.1f} s")
    return 0
