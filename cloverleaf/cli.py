"""The `cloverleaf` command line.

argparse only lives here; each sub-command calls one function of the package with a
typed configuration, so the same behaviour is reachable from Python and from tests.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Any, Sequence

from cloverleaf.scenario import SCHEMES, ScenarioError, load_scenario

log = logging.getLogger("cloverleaf")


def _setup_logging(level: str) -> None:
    logging.basicConfig(
        level=getattr(logging, level.upper()),
        format="%(asctime)s %(levelname)-7s %(name)s: %(message)s",
        datefmt="%H:%M:%S",
        stream=sys.stderr,
    )


def format_summary(summary: dict[str, Any]) -> str:
    """A human-readable table of the SPEC §7 figures."""

    def f(v: Any, fmt: str = ".3f") -> str:
        return "—" if v is None else format(v, fmt)

    sm = summary["solve_ms"]
    lines = [
        f"scenario {summary['scenario']}  scheme {summary['scheme']}  {summary['duration_s']:g} s simulated"
        f" in {summary['wall_s']:.1f} s wall",
        f"  coverage {f(summary['coverage'])}   overlap {f(summary['overlap'])}   first sight "
        f"{f(summary['first_sight_s'], '.1f')} s   max range {f(summary['max_range_m'], '.0f')} m",
        f"  replans {summary['replans']}   failed solves {summary['failed_solves']}   fallbacks "
        f"{summary.get('fallbacks', 0)}   solve ms median {f(sm['median'], '.2f')} p95 {f(sm['p95'], '.2f')}"
        f" max {f(sm['max'], '.2f')}",
        f"  {'vehicle':<10}{'coverage':>10}{'first s':>9}{'max m':>8}{'replans':>9}{'failed':>8}{'med ms':>8}",
    ]
    for vid, pv in summary["per_vehicle"].items():
        lines.append(
            f"  {vid:<10}{f(pv['coverage']):>10}{f(pv['first_sight_s'], '.1f'):>9}"
            f"{f(pv['max_range_m'], '.0f'):>8}{pv['replans']:>9}{pv['failed_solves']:>8}"
            f"{f(pv['solve_ms']['median'], '.2f'):>8}"
        )
    if "window" in summary:
        w = summary["window"]
        lines.append(f"  window {w['from_s']:g}–{w['to_s']:g} s: coverage {w['coverage']:.3f} overlap {w['overlap']:.3f}")
    return "\n".join(lines)


def _window(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"window must be A:B in seconds, got {text!r}") from None
    if b <= a:
        raise argparse.ArgumentTypeError(f"window end must be after its start, got {text!r}")
    return a, b


def cmd_run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from sim.closed_loop import run_closed_loop, summarize

    scenario = load_scenario(args.scenario)
    if args.scheme:
        scenario = scenario.with_scheme(args.scheme)
    log.info("running %s: %d vehicle(s), %g s, scheme %s", scenario.name, len(scenario.vehicles),
             scenario.duration_s, scenario.planner.scheme)
    with tqdm(total=scenario.duration_s, unit="sim s", disable=args.quiet, file=sys.stderr,
              bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]") as bar:
        record = run_closed_loop(scenario, progress=lambda t: bar.update(min(t, bar.total) - bar.n))
    _write_outputs(args, record, summarize(record, window=args.window))
    return 0


def _write_outputs(args: argparse.Namespace, record: Any, summary: dict[str, Any]) -> None:
    print(format_summary(summary))
    if getattr(args, "report", None):
        from sim.report import write_report

        page = write_report(record, args.report, summary)
        log.info("wrote report %s", page)
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
        log.info("wrote %s", args.json)
    if args.plot:
        from sim.plot import plot_run

        plot_run(record, args.plot, summary=summary)
        log.info("wrote %s", args.plot)


def cmd_report(args: argparse.Namespace) -> int:
    from sim.record import load_record
    from sim.report import write_report
    from sim.summary import summarize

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
    return MeshOptions(mission=args.mission or scenario_name, mode=args.mode or mode,
                       connect=tuple(args.connect), listen=tuple(args.listen), zenoh_config=args.zenoh_config,
                       lease_ms=getattr(args, "lease_ms", 1000), tls_dir=tls, tls_name=name)


def _default_endpoint(args: argparse.Namespace) -> str:
    return ("tls" if getattr(args, "tls", None) else "tcp") + "/127.0.0.1:7447"


def cmd_certs(args: argparse.Namespace) -> int:
    from cloverleaf.certs import make_mission_certs

    agents = [a for a in args.agents.split(",") if a]
    out = make_mission_certs(args.dir, ["sim", "router", *agents], tuple(args.hosts.split(",")))
    print(f"wrote a test CA and certificates for sim, router, {', '.join(agents)} to {out}")
    return 0


def _late(text: str) -> tuple[str, float]:
    agent, _, when = text.partition("@")
    try:
        return agent, float(when or 0.0)
    except ValueError:
        raise ScenarioError(f"--late: expected AGENT@SECONDS, got {text!r}") from None


def cmd_sim(args: argparse.Namespace) -> int:
    from cloverleaf.processes import serve_sim
    from sim.node import SimConfig

    scenario = load_scenario(args.scenario)
    if args.scheme:
        scenario = scenario.with_scheme(args.scheme)
    mesh = _mesh(args, scenario.name, "router", "sim")
    if not mesh.listen and not mesh.zenoh_config:
        mesh = type(mesh)(**{**mesh.__dict__, "listen": (_default_endpoint(args),)})
    ports = tuple(int(p) for p in args.mavlink_ports.split(",")) if args.mavlink_ports else ()
    if ports and len(ports) != len(scenario.vehicles):
        raise ScenarioError(f"--mavlink-ports: {len(ports)} ports for {len(scenario.vehicles)} vehicles")
    if args.mavlink and not ports:
        ports = tuple(14560 + i for i in range(1, len(scenario.vehicles) + 1))
    cfg = SimConfig(mission=mesh.mission, clock=args.clock, speed=args.speed, scheme=scenario.planner.scheme,
                    consensus_rounds=scenario.planner.consensus_rounds, plan_timeout_s=args.plan_timeout,
                    ready_timeout_s=args.ready_timeout, wait_for_agents=not args.no_agents,
                    link="mavlink" if (args.mavlink or ports) else "direct", mavlink_host=args.mavlink_host,
                    mavlink_ports=ports, roll_tau_s=args.roll_tau, late=tuple(_late(x) for x in args.late),
                    event_log=args.event_log)
    return serve_sim(scenario, mesh, cfg, args.record, args.progress)


def cmd_agent(args: argparse.Namespace) -> int:
    from agents.node import AgentConfig
    from cloverleaf.processes import serve_agent

    scenario = load_scenario(args.scenario)
    if args.scheme:
        scenario = scenario.with_scheme(args.scheme)
    scenario.vehicle(args.id)  # a clear error for an unknown id
    # A client routes everything through its router (the simulator or `cloverleaf router`),
    # which also enforces the TLS access rules; `--mode peer` builds a router-less mesh.
    mesh = _mesh(args, scenario.name, "client", args.id)
    if not mesh.connect and not mesh.zenoh_config:
        mesh = type(mesh)(**{**mesh.__dict__, "connect": (_default_endpoint(args),)})
    ps = scenario.planner
    bridge_cfg = None
    if args.mavlink:
        from agents.mavlink_bridge import BridgeConfig

        v = scenario.vehicle(args.id)
        bridge_cfg = BridgeConfig(connection=args.mavlink, vehicle_id=args.id, home_lat_deg=scenario.home_lat_deg,
                                  home_lon_deg=scenario.home_lon_deg, alt_m=v.alt_m,
                                  speed_min_m_s=v.limits.speed_min_m_s, speed_max_m_s=v.limits.speed_max_m_s)
    cfg = AgentConfig(vehicle_id=args.id, mission=mesh.mission, team=tuple(v.id for v in scenario.vehicles),
                      planner=scenario.planner_config(args.id), replan_s=ps.replan_s, scheme=ps.scheme,
                      consensus_rounds=ps.consensus_rounds, clock=args.clock, peer_wait_s=args.peer_wait,
                      stale_after_s=args.stale_after, plan_loss=args.plan_loss, plan_delay_s=args.plan_delay,
                      event_log=args.event_log, targets=tuple(t.id for t in scenario.targets))
    return serve_agent(cfg, mesh, bridge_cfg)


def cmd_router(args: argparse.Namespace) -> int:
    from cloverleaf.processes import MeshOptions, serve_router

    listen = tuple(args.listen) or (() if args.zenoh_config else (_default_endpoint(args),))
    mesh = MeshOptions(mission="router", mode="router", connect=tuple(args.connect), listen=listen,
                       zenoh_config=args.zenoh_config, tls_dir=args.tls, tls_name="router")
    return serve_router(mesh)


def cmd_launch(args: argparse.Namespace) -> int:
    from cloverleaf.launch import LaunchConfig, LaunchError, launch
    from sim.summary import summarize

    from cloverleaf.launch import Fault

    faults = tuple(Fault.parse(kind, text) for kind in ("kill", "freeze", "join") for text in getattr(args, kind))
    cfg = LaunchConfig(scenario=args.scenario, scheme=args.scheme, clock=args.clock, speed=args.speed,
                       log_level=args.child_log_level, quiet=args.quiet, timeout_s=args.timeout, link=args.link,
                       faults=faults, plan_loss=args.plan_loss, plan_delay_s=args.plan_delay, log_dir=args.log_dir,
                       tls_dir=args.tls)
    try:
        record, failures = launch(cfg)
    except LaunchError as exc:
        print(f"cloverleaf launch: {exc}", file=sys.stderr)
        return 1
    summary = summarize(record, window=args.window)
    extra = dict(record.extra)
    summary["membership"] = membership_summary(extra.pop("membership_observed", []), record.extra.get("faults", []),
                                               record.scenario.duration_s)
    summary["mesh"] = {**extra, "failures": failures}
    _write_outputs(args, record, summary)
    for who, why in failures.items():
        print(f"cloverleaf launch: {who} {why}", file=sys.stderr)
    return 1 if failures else 0


def membership_summary(observed: list[dict], faults: list[dict], mission_end_s: float = float("inf")) -> list[dict]:
    """[{t_s, agent, event, seen_by, after_s}]: each membership change each process saw;
    after_s is measured from the injected fault (or None when none was injected)."""
    out = []
    for ev in observed:
        event = "joined" if ev["alive"] else "left"
        fault = next((f for f in faults if f["agent"] == ev["agent"] and (f["kind"] == "join") == ev["alive"]), None)
        if fault is None and (ev["alive"] or ev["t_s"] >= mission_end_s - 1e-6):
            continue  # the ordinary start and end of the mission
        after = None if fault is None else round(ev["wall_s"] - fault["wall_s"], 3)
        out.append({"t_s": round(fault["t_s"] if fault else ev["t_s"], 2), "agent": ev["agent"], "event": event,
                    "seen_by": ev["observer"], "after_s": after})
    return sorted(out, key=lambda e: (e["t_s"], e["agent"], e["seen_by"]))


def _add_mesh_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("mesh (Zenoh)")
    g.add_argument("--mission", help="mission name prefixing every key (default: the scenario's name)")
    g.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="Zenoh endpoint to connect to, e.g. tcp/10.0.0.1:7447 (repeatable)")
    g.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help="Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable)")
    g.add_argument("--zenoh-config", metavar="FILE", help="Zenoh JSON5 configuration; the options above override it")
    g.add_argument("--mode", choices=["peer", "client", "router"], help="Zenoh mode (default depends on the process)")
    g.add_argument("--tls", metavar="DIR", help="mutual TLS with the certificates in DIR (cloverleaf certs); "
                                                "endpoints become tls/...; a router enforces per-agent access rules")


def _add_clock_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--clock", choices=["lockstep", "realtime"], default="lockstep",
                   help="lockstep: the simulator waits for each cycle's plans (reproducible); "
                        "realtime: wall clock x --speed, plans take effect when they arrive")
    p.add_argument("--scheme", choices=SCHEMES, help="override the scenario's coordination scheme")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cloverleaf",
        description="Distributed DCNLP path planning for camera-carrying fixed-wing UAVs.",
    )
    parser.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="fly a scenario with every agent and the simulator in one process (lockstep)")
    run.add_argument("scenario", help="scenario TOML file (see scenarios/)")
    run.add_argument("--scheme", choices=SCHEMES, help="override the scenario's coordination scheme")
    run.add_argument("--json", metavar="FILE", help="write the summary figures as JSON")
    run.add_argument("--plot", metavar="FILE.png", help="draw paths, footprints and the view timeline")
    run.add_argument("--window", type=_window, metavar="A:B", help="also report coverage over mission time A..B s")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--report", metavar="DIR", help="write the run record, figures and a Markdown summary to DIR")
    run.set_defaults(func=cmd_run)

    report = sub.add_parser("report", help="paper-style figures and a one-page summary of a saved run")
    report.add_argument("run", help="a run record (record.json) or the directory --report wrote")
    report.add_argument("--out", metavar="DIR", help="where to write (default: beside the record)")
    report.add_argument("--window", type=_window, metavar="A:B")
    report.set_defaults(func=cmd_report)

    launch = sub.add_parser("launch", help="start the simulator and one agent process per vehicle on this machine")
    launch.add_argument("scenario")
    _add_clock_args(launch)
    launch.add_argument("--speed", type=float, default=1.0, help="realtime clock: simulated seconds per wall second")
    launch.add_argument("--json", metavar="FILE")
    launch.add_argument("--plot", metavar="FILE.png")
    launch.add_argument("--window", type=_window, metavar="A:B")
    launch.add_argument("--timeout", type=float, metavar="S", help="wall-time limit for the whole mission")
    launch.add_argument("--child-log-level", default="warning", choices=["debug", "info", "warning", "error"])
    launch.add_argument("--link", choices=["direct", "mavlink"], default="direct",
                        help="direct: the simulator flies the plans; mavlink: every agent flies its plan through "
                             "its MAVLink bridge and its vehicle's simulated autopilot")
    launch.add_argument("--quiet", action="store_true")
    launch.add_argument("--report", metavar="DIR", help="write the run record, figures and a Markdown summary to DIR")
    faults = launch.add_argument_group("fault injection (for testing the team's resilience)")
    faults.add_argument("--kill", action="append", default=[], metavar="AGENT@S",
                        help="SIGKILL the agent at mission time S (repeatable)")
    faults.add_argument("--freeze", action="append", default=[], metavar="AGENT@S",
                        help="SIGSTOP the agent at mission time S: alive to the OS, silent on the mesh")
    faults.add_argument("--join", action="append", default=[], metavar="AGENT@S",
                        help="start the agent only at mission time S (a late joiner)")
    faults.add_argument("--plan-loss", type=float, default=0.0, metavar="P",
                        help="every agent drops this fraction of the peer plans it receives")
    faults.add_argument("--plan-delay", type=float, default=0.0, metavar="S",
                        help="every agent holds each received peer plan this many wall seconds")
    launch.add_argument("--log-dir", metavar="DIR", help="keep each process's JSONL run log here")
    launch.add_argument("--tls", metavar="DIR", help="run the mission over mutual TLS with access control; "
                                                     "certificates are made in DIR if it has none")
    launch.set_defaults(func=cmd_launch)

    simp = sub.add_parser("sim", help="the simulator process: truth, states, target fixes; flies the agents' plans")
    simp.add_argument("scenario")
    _add_clock_args(simp)
    simp.add_argument("--speed", type=float, default=1.0)
    simp.add_argument("--record", metavar="FILE", help="write the run record (JSON) at the end")
    simp.add_argument("--progress", action="store_true", help="print 'progress T' lines on stdout")
    simp.add_argument("--plan-timeout", type=float, default=10.0, metavar="S",
                      help="lockstep: longest wall wait for a cycle's plans")
    simp.add_argument("--ready-timeout", type=float, default=180.0, metavar="S",
                      help="longest wait for every agent to report ready")
    simp.add_argument("--no-agents", action="store_true",
                      help="do not wait for agents: the vehicles fly on their own (e.g. for a ground station)")
    simp.add_argument("--mavlink", action="store_true",
                      help="expose every vehicle as a MAVLink endpoint (ports 14561, 14562, ...) and obey MAVLink "
                           "commands through a simulated ArduPlane inner loop")
    simp.add_argument("--mavlink-ports", metavar="P1,P2,...", help="UDP port per vehicle (implies --mavlink)")
    simp.add_argument("--mavlink-host", default="127.0.0.1", help="address the MAVLink ports bind to")
    simp.add_argument("--roll-tau", type=float, default=0.5, metavar="S", help="inner-loop roll time constant")
    simp.add_argument("--late", action="append", default=[], metavar="AGENT@S",
                      help="an agent that joins at mission time S: not waited for at the start; in lockstep the "
                           "clock waits for it at S")
    simp.add_argument("--event-log", metavar="FILE", help="append one JSON record per event")
    _add_mesh_args(simp)
    simp.set_defaults(func=cmd_sim)

    agent = sub.add_parser("agent", help="one aircraft's planner; needs only the scenario file and the mesh")
    agent.add_argument("--id", required=True, help="vehicle id in the scenario, e.g. uav1")
    agent.add_argument("scenario")
    _add_clock_args(agent)
    agent.add_argument("--peer-wait", type=float, default=2.0, metavar="S",
                       help="lockstep: longest wall wait for a peer's plan in one round")
    agent.add_argument("--stale-after", type=float, default=10.0, metavar="S",
                       help="ignore a peer plan that started more than S mission seconds ago")
    agent.add_argument("--plan-loss", type=float, default=0.0, metavar="P", help="fault injection: drop received plans")
    agent.add_argument("--plan-delay", type=float, default=0.0, metavar="S", help="fault injection: delay received plans")
    agent.add_argument("--event-log", metavar="FILE", help="append one JSON record per event")
    agent.add_argument("--mavlink", metavar="CONNECTION",
                       help="fly through an autopilot: a pymavlink connection string (udpout:HOST:PORT, udpin:..., "
                            "tcp:HOST:PORT, /dev/ttyUSB0,57600); the state then comes from its telemetry")
    _add_mesh_args(agent)
    agent.set_defaults(func=cmd_agent)

    router = sub.add_parser("router", help="a Zenoh router hosted in Python, for agents on several hosts")
    router.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    router.add_argument("--connect", action="append", default=[], metavar="ENDPOINT")
    router.add_argument("--zenoh-config", metavar="FILE")
    router.add_argument("--tls", metavar="DIR", help="mutual TLS and per-agent access rules (cloverleaf certs)")
    router.set_defaults(func=cmd_router)

    certs = sub.add_parser("certs", help="make a test CA and one certificate per process, for --tls")
    certs.add_argument("dir")
    certs.add_argument("--agents", required=True, help="comma-separated vehicle ids, e.g. uav1,uav2")
    certs.add_argument("--hosts", default="localhost,127.0.0.1", help="names/addresses the certificates are valid for")
    certs.set_defaults(func=cmd_certs)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _setup_logging(args.log_level)
    try:
        return int(args.func(args))
    except ScenarioError as exc:
        print(f"cloverleaf: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cloverleaf: interrupted", file=sys.stderr)
        return 130
    except (OSError, TimeoutError) as exc:  # ports in use, unreachable autopilots, missing files
        print(f"cloverleaf: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
