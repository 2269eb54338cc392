"""The simulator: truth, fleets (plans flown directly or through simulated autopilots
over MAVLink), the simulator process's node, run records and the figures of a run."""

from sim.fleet import DirectFleet, Fleet, FleetOptions
from sim.fleets import FLEETS, make_fleet
from sim.node import SimConfig, SimNode
from sim.plot import plot_run
from sim.record import Recorder, RunRecord, load_record, save_record
from sim.report import write_report
from sim.summary import summarize
from sim.world import World

__all__ = [
    "FLEETS",
    "DirectFleet",
    "Fleet",
    "FleetOptions",
    "Recorder",
    "RunRecord",
    "SimConfig",
    "SimNode",
    "World",
    "load_record",
    "make_fleet",
    "plot_run",
    "save_record",
    "summarize",
    "write_report",
]
