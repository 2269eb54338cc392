"""How the simulator's vehicles are commanded: the simulator side of the vehicle link.

A fleet turns what the agents send into each vehicle's control for the next step:
`direct` flies each agent's published plan exactly (`DirectFleet`, here); `mavlink`
(`sim.ardupilot.fleet`) puts a simulated ArduPlane with its own UDP endpoint in front of
every vehicle and flies whatever the MAVLink commands say. The simulator asks every
fleet the same questions; a new fleet is one module plus one entry in `sim.fleets.FLEETS`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from cloverleaf.kernel.plan import Plan
from cloverleaf.kernel.scenario import Scenario
from cloverleaf.sim.truth.inner_loop import Setpoints
from cloverleaf.sim.truth.world import ControlFn, World, plan_setpoints


@dataclass(frozen=True, kw_only=True)
class FleetOptions:
    host: str = "127.0.0.1"  # where vehicle endpoints bind
    ports: tuple[int, ...] = ()  # one per vehicle; empty: any free port
    roll_tau_s: float = 0.5  # the simulated autopilot's roll time constant
    wait_s: float = 1.0  # lockstep: longest wall wait for a vehicle's command each step
    stamping: str = "lockstep"  # how the simulated autopilots stamp telemetry (sim.ardupilot.telemetry)
    boot_s: tuple[float, ...] = ()  # each autopilot's uptime at mission start (empty: all 0)
    start_unix_s: float = 0.0  # GPS time (UTC) at mission start, for SYSTEM_TIME
    reboots: tuple[tuple[str, float, float], ...] = ()  # (vehicle, mission s, GPS time gone s): autopilot reboots


class Fleet(Protocol):
    def announce(self) -> list[str]:
        """Lines for the launcher: how to reach each vehicle (empty: nothing to reach)."""

    def fly(self, plans: Mapping[str, Plan]) -> None:
        """The plans each agent currently flies (the simulator's adopted plans)."""

    def controls(self, world: World) -> dict[str, ControlFn]:
        """Each kinematic vehicle's control for the next simulator step."""

    def setpoints(self, world: World) -> dict[str, Setpoints]:
        """What each flight-model vehicle's inner loop holds over the next step."""

    def start(self, world: World) -> None:
        """The mission starts: first telemetry, now that everyone listens."""

    def after_step(self, world: World, lockstep: bool) -> None:
        """A step was taken: report it; in lockstep wait (bounded) for the answers."""

    def service(self) -> None:
        """Handle input while the mission clock stands (waiting for plans or agents)."""

    def counters(self) -> dict[str, dict[str, int]]:
        """Per-vehicle counters for the run record (empty: none)."""

    def events(self) -> dict[str, Any]:
        """Per-vehicle event lists for the run record: mode changes, commands received,
        who sent heartbeats (empty: none)."""

    def close(self) -> None: ...


def _level(t: float) -> np.ndarray:
    return np.zeros(2)  # straight and level until a plan arrives


class DirectFleet:
    """The simulator flies each agent's plan exactly, within the vehicle's limits."""

    def __init__(self, scenario: Scenario, options: FleetOptions) -> None:
        self.team = [v.id for v in scenario.vehicles]
        self.plans: dict[str, Plan] = {}

    def announce(self) -> list[str]:
        return []

    def fly(self, plans: Mapping[str, Plan]) -> None:
        self.plans = dict(plans)

    def controls(self, world: World) -> dict[str, ControlFn]:
        return {vid: (self.plans[vid].control_at if vid in self.plans else _level) for vid in self.team}

    def setpoints(self, world: World) -> dict[str, Setpoints]:
        return {vid: plan_setpoints(self.plans[vid], world.t_s, world.vehicles[vid].spec.alt_m)
                for vid in world.flight_models() if vid in self.plans}

    def start(self, world: World) -> None:
        pass

    def after_step(self, world: World, lockstep: bool) -> None:
        pass

    def service(self) -> None:
        pass

    def counters(self) -> dict[str, dict[str, int]]:
        return {}

    def events(self) -> dict[str, Any]:
        return {}

    def close(self) -> None:
        pass
