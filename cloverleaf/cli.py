"""The `cloverleaf` command line.

argparse only lives here; each sub-command calls one function of the package with a
typed configuration, so the same behaviour is reachable from Python and from tests.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from cloverleaf.commands import (
    cmd_agent,
    cmd_certs,
    cmd_launch,
    cmd_prepare,
    cmd_report,
    cmd_router,
    cmd_run,
    cmd_sim,
    cmd_target,
)
from cloverleaf.coordinator import scheme_names
from cloverleaf.kernel.extras import MissingExtra
from cloverleaf.kernel.tables import ScenarioError
from cloverleaf.view_command import add_view_parser
from cloverleaf.view_launch import add_launch_view_args

log = logging.getLogger("cloverleaf")


def _setup_logging(level: str) -> None:
    logging.basicConfig(
        level=getattr(logging, level.upper()),
        format="%(asctime)s %(levelname)-7s %(name)s: %(message)s",
        datefmt="%H:%M:%S",
        stream=sys.stderr,
    )


def _window(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"window must be A:B in seconds, got {text!r}") from None
    if b <= a:
        raise argparse.ArgumentTypeError(f"window end must be after its start, got {text!r}")
    return a, b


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


def _add_time_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mission-start", metavar="UTC",
                   help="the mission's start, the team's one time base: unix seconds or ISO 8601 "
                        "(2026-12-16T20:00:00Z); default: start_utc in the mission file")


def _add_clock_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--clock", choices=["lockstep", "realtime"], default="lockstep",
                   help="lockstep: the simulator waits for each cycle's plans (reproducible); "
                        "realtime: wall clock x --speed, plans take effect when they arrive")
    p.add_argument("--scheme", choices=scheme_names(), help="override the scenario's coordination scheme")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cloverleaf",
        description="Distributed DCNLP path planning for camera-carrying fixed-wing UAVs.",
    )
    parser.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="fly a scenario with every agent and the simulator in one process (lockstep)")
    run.add_argument("scenario", help="scenario TOML file (see scenarios/)")
    run.add_argument("--scheme", choices=scheme_names(), help="override the scenario's coordination scheme")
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
    launch.add_argument("--field", action="store_true",
                        help="field rehearsal (implies --link mavlink): autopilots stamp telemetry as ArduPlane does, "
                             "booted 40 s apart; the target rides a MAVLink rover read by a `cloverleaf target` "
                             "process; mission time from UTC")
    launch.add_argument("--target-file", metavar="TRACK",
                        help="target fixes from a track file (CSV or GeoJSON), replayed by a `cloverleaf target "
                             "--file` process; the simulator publishes none")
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
    add_launch_view_args(launch)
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
    simp.add_argument("--stamping", choices=["lockstep", "ardupilot"], default="lockstep",
                      help="telemetry time stamps: one per step, or each message when sent, as ArduPlane does")
    simp.add_argument("--boot-s", metavar="S1,S2,...", help="each autopilot's uptime at mission start")
    _add_time_arg(simp)
    fixes = simp.add_argument_group("target fixes (the simulator as a target source)")
    fixes.add_argument("--target-fixes", choices=["mesh", "rover", "none"], default="mesh",
                       help="mesh: target/<id> fixes from the truth; rover: each target rides a simulated MAVLink "
                            "rover (read it with `cloverleaf target --mavlink`); none: nobody is told")
    fixes.add_argument("--fix-noise", type=float, default=0.0, metavar="M", help="position error (1 sigma) of fixes")
    fixes.add_argument("--fix-rate", type=float, default=0.0, metavar="HZ",
                       help="fixes per second (0: with every state publication; rover: 1)")
    fixes.add_argument("--fix-dropout", type=float, default=0.0, metavar="P", help="lose each mesh fix with P")
    fixes.add_argument("--fix-outage", action="append", default=[], type=_window, metavar="A:B",
                       help="no mesh fixes from mission time A to B s (repeatable)")
    fixes.add_argument("--rover-ports", metavar="P1,...", help="UDP port of each target's rover")
    simp.add_argument("--late", action="append", default=[], metavar="AGENT@S",
                      help="an agent that joins at mission time S: not waited for at the start; in lockstep the "
                           "clock waits for it at S")
    simp.add_argument("--event-log", metavar="FILE", help="append one JSON record per event")
    _add_mesh_args(simp)
    add_launch_view_args(simp)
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
    agent.add_argument("--plan-delay", type=float, default=0.0, metavar="S",
                       help="fault injection: delay received plans")
    agent.add_argument("--event-log", metavar="FILE", help="append one JSON record per event")
    agent.add_argument("--mavlink", metavar="CONNECTION",
                       help="fly through an autopilot: a pymavlink connection string (udpout:HOST:PORT, udpin:..., "
                            "tcp:HOST:PORT, /dev/ttyAMA0,921600); the state then comes from its telemetry")
    ap = agent.add_argument_group("autopilot link (--mavlink)")
    ap.add_argument("--sysid", type=int, default=None, metavar="N",
                    help="the vehicle's system id (SYSID_THISMAV; default: its place in the team, 1, 2, ...)")
    ap.add_argument("--engage", action="store_true",
                    help="select GUIDED once at start; without it the agent waits for the pilot to select GUIDED")
    ap.add_argument("--time-source", choices=["gps", "host"], default="gps",
                    help="gps: the autopilot's SYSTEM_TIME; host: this computer's clock (NTP/chrony/PTP)")
    ap.add_argument("--tlog", metavar="FILE", help="write every MAVLink message in and out to FILE (.tlog)")
    _add_time_arg(agent)
    _add_mesh_args(agent)
    agent.set_defaults(func=cmd_agent)

    target = sub.add_parser("target", help="a target source: publish target/<id> fixes from a MAVLink tracker, "
                                           "a track file or an image detector's detections")
    target.add_argument("scenario")
    target.add_argument("--target", help="the target's id (default: the scenario's first)")
    src = target.add_mutually_exclusive_group(required=True)
    src.add_argument("--mavlink", metavar="CONNECTION", help="a tracker or ground vehicle over MAVLink")
    src.add_argument("--file", metavar="TRACK", help="a track file (CSV or GeoJSON of time, lat, lon) to replay")
    src.add_argument("--detections", action="store_true",
                     help="relay JSON detections from detection/<id> (schema: protocol/detection.py)")
    target.add_argument("--sysid", type=int, default=10, help="--mavlink: the tracked system's id")
    target.add_argument("--component", type=int, default=1, help="--mavlink: its component id")
    target.add_argument("--message", choices=["GLOBAL_POSITION_INT", "FOLLOW_TARGET"], default="GLOBAL_POSITION_INT")
    target.add_argument("--time-source", choices=["gps", "host"], default="gps")
    target.add_argument("--tlog", metavar="FILE")
    target.add_argument("--follow", choices=["ticks", "utc"], default="ticks",
                        help="--file: replay against the simulator's lockstep ticks, or against UTC")
    target.add_argument("--sigma", type=float, default=5.0, metavar="M", help="the fixes' position uncertainty")
    _add_time_arg(target)
    _add_mesh_args(target)
    target.set_defaults(func=cmd_target)

    router = sub.add_parser("router", help="a Zenoh router hosted in Python, for agents on several hosts")
    router.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    router.add_argument("--connect", action="append", default=[], metavar="ENDPOINT")
    router.add_argument("--zenoh-config", metavar="FILE")
    router.add_argument("--tls", metavar="DIR", help="mutual TLS and per-agent access rules (cloverleaf certs)")
    router.set_defaults(func=cmd_router)

    prepare = sub.add_parser("prepare", help="compile every planner a scenario needs into the cache, "
                                             "before a flight (or a first launch)")
    prepare.add_argument("scenario", nargs="+", help="scenario TOML file(s)")
    prepare.set_defaults(func=cmd_prepare)

    add_view_parser(sub, _add_mesh_args, _add_time_arg)

    certs = sub.add_parser("certs", help="make a test CA and one certificate per process, for --tls")
    certs.add_argument("dir")
    certs.add_argument("--agents", required=True, help="comma-separated vehicle ids, e.g. uav1,uav2")
    certs.add_argument("--hosts", default="localhost,127.0.0.1", help="names/addresses the certificates are valid for")
    certs.set_defaults(func=cmd_certs)
    return parser


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("cloverleaf")
    except PackageNotFoundError:
        return "unknown (not installed)"


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _setup_logging(args.log_level)
    try:
        return int(args.func(args))
    except (ScenarioError, MissingExtra) as exc:
        print(f"cloverleaf: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cloverleaf: interrupted", file=sys.stderr)
        return 130
    except (OSError, TimeoutError) as exc:  # ports in use, unreachable autopilots, missing files
        print(f"cloverleaf: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:  # a setting the process cannot use (e.g. no mission start for a MAVLink link)
        print(f"cloverleaf: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
