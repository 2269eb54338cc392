"""The shared kernel: model functions, the plan and state types, collocation formulas,
configuration and scenario types, MAVLink units, the event log. No other layer's code,
no network; everything above builds on it."""

from cloverleaf.kernel.config import PlannerConfig, Weights
from cloverleaf.kernel.eventlog import EventLog
from cloverleaf.kernel.models import Camera, Limits, Packed, Surrogate
from cloverleaf.kernel.plan import Plan, TargetTrack, VehicleState
from cloverleaf.kernel.scenario import PlannerSettings, Scenario, TargetSpec, VehicleSpec, load_scenario, parse_scenario
from cloverleaf.kernel.stats import SolveStats
from cloverleaf.kernel.tables import ScenarioError

__all__ = [
    "Camera", "EventLog", "Limits", "Packed", "Plan", "PlannerConfig", "PlannerSettings", "Scenario", "ScenarioError",
    "SolveStats", "Surrogate", "TargetSpec", "TargetTrack", "VehicleSpec", "VehicleState", "Weights", "load_scenario",
    "parse_scenario",
]
