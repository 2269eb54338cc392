"""The mission: the world, the fleet that flies it, where the fixes go and the recorder.

This is the one place the world is stepped: the fleet's controls and setpoints, one
world step, the fleet's report of it, the truth to the target fixes, a sample for the
record. Who steps it, and when, is the clock's business (`sim.clock`); where the plans
come from (the mesh or agents in the same process) is the caller's.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from cloverleaf.kernel.plan import Plan
from cloverleaf.kernel.scenario import Scenario
from cloverleaf.kernel.stats import SolveStats
from cloverleaf.sim.fleet import Fleet
from cloverleaf.sim.reporting.record import Recorder, RunRecord
from cloverleaf.sim.truth.cameras import Cameras
from cloverleaf.sim.truth.fixes import TargetFixes
from cloverleaf.sim.truth.world import World


class Mission:
    """`fixes`: where the target fixes go (None: nowhere, as in the one-process run);
    `cameras`: the aircraft's simulated detectors, when only cameras find the target."""

    def __init__(self, scenario: Scenario, fleet: Fleet, fixes: TargetFixes | None = None,
                 cameras: Cameras | None = None) -> None:
        self.scenario, self.fleet, self.fixes, self.cameras = scenario, fleet, fixes, cameras
        self.world = World(scenario)
        self.recorder = Recorder(self.world)
        self.plans: dict[str, Plan] = {}  # the plan each vehicle flies now
        self.first_plans: dict[str, Plan] = {}
        self.n_steps = round(scenario.duration_s / scenario.step_s)
        self.steps_per_cycle = round(scenario.planner.replan_s / scenario.step_s)

    def adopt(self, plans: Mapping[str, Plan]) -> None:
        """These vehicles fly these plans from now on (the others keep theirs)."""
        for vid, plan in plans.items():
            self.plans[vid] = plan
            self.first_plans.setdefault(vid, plan)
        self.fleet.fly(self.plans)

    def aims(self) -> dict[str, np.ndarray | None]:
        """Where each gimbal points now: the target estimate its agent's flown plan aims at
        (None: no plan or no aim yet; the world then points at the nearest true target)."""
        return {vid: p.aim_at(self.world.t_s) for vid, p in self.plans.items()}

    def start(self) -> None:
        """The mission starts: its first sample, the fleet's first telemetry, the first fixes."""
        self.recorder.sample(self.plans)
        self.fleet.start(self.world)
        if self.fixes is not None:
            self.fixes.update(self.world)
        if self.cameras is not None:
            self.cameras.look(self.world)

    def step(self, lockstep: bool) -> None:
        """One simulator step under the fleet's controls; the fleet reports it (in lockstep
        waiting, bounded, for the answers), the fixes see the new truth, the recorder samples it."""
        w = self.world
        w.step(self.fleet.controls(w), setpoints=self.fleet.setpoints(w))
        if not getattr(self.fleet, "owns_gimbals", False):  # a fleet with gimbal devices sets the angles itself
            w.point_gimbals(self.aims(), self.scenario.step_s)
        self.fleet.after_step(w, lockstep)
        if self.fixes is not None:
            self.fixes.update(w)
        if self.cameras is not None:
            self.cameras.look(w)
        self.recorder.sample(self.plans)

    def finish(self, stats: dict[str, SolveStats], wall_s: float) -> RunRecord:
        rec = self.recorder.finish(self.first_plans, stats, wall_s)
        if self.cameras is not None:
            rec.extra.estimation = self.cameras.extra()
        return rec
