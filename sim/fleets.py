"""Every simulator fleet, by name (the `--link` of `cloverleaf launch`; see `sim.fleet`)."""

from __future__ import annotations

from collections.abc import Callable

from cloverleaf.kernel.scenario import Scenario
from cloverleaf.sim.ardupilot.fleet import MavlinkFleet
from cloverleaf.sim.fleet import DirectFleet, Fleet, FleetOptions

FLEETS: dict[str, Callable[[Scenario, FleetOptions], Fleet]] = {"direct": DirectFleet, "mavlink": MavlinkFleet}


def make_fleet(name: str, scenario: Scenario, options: FleetOptions) -> Fleet:
    if name not in FLEETS:
        raise ValueError(f"unknown vehicle link {name!r} for the simulator; known: {', '.join(FLEETS)}")
    return FLEETS[name](scenario, options)
