"""How much work a mission is, before it starts: a mission nobody can wait for (a day at a
1 ms step, a thousand aircraft) is said so up front, and refused unless the user insists.

The costs are this machine class's (2 cores), measured by `benchmarks/scale.py`
(benchmarks/results/scale.json: `run_wall_per_sim_s` of one and two aircraft at the
paper's 0.1 s step and 2 s replan); the estimate is the order of magnitude, not a promise.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from cloverleaf.kernel.scenario import Scenario

STEP_CPU_S = 6e-4  # the simulator moving and recording one vehicle through one step
SOLVE_CPU_S = 0.010  # one replan of one agent (median with a cold start now and then)
PEER_COST = 0.15  # each peer's plan in the objective makes a solve this much dearer
WARN_WALL_S = 600.0  # say how long it will take beyond this
REFUSE_WALL_S = 6 * 3600.0  # refuse beyond this unless insisted on


@dataclass(frozen=True)
class MissionSize:
    vehicle_steps: float  # vehicles x duration / step
    sim_cpu_s: float
    plan_cpu_s: float
    cores: int

    @property
    def lockstep_wall_s(self) -> float:
        """Lockstep: the simulator and the solves take turns (a sequential scheme in turn too)."""
        return self.sim_cpu_s + self.plan_cpu_s

    def realtime_load(self, duration_s: float, speed: float) -> float:
        """The fraction of the machine a realtime run at `speed` needs (over 1: it cannot keep up)."""
        wall = duration_s / speed
        return max(self.sim_cpu_s / wall, (self.sim_cpu_s + self.plan_cpu_s) / (wall * self.cores))


def mission_size(scenario: Scenario, cores: int | None = None) -> MissionSize:
    n = len(scenario.vehicles)
    steps = scenario.duration_s / scenario.step_s
    replans = scenario.duration_s / scenario.planner.replan_s
    plan = n * replans * SOLVE_CPU_S * (1 + PEER_COST * (n - 1)) * scenario.planner.samples_per_segment / 2
    return MissionSize(n * steps, n * steps * STEP_CPU_S, plan, cores or os.cpu_count() or 1)


def size_problem(scenario: Scenario, clock: str = "lockstep", speed: float = 1.0) -> tuple[str, bool]:
    """('', False) when the mission is an ordinary one; else what to say and whether to refuse."""
    size = mission_size(scenario)
    what = (f"{scenario.name}: {len(scenario.vehicles)} vehicle(s) x {scenario.duration_s:g} s / "
            f"{scenario.step_s:g} s step = {size.vehicle_steps:.3g} vehicle-steps")
    if clock == "realtime":
        load = size.realtime_load(scenario.duration_s, speed)
        if load > 1.0:
            return (f"{what}: a realtime run at x{speed:g} needs about {load:.1f} times what this "
                    f"{size.cores}-core machine has; it cannot keep up"), True
        return "", False
    wall = size.lockstep_wall_s
    if wall > REFUSE_WALL_S:
        return f"{what}: about {_duration(wall)} of wall time on this machine", True
    if wall > WARN_WALL_S:
        return f"{what}: about {_duration(wall)} of wall time on this machine", False
    return "", False


def _duration(s: float) -> str:
    return f"{s / 3600:.1f} h" if s >= 3600 else f"{s / 60:.0f} min"
