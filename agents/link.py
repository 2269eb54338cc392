"""The vehicle link: the one seam between an agent and the aircraft it plans for.

A strict point of cut-off, like a transport: the agent never asks what kind of vehicle
is on the other side. A link gives the agent the vehicle's newest state (with its mission
time stamp and the wind the planner should assume) and its health (whether the vehicle
flies what this agent asks, and what is wrong if anything); the agent asks it to fly a
plan, to loiter safely when planning has failed, and to release the vehicle at the end.

Implementations, one per module, registered by name in `agents.links`:
`mesh` (`agents.mesh_link`: the simulator's states arrive on the mesh and the simulator
flies the plans the agent publishes) and `mavlink` (`agents.mavlink_bridge`: an
autopilot over a MAVLink connection). A new link is one new module plus one entry in
`agents.links.LINKS`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

from cloverleaf.agents.envelope import AutopilotLimits
from cloverleaf.kernel.config import Fence
from cloverleaf.kernel.models import Limits
from cloverleaf.kernel.plan import Plan, VehicleState
from cloverleaf.kernel.scenario import Scenario
from cloverleaf.protocol.door import Bounds
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.transport import Transport


@dataclass(frozen=True)
class LinkHealth:
    engaged: bool  # the vehicle flies what this agent commands (e.g. the autopilot is in GUIDED)
    note: str = ""  # what is wrong, for the status message and the log; "" when nothing is
    dropped: int = 0  # malformed or misaddressed input the link counted and dropped
    # the pilot or ground station has taken the vehicle (another flight mode), or the autopilot
    # has stopped acknowledging commands: either way it does not fly this agent's plans
    released: bool = False
    limits: AutopilotLimits | None = None  # what the autopilot's own parameters allow (None: no autopilot)
    commands: tuple[tuple[str, int], ...] = ()  # sent / acked / refused / unanswered (an autopilot link)


@dataclass(frozen=True, kw_only=True)
class LinkContext:
    """Everything a link may need to open: who it is for, the mission's mesh, the vehicle's
    entry in the scenario, and the link's own address (e.g. a MAVLink connection string)."""

    vehicle_id: str
    keys: Keys
    transport: Transport
    alt_m: float
    limits: Limits
    home_lat_deg: float
    home_lon_deg: float
    address: str | None = None
    fence: Fence = field(default_factory=Fence)
    mission_start_unix_s: float | None = None  # the team's time base (UTC); links with their own clocks need it
    # an autopilot link: the vehicle's system id, whether to select GUIDED at start, where
    # the time comes from ("gps" or "host"), and a telemetry log to write
    sysid: int = 1
    engage: bool = False
    time_source: str = "gps"
    tlog: str | None = None
    signing_key: str | None = None  # MAVLink 2 signing with the key in this file (protocol.mavlink.signing)
    bounds: Bounds | None = None  # what a state of this mission can plausibly say (protocol.door)

    @staticmethod
    def for_vehicle(scenario: Scenario, vehicle_id: str, keys: Keys, transport: Transport,
                    address: str | None = None, **link: Any) -> LinkContext:
        """The context of `vehicle_id`; `link` sets the autopilot fields (sysid, engage, ...)."""
        v = scenario.vehicle(vehicle_id)
        return LinkContext(vehicle_id=vehicle_id, keys=keys, transport=transport, alt_m=v.alt_m, limits=v.limits,
                           home_lat_deg=scenario.home_lat_deg, home_lon_deg=scenario.home_lon_deg, address=address,
                           fence=scenario.fence, bounds=Bounds.for_scenario(scenario), **link)


class VehicleLink(Protocol):
    def state(self) -> VehicleState | None:
        """The newest state the vehicle reported (None before the first)."""

    def health(self) -> LinkHealth: ...

    def fly(self, plan: Plan, hold_ne_m: tuple[float, float] | None) -> None:
        """Fly `plan` from now; `hold_ne_m` is where to stay if the plan stops reaching the
        vehicle (the autopilot's loiter point), e.g. over the target."""

    def loiter(self, plan: Plan, hold_ne_m: tuple[float, float] | None) -> None:
        """Planning has failed: circle safely, over `hold_ne_m` where the vehicle can do
        that itself, else by flying `plan` (a steady turn from the current state)."""

    def release(self) -> None:
        """Stop commanding the vehicle: the mission is over or the agent is leaving."""

    def close(self) -> None: ...
