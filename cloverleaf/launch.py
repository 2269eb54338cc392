"""`cloverleaf launch`: the simulator and one agent process per vehicle, on this machine.

The mission is planned once, as data (`cloverleaf.mission_plan`: who runs with which
settings, which faults when), then carried out by one supervisor
(`cloverleaf.supervisor`). The simulator runs as the Zenoh router on a free loopback
port; every agent connects to it. Afterwards the launcher summarises the simulator's run
record exactly as `cloverleaf run` does.
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path
from typing import Any

from cloverleaf.kernel.tables import NAME_RE, NAME_RULE, ScenarioError
from cloverleaf.mission_plan import Fault, LaunchConfig, MissionPlan, free_port, mission_name, plan_mission
from cloverleaf.process_entry import scenario_of
from cloverleaf.supervisor import LaunchError, Supervisor

__all__ = ["Fault", "LaunchConfig", "LaunchError", "free_port", "launch"]

log = logging.getLogger(__name__)


def launch(cfg: LaunchConfig, record_path: str | None = None) -> tuple[Any, dict[str, Any]]:
    """Run the mission; returns (RunRecord, failures) where failures names any child that
    exited badly. Raises LaunchError if no record could be produced."""
    from cloverleaf.coordinator import make_scheme

    scenario = scenario_of(cfg.scenario, cfg.scheme)  # a bad file stops us before any process starts
    scheme = scenario.planner.scheme
    if not make_scheme(scheme).distributed:
        raise LaunchError(f"the {scheme} scheme needs every aircraft in one process: "
                          f"use `cloverleaf run --scheme {scheme}`")
    ids = [v.id for v in scenario.vehicles]
    for f in cfg.faults:
        if f.agent not in ids:
            raise ScenarioError(f"--{f.kind} {f.agent}@{f.t_s:g}: no vehicle {f.agent!r} in {scenario.name} ({ids})")
    if cfg.tls_dir and not (Path(cfg.tls_dir) / "names.json").exists():
        from cloverleaf.certs import make_mission_certs

        sources = [f"source-{t.id}" for t in scenario.targets] if cfg.field or cfg.target_file else []
        viewers = ["viewer"] if cfg.view.view or cfg.view.record_mcap else []  # subscribe-only
        make_mission_certs(cfg.tls_dir, ["sim", "router", *ids, *sources, *viewers])
    mission = mission_name(scenario.name)
    if not NAME_RE.match(mission):
        raise ScenarioError(f"{cfg.scenario}: name {scenario.name!r} cannot name a mission: must be {NAME_RULE}")
    plan = plan_mission(cfg, scenario, mission, record_path)
    try:
        return _carry_out(plan, scenario, cfg.keep_workdir)
    finally:
        if cfg.keep_workdir:
            log.warning("work directory kept: %s", plan.workdir)
        else:
            shutil.rmtree(plan.workdir, ignore_errors=True)


def _carry_out(plan: MissionPlan, scenario: Any, keep: bool) -> tuple[Any, dict[str, Any]]:
    from cloverleaf.sim.reporting.record import load_record

    supervisor = Supervisor(plan)
    failures = supervisor.run()
    if supervisor.interrupted.is_set() and not plan.record_file.exists():
        raise LaunchError("interrupted before the simulator wrote its record")
    if not plan.record_file.exists():
        if "mission" in failures:
            raise LaunchError(f"the mission {failures['mission']}")
        raise LaunchError(f"no run record: {failures or 'simulator wrote nothing'}")
    record = load_record(plan.record_file, scenario)
    record.extra.faults = supervisor.applied
    record.extra.logs = str(plan.logs) if plan.logs != plan.workdir or keep else None
    return record, failures
