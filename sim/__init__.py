"""The simulator: truth, fleets (plans flown directly or through simulated autopilots
over MAVLink), the mission and its clocks, the simulator process's node, run records
and the figures of a run."""

from typing import TYPE_CHECKING, Any

from cloverleaf.sim.clock import Lockstep, Realtime, make_clock
from cloverleaf.sim.fleet import DirectFleet, Fleet, FleetOptions
from cloverleaf.sim.fleets import FLEETS, make_fleet
from cloverleaf.sim.mission import Mission
from cloverleaf.sim.node import SimConfig, SimNode
from cloverleaf.sim.reporting.extra import RunExtra
from cloverleaf.sim.reporting.record import Recorder, RunRecord, load_record, save_record
from cloverleaf.sim.reporting.summary import summarize
from cloverleaf.sim.truth.world import World

if TYPE_CHECKING:  # the figures need the [report] extra: imported on first use
    from cloverleaf.sim.reporting.plot import plot_run
    from cloverleaf.sim.reporting.report import write_report


def __getattr__(name: str) -> Any:
    if name == "plot_run":
        from cloverleaf.sim.reporting.plot import plot_run

        return plot_run
    if name == "write_report":
        from cloverleaf.sim.reporting.report import write_report

        return write_report
    raise AttributeError(f"module 'cloverleaf.sim' has no attribute {name!r}")


__all__ = [
    "FLEETS",
    "DirectFleet",
    "Fleet",
    "FleetOptions",
    "Lockstep",
    "Mission",
    "Realtime",
    "Recorder",
    "RunExtra",
    "RunRecord",
    "SimConfig",
    "SimNode",
    "World",
    "load_record",
    "make_clock",
    "make_fleet",
    "plot_run",
    "save_record",
    "summarize",
    "write_report",
]
