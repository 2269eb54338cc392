"""The simulator: truth, fleets (plans flown directly or through simulated autopilots
over MAVLink), the mission and its clocks, the simulator process's node, run records
and the figures of a run.

Each name is imported on first use (`__getattr__`), so importing one module of the
package does not import them all (`cloverleaf --help` stays light)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from cloverleaf.kernel.lazy import exports

if TYPE_CHECKING:
    from cloverleaf.sim.clock import Lockstep, Realtime, make_clock
    from cloverleaf.sim.fleet import DirectFleet, Fleet, FleetOptions
    from cloverleaf.sim.fleets import FLEETS, make_fleet
    from cloverleaf.sim.mission import Mission
    from cloverleaf.sim.node import SimConfig, SimNode
    from cloverleaf.sim.reporting.extra import RunExtra
    from cloverleaf.sim.reporting.plot import plot_run
    from cloverleaf.sim.reporting.record import Recorder, RunRecord, load_record, save_record
    from cloverleaf.sim.reporting.report import write_report
    from cloverleaf.sim.reporting.summary import summarize
    from cloverleaf.sim.truth.world import World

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

_WHERE = {
    "DirectFleet": "cloverleaf.sim.fleet",
    "FLEETS": "cloverleaf.sim.fleets",
    "Fleet": "cloverleaf.sim.fleet",
    "FleetOptions": "cloverleaf.sim.fleet",
    "Lockstep": "cloverleaf.sim.clock",
    "Mission": "cloverleaf.sim.mission",
    "Realtime": "cloverleaf.sim.clock",
    "RunExtra": "cloverleaf.sim.reporting.extra",
    "make_clock": "cloverleaf.sim.clock",
    "Recorder": "cloverleaf.sim.reporting.record",
    "RunRecord": "cloverleaf.sim.reporting.record",
    "SimConfig": "cloverleaf.sim.node",
    "SimNode": "cloverleaf.sim.node",
    "World": "cloverleaf.sim.truth.world",
    "load_record": "cloverleaf.sim.reporting.record",
    "make_fleet": "cloverleaf.sim.fleets",
    "plot_run": "cloverleaf.sim.reporting.plot",
    "save_record": "cloverleaf.sim.reporting.record",
    "summarize": "cloverleaf.sim.reporting.summary",
    "write_report": "cloverleaf.sim.reporting.report",
}

__getattr__ = exports(__name__, _WHERE)
