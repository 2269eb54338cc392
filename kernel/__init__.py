"""The shared kernel: model functions, the plan and state types, collocation formulas,
configuration and scenario types, settings, file limits, the event log. No other layer's code,
no network; everything above builds on it.

Each name is imported on first use (`__getattr__`), so importing one module of the
package does not import them all (`cloverleaf --help` stays light)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from cloverleaf.kernel.lazy import exports

if TYPE_CHECKING:
    from cloverleaf.kernel.config import PlannerConfig, Weights
    from cloverleaf.kernel.eventlog import EventLog
    from cloverleaf.kernel.models import Camera, Limits, Packed, Surrogate
    from cloverleaf.kernel.plan import Plan, TargetTrack, VehicleState
    from cloverleaf.kernel.scenario import (
        PlannerSettings,
        Scenario,
        TargetSpec,
        VehicleSpec,
        load_scenario,
        parse_scenario,
    )
    from cloverleaf.kernel.stats import SolveStats
    from cloverleaf.kernel.tables import ScenarioError

__all__ = [
    "Camera", "EventLog", "Limits", "Packed", "Plan", "PlannerConfig", "PlannerSettings", "Scenario", "ScenarioError",
    "SolveStats", "Surrogate", "TargetSpec", "TargetTrack", "VehicleSpec", "VehicleState", "Weights", "load_scenario",
    "parse_scenario",
]

_WHERE = {
    "Camera": "cloverleaf.kernel.models",
    "EventLog": "cloverleaf.kernel.eventlog",
    "Limits": "cloverleaf.kernel.models",
    "Packed": "cloverleaf.kernel.models",
    "Plan": "cloverleaf.kernel.plan",
    "PlannerConfig": "cloverleaf.kernel.config",
    "PlannerSettings": "cloverleaf.kernel.scenario",
    "Scenario": "cloverleaf.kernel.scenario",
    "ScenarioError": "cloverleaf.kernel.tables",
    "SolveStats": "cloverleaf.kernel.stats",
    "Surrogate": "cloverleaf.kernel.models",
    "TargetSpec": "cloverleaf.kernel.scenario",
    "TargetTrack": "cloverleaf.kernel.plan",
    "VehicleSpec": "cloverleaf.kernel.scenario",
    "VehicleState": "cloverleaf.kernel.plan",
    "Weights": "cloverleaf.kernel.config",
    "load_scenario": "cloverleaf.kernel.scenario",
    "parse_scenario": "cloverleaf.kernel.scenario",
}

__getattr__ = exports(__name__, _WHERE)
