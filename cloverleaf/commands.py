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

from cloverleaf.flags import overrides, settings_from_args
from cloverleaf.kernel.tables import NAME_RE, NAME_RULE, ScenarioError
from cloverleaf.process_entry import connect_timeout, default_endpoint, scenario_of
from cloverleaf.process_settings import AgentSettings, SimSettings, TargetSettings
from cloverleaf.text import format_summary, membership_summary

log = logging.getLogger("cloverleaf")


def cmd_run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from cloverleaf.closed_loop import run_closed_loop
    from cloverleaf.sim.reporting.summary import summarize

    check_outputs(args)
    scenario = scenario_of(args.scenario, args.scheme)
    check_size(scenario, "lockstep", 1.0, args.insist)
    log.info("running %s: %d vehicle(s), %g s, scheme %s", scenario.name, len(scenario.vehicles),
             scenario.duration_s, scenario.planner.scheme)
    with tqdm(total=scenario.duration_s, unit="sim s", disable=args.quiet, file=sys.stderr,
              bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]") as bar:
        record = run_closed_loop(scenario, progress=lambda t: bar.update(min(t, bar.total) - bar.n),
                                 target_fixes=args.target_fixes)
    _write_outputs(args, record, summarize(record, window=args.window))
    return 0


def check_outputs(args: argparse.Namespace) -> None:
    """Before a run: the figures it is asked for need the [report] extra (say so now, not after it)."""
    if getattr(args, "report", None):
        import cloverleaf.sim.reporting.report
    elif getattr(args, "plot", None):
        import cloverleaf.sim.reporting.plot  # noqa: F401


def check_size(scenario: Any, clock: str, speed: float, insist: bool) -> None:
    """Before a run: a mission this machine cannot fly in a time anyone waits for (or, in
    realtime, at all) is refused unless insisted on; a long one is announced."""
    from cloverleaf.kernel.mission_size import size_problem

    text, refuse = size_problem(scenario, clock, speed)
    if refuse and not insist:
        raise ScenarioError(f"{text}: refused (--insist flies it anyway)")
    if text:
        log.warning("%s", text)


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


def cmd_certs(args: argparse.Namespace) -> int:
    from cloverleaf.certs import make_mission_certs

    agents = [a for a in args.agents.split(",") if a]
    for a in agents:  # each names a certificate file in DIR
        if not NAME_RE.match(a):
            raise ScenarioError(f"--agents: {a!r} must be {NAME_RULE}")
    out = make_mission_certs(args.dir, ["sim", "router", *agents], tuple(args.hosts.split(",")))
    print(f"wrote a test CA and certificates for sim, router, {', '.join(agents)} to {out}")
    return 0


def cmd_sim(args: argparse.Namespace) -> int:
    from cloverleaf.process_entry import run_sim

    return run_sim(settings_from_args(SimSettings, args))


def cmd_agent(args: argparse.Namespace) -> int:
    from cloverleaf.process_entry import run_agent

    return run_agent(settings_from_args(AgentSettings, args))


def cmd_target(args: argparse.Namespace) -> int:
    from cloverleaf.process_entry import run_target

    return run_target(settings_from_args(TargetSettings, args))


def cmd_router(args: argparse.Namespace) -> int:
    from cloverleaf.processes import MeshOptions, serve_router

    listen = tuple(args.listen) or (() if args.zenoh_config else (default_endpoint(args.tls),))
    mesh = MeshOptions(mission="router", mode="router", connect=tuple(args.connect), listen=listen,
                       zenoh_config=args.zenoh_config, tls_dir=args.tls, tls_name="router",
                       connect_timeout_s=connect_timeout(args.connect_timeout, 0.0))
    return serve_router(mesh)


def cmd_launch(args: argparse.Namespace) -> int:
    from cloverleaf.agents.faults import PlanFaultSettings
    from cloverleaf.launch import LaunchConfig, LaunchError, launch
    from cloverleaf.mission_plan import Fault
    from cloverleaf.process_settings import ViewSettings
    from cloverleaf.sim.reporting.summary import summarize

    check_outputs(args)
    check_size(scenario_of(args.scenario, args.scheme, announce=False), args.clock, args.speed, args.insist)
    faults = tuple(Fault.parse(kind, text) for kind in ("kill", "freeze", "join") for text in getattr(args, kind))
    cfg = LaunchConfig(scenario=args.scenario, scheme=args.scheme, clock=args.clock, speed=args.speed,
                       log_level=args.child_log_level, quiet=args.quiet, timeout_s=args.timeout, link=args.link,
                       faults=faults, plan_faults=overrides(PlanFaultSettings, args, prefix="faults__"),
                       log_dir=args.log_dir, keep_workdir=args.keep_workdir, tls_dir=args.tls, field=args.field,
                       target_file=args.target_file, reboots=tuple(args.reboot), signing=args.signing,
                       target_fixes=args.target_fixes,
                       view=overrides(ViewSettings, args, prefix="view__"))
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
    cut = record.extra.interruption(record.scenario.duration_s)
    if cut:
        print(f"cloverleaf launch: the mission was interrupted at {cut['at_s']:g} s of {cut['of_s']:g} s "
              f"({cut['why']})", file=sys.stderr)
    return 1 if failures or cut else 0


def cmd_prepare(args: argparse.Namespace) -> int:
    """Build (and so compile and cache) the planner of every vehicle of every scenario given:
    each distinct problem structure compiles once, and later processes load it at once."""
    import time

    from cloverleaf.agents.planner import Planner

    for path in args.scenario:
        scenario = scenario_of(path, None)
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
