"""The `cloverleaf` command line.

argparse lives here (and in `cloverleaf.flags`, which generates the process commands'
flags from their settings dataclasses); each sub-command calls one function of the
package with a typed configuration, so the same behaviour is reachable from Python and
from tests. Building the parser imports no models and no network: the commands module
is imported only once a command runs.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from typing import Any

from cloverleaf.agents.faults import PlanFaultSettings
from cloverleaf.flags import LazyChoices, add_settings
from cloverleaf.kernel.clock import CLOCKS
from cloverleaf.kernel.extras import MissingExtra
from cloverleaf.kernel.tables import ScenarioError
from cloverleaf.process_settings import (
    GROUPS,
    REBOOT_HELP,
    AgentSettings,
    SimSettings,
    TargetSettings,
    ViewSettings,
    reboot_at,
    window,
)
from cloverleaf.protocol.mesh_wait import EXIT_UNREACHABLE, MeshUnreachable
from cloverleaf.view_command import add_view_parser

log = logging.getLogger("cloverleaf")

PROCESS_COMMANDS = """process commands (started by `launch`; run by hand to deploy on several machines):
  sim                 the simulator: truth, states, target fixes; flies the agents' plans
  agent               one aircraft's planner; needs only the scenario file and the mesh
  target              a target source: target/<id> fixes from a MAVLink tracker, a track file or detections
  router              a Zenoh router hosted in Python, for agents on several hosts
`cloverleaf COMMAND --help` describes each."""


def _setup_logging(level: str) -> None:
    logging.basicConfig(
        level=getattr(logging, level.upper()),
        format="%(asctime)s %(levelname)-7s %(name)s: %(message)s",
        datefmt="%H:%M:%S",
        stream=sys.stderr,
    )


def _schemes(distributed_only: bool) -> LazyChoices:
    def find() -> tuple[str, ...]:
        from cloverleaf.coordinator import scheme_names

        return scheme_names(distributed_only=distributed_only)

    return LazyChoices(find)


class _Parser(argparse.ArgumentParser):
    """No abbreviated flags: a retired name (say `--record`) must not pass as a longer one."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **{**kwargs, "allow_abbrev": False})


def _add_config_arg(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--config", metavar="FILE",
                   help=f"the {what}'s settings as JSON (as `cloverleaf launch` writes them); flags override it")


INSIST_HELP = ("fly a mission estimated to need over 6 h on this machine (or, in realtime, more than it has) "
               "instead of refusing it")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cloverleaf", allow_abbrev=False,
        description="Distributed DCNLP path planning for camera-carrying fixed-wing UAVs.",
        epilog=PROCESS_COMMANDS, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, title="commands", metavar="COMMAND",
                                parser_class=_Parser)

    run = sub.add_parser("run", help="fly a scenario with every agent and the simulator in one process (lockstep)")
    run.add_argument("scenario", help="scenario TOML file (see scenarios/)")
    run.add_argument("--scheme", choices=_schemes(False), metavar="SCHEME",
                     help="override the scenario's coordination scheme (%(choices)s)")
    run.add_argument("--json", metavar="FILE", help="write the summary figures as JSON")
    run.add_argument("--plot", metavar="FILE.png", help="draw paths, footprints and the view timeline")
    run.add_argument("--window", type=window, metavar="A:B", help="also report coverage over mission time A..B s")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--report", metavar="DIR", help="write the run record, figures and a Markdown summary to DIR")
    run.add_argument("--insist", action="store_true", help=INSIST_HELP)
    run.add_argument("--target-fixes", choices=("truth", "camera"), default="truth",
                     help="truth: the agents plan on the true target; camera: only on what each aircraft's "
                          "simulated detector finds ([detection] in the scenario)")
    run.set_defaults(func="cmd_run")

    launch = sub.add_parser("launch", help="start the simulator and one agent process per vehicle on this machine")
    launch.add_argument("scenario")
    launch.add_argument("--clock", choices=CLOCKS, default="lockstep",
                        help="lockstep: the simulator waits for each cycle's plans (reproducible); "
                             "realtime: wall clock x --speed, plans take effect when they arrive")
    launch.add_argument("--scheme", choices=_schemes(True), metavar="SCHEME",
                        help="override the scenario's coordination scheme, a distributed one (%(choices)s); "
                             "`run` flies every scheme")
    launch.add_argument("--speed", type=float, default=1.0, help="realtime clock: simulated seconds per wall second")
    launch.add_argument("--json", metavar="FILE")
    launch.add_argument("--plot", metavar="FILE.png")
    launch.add_argument("--window", type=window, metavar="A:B")
    launch.add_argument("--timeout", type=float, metavar="S", help="wall-time limit for the whole mission")
    launch.add_argument("--child-log-level", default="warning", choices=["debug", "info", "warning", "error"])
    launch.add_argument("--link", choices=["direct", "mavlink"], default="direct",
                        help="direct: the simulator flies the plans; mavlink: every agent flies its plan through "
                             "its MAVLink bridge and its vehicle's simulated autopilot")
    launch.add_argument("--field", action="store_true",
                        help="field rehearsal (implies --link mavlink): autopilots stamp telemetry as ArduPlane does, "
                             "booted 40 s apart; the target rides a MAVLink rover read by a `cloverleaf target` "
                             "process; mission time from UTC")
    launch.add_argument("--signing", action="store_true",
                        help="with --link mavlink or --field: MAVLink 2 signing; a fresh key (WORKDIR/signing.key, "
                             "mode 0600) for every simulated autopilot, bridge and target source")
    launch.add_argument("--target-file", metavar="TRACK",
                        help="target fixes from a track file (CSV or GeoJSON), replayed by a `cloverleaf target "
                             "--file` process; the simulator publishes none")
    launch.add_argument("--target-fixes", choices=("mesh", "camera"), default="mesh",
                        help="mesh: the simulator publishes fixes of the true target; camera: only each aircraft's "
                             "simulated detector finds it ([detection] in the scenario), and the agents search")
    launch.add_argument("--quiet", action="store_true")
    launch.add_argument("--report", metavar="DIR", help="write the run record, figures and a Markdown summary to DIR")
    launch.add_argument("--insist", action="store_true", help=INSIST_HELP)
    faults = launch.add_argument_group(GROUPS["faults"])
    faults.add_argument("--kill", action="append", default=[], metavar="AGENT@S",
                        help="SIGKILL the agent at mission time S (repeatable)")
    faults.add_argument("--freeze", action="append", default=[], metavar="AGENT@S",
                        help="SIGSTOP the agent at mission time S: alive to the OS, silent on the mesh")
    faults.add_argument("--join", action="append", default=[], metavar="AGENT@S",
                        help="start the agent only at mission time S (a late joiner)")
    faults.add_argument("--reboot", action="append", default=[], type=reboot_at, metavar="UAV@S:G",
                        help=REBOOT_HELP)
    add_settings(faults, PlanFaultSettings, "faults__")
    launch.add_argument("--log-dir", metavar="DIR", help="keep each process's JSONL run log here (otherwise they "
                                                         "go with the work directory)")
    launch.add_argument("--keep-workdir", action="store_true",
                        help="keep the work directory (/tmp/cloverleaf-launch-*: settings files, record, logs) "
                             "after the launch; by default it is removed when the launch ends")
    launch.add_argument("--tls", metavar="DIR", help="run the mission over mutual TLS with access control; "
                                                     "certificates are made in DIR if it has none")
    add_settings(launch, ViewSettings, "view__", title=GROUPS["view"])
    launch.set_defaults(func="cmd_launch")

    report = sub.add_parser("report", help="paper-style figures and a one-page summary of a saved run")
    report.add_argument("run", help="a run record (record.json) or the directory --report wrote")
    report.add_argument("--out", metavar="DIR", help="where to write (default: beside the record)")
    report.add_argument("--window", type=window, metavar="A:B")
    report.set_defaults(func="cmd_report")

    add_view_parser(sub)

    prepare = sub.add_parser("prepare", help="compile every planner a scenario needs into the cache, "
                                             "before a flight (or a first launch)")
    prepare.add_argument("scenario", nargs="+", help="scenario TOML file(s)")
    prepare.set_defaults(func="cmd_prepare")

    certs = sub.add_parser("certs", help="make a test CA and one certificate per process, for --tls")
    certs.add_argument("dir")
    certs.add_argument("--agents", required=True, help="comma-separated vehicle ids, e.g. uav1,uav2")
    certs.add_argument("--hosts", default="localhost,127.0.0.1", help="names/addresses the certificates are valid for")
    certs.set_defaults(func="cmd_certs")

    # the process commands: not in the list above (no help=), described in the epilog
    simp = sub.add_parser("sim", description="The simulator process: truth, states, target fixes; flies the agents' "
                                             "plans.")
    _add_config_arg(simp, "simulator")
    add_settings(simp, SimSettings, groups=GROUPS)
    simp.set_defaults(func="cmd_sim")

    agent = sub.add_parser("agent", description="One aircraft's planner; needs only the scenario file and the mesh.")
    _add_config_arg(agent, "agent")
    add_settings(agent, AgentSettings, groups={**GROUPS, "faults": "fault injection (testing)"})
    agent.set_defaults(func="cmd_agent")

    target = sub.add_parser("target", description="A target source: publish target/<id> fixes from a MAVLink "
                                                  "tracker, a track file or an image detector's detections.")
    _add_config_arg(target, "target source")
    add_settings(target, TargetSettings, groups=GROUPS)
    target.set_defaults(func="cmd_target")

    router = sub.add_parser("router", description="A Zenoh router hosted in Python, for agents on several hosts.")
    router.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    router.add_argument("--connect", action="append", default=[], metavar="ENDPOINT")
    router.add_argument("--zenoh-config", metavar="FILE")
    router.add_argument("--tls", metavar="DIR", help="mutual TLS and per-agent access rules (cloverleaf certs)")
    router.add_argument("--connect-timeout", type=float, metavar="S",
                        help="longest wait for its listen addresses at start (default 0: one attempt; inf: forever)")
    router.set_defaults(func="cmd_router")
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
        func = args.func
        if isinstance(func, str):  # the commands module imports what each command needs, when it runs
            import importlib

            func = getattr(importlib.import_module("cloverleaf.commands"), func)
        return int(func(args))
    except (ScenarioError, MissingExtra) as exc:
        print(f"cloverleaf: {exc}", file=sys.stderr)
        return 2
    except MeshUnreachable as exc:  # waited --connect-timeout for the network (protocol/mesh_wait.py)
        print(f"cloverleaf: {exc}", file=sys.stderr)
        return EXIT_UNREACHABLE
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
