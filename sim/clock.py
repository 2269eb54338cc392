"""How mission time advances on the simulator's side: the clock policies.

- `Lockstep`: each replan period the driver gathers the cycle's plans (the simulator
  publishes states, fixes and a tick and waits, bounded, for the agents' plans; the
  one-process run solves them in place), then the period is flown. Mission time
  stands still while plans are made: reproducible, as fast as the solves allow.
- `Realtime`: mission time = wall time x `speed`; the driver serves its input until
  each step's wall instant and publishes after every step; a plan takes effect when
  it arrives. Nobody waits.

The configuration's name maps to a policy in `make_clock`, and only there.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

from cloverleaf.sim.mission import Mission

Progress = Callable[[float], None]


class Driver(Protocol):
    """What a clock asks of whoever runs the mission."""

    def stopped(self) -> bool:
        """Stop now (the mission ends early)."""

    def begin_cycle(self, cycle: int) -> None:
        """Lockstep: the cycle's plans, adopted into the mission before it is flown."""

    def serve(self, timeout_s: float) -> None:
        """Realtime: handle input for up to `timeout_s` while the next step is not due."""

    def publish(self) -> None:
        """Realtime: tell the world's state (at the start and after every step)."""


class Lockstep:
    name = "lockstep"
    adopts_on_arrival = False  # the cycle's plans are adopted together, at the cycle's start

    def fly(self, mission: Mission, driver: Driver, progress: Progress | None = None) -> None:
        n_steps, per_cycle = mission.n_steps, mission.steps_per_cycle
        step, cycle = 0, 0
        while step < n_steps and not driver.stopped():
            driver.begin_cycle(cycle)
            for _ in range(min(per_cycle, n_steps - step)):
                mission.step(lockstep=True)
                step += 1
            cycle += 1
            if progress:
                progress(mission.world.t_s)


class Realtime:
    name = "realtime"
    adopts_on_arrival = True  # the newest plan of each agent flies as soon as it arrives

    def __init__(self, speed: float = 1.0) -> None:
        self.speed = speed

    def fly(self, mission: Mission, driver: Driver, progress: Progress | None = None) -> None:
        world = mission.world
        wall0 = time.monotonic()
        driver.publish()
        last_progress = 0.0
        for _ in range(mission.n_steps):
            if driver.stopped():
                break
            # wait for this step's wall instant while serving the input
            while True:
                remaining = wall0 + world.t_s / self.speed - time.monotonic()
                if remaining <= 0:
                    break
                driver.serve(min(remaining, 0.01))
            driver.serve(0.0)
            mission.step(lockstep=False)
            driver.publish()
            if progress and world.t_s - last_progress >= 1.0:
                progress(world.t_s)
                last_progress = world.t_s


Clock = Lockstep | Realtime


def make_clock(name: str, speed: float = 1.0) -> Clock:
    """The policy a configuration's `clock` names."""
    if name == "lockstep":
        return Lockstep()
    if name == "realtime":
        return Realtime(speed)
    raise ValueError(f"unknown clock {name!r}; known: lockstep, realtime")
