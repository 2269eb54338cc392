"""`cloverleaf run`: the whole team and the simulator in one process, lockstep.

Every replan period each agent re-plans (in the scheme's order), then the simulator flies
the first replan period of every plan. This is the reference the distributed launch is
compared with; it uses the same planner, scheme and simulator code.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from agents.plan import Plan
from agents.runtime import PlanningAgent, SolveStats
from coordinator.schemes import consensus_cycle, sequential_cycle
from cloverleaf.scenario import Scenario
from sim.metrics import Track, coverage_overlap, first_sight_index, in_view, percentiles_ms, ranges_m
from sim.world import World

Progress = Callable[[float], None]


@dataclass
class RunRecord:
    """Everything a summary, plot or report needs from one run."""

    scenario: Scenario
    t_s: np.ndarray
    tracks: dict[str, Track]
    target_ne: np.ndarray  # (n_targets, 2, m)
    first_plans: dict[str, Plan]
    stats: dict[str, SolveStats]
    wall_s: float
    limit_violations: dict[str, int] = field(default_factory=dict)
    speed_saturations: dict[str, int] = field(default_factory=dict)


class Recorder:
    """Samples the world's truth at every simulator step."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.t: list[float] = []
        self.x: dict[str, list[np.ndarray]] = {vid: [] for vid in world.vehicles}
        self.bank: dict[str, list[float]] = {vid: [] for vid in world.vehicles}
        self.tgt: list[np.ndarray] = []

    def sample(self) -> None:
        self.t.append(self.world.t_s)
        for vid, veh in self.world.vehicles.items():
            self.x[vid].append(veh.x.copy())
            self.bank[vid].append(veh.bank_rad)
        self.tgt.append(np.array(self.world.target_positions()))

    def tracks(self) -> dict[str, Track]:
        out = {}
        for vid, veh in self.world.vehicles.items():
            out[vid] = Track(np.array(self.t), np.array(self.x[vid]).T, np.array(self.bank[vid]),
                             veh.spec.alt_m, veh.spec.camera)
        return out

    def target_ne(self) -> np.ndarray:
        return np.transpose(np.array(self.tgt), (1, 2, 0))


def run_closed_loop(
    scenario: Scenario,
    progress: Progress | None = None,
    agent_factory: Callable[..., PlanningAgent] = PlanningAgent,
) -> RunRecord:
    """Fly the scenario; `agent_factory(id, planner_config, replan_s)` makes each agent."""
    wall0 = time.perf_counter()
    world = World(scenario)
    ps = scenario.planner
    agents = {v.id: agent_factory(v.id, scenario.planner_config(v.id), ps.replan_s) for v in scenario.vehicles}
    order = [v.id for v in scenario.vehicles]
    rec = Recorder(world)
    rec.sample()
    steps_per_cycle = int(round(ps.replan_s / scenario.step_s))
    n_steps = int(round(scenario.duration_s / scenario.step_s))
    plans: dict[str, Plan] = {}
    first_plans: dict[str, Plan] = {}

    step = 0
    while step < n_steps:
        t0, tracks = world.t_s, world.tracks()

        def solve(aid: str, peers: list[Plan]) -> Plan:
            return agents[aid].replan(world.state(aid), t0, tracks, world.wind_ne, peers)

        if ps.scheme == "consensus":
            plans = consensus_cycle(order, plans, solve, ps.consensus_rounds)
        else:
            plans = sequential_cycle(order, plans, solve)
        for aid, p in plans.items():
            first_plans.setdefault(aid, p)
        controls = {aid: p.control_at for aid, p in plans.items()}
        for _ in range(min(steps_per_cycle, n_steps - step)):
            world.step(controls)
            step += 1
            rec.sample()
        if progress:
            progress(world.t_s)

    return RunRecord(
        scenario=scenario,
        t_s=np.array(rec.t),
        tracks=rec.tracks(),
        target_ne=rec.target_ne(),
        first_plans=first_plans,
        stats={aid: a.stats for aid, a in agents.items()},
        wall_s=time.perf_counter() - wall0,
        limit_violations={vid: v.limit_violations for vid, v in world.vehicles.items()},
        speed_saturations={vid: v.speed_saturations for vid, v in world.vehicles.items()},
    )


def view_matrix(rec: RunRecord, target: int = 0) -> np.ndarray:
    """(n_vehicles, m) booleans, vehicles in scenario order."""
    return np.array([in_view(tr, rec.target_ne[target]) for tr in rec.tracks.values()])


def summarize(rec: RunRecord, window: tuple[float, float] | None = None) -> dict[str, Any]:
    """The SPEC §7 figures (exact indicator, sampled at the simulator step)."""
    views = view_matrix(rec, 0)
    first = first_sight_index(views)
    cov, ovl = coverage_overlap(views, first)
    after = slice(first, None) if first is not None else slice(0, 0)
    per_vehicle = {}
    all_times: list[float] = []
    for i, (vid, tr) in enumerate(rec.tracks.items()):
        st = rec.stats[vid]
        all_times += st.solve_times_s
        rng = ranges_m(tr, rec.target_ne[0])[after]
        own_first = first_sight_index(views[i : i + 1])
        per_vehicle[vid] = {
            "coverage": coverage_overlap(views[i : i + 1], first)[0],
            "first_sight_s": None if own_first is None else float(rec.t_s[own_first]),
            "max_range_m": float(rng.max()) if rng.size else None,
            "replans": st.replans,
            "failed_solves": st.failed_solves,
            "fallbacks": st.fallbacks,
            "iterations_median": float(np.median(st.iterations)) if st.iterations else None,
            "solve_ms": percentiles_ms(st.solve_times_s),
            "limit_violations": rec.limit_violations.get(vid, 0),
            "speed_saturations": rec.speed_saturations.get(vid, 0),
        }
    rng_all = [pv["max_range_m"] for pv in per_vehicle.values() if pv["max_range_m"] is not None]
    out: dict[str, Any] = {
        "scenario": rec.scenario.name,
        "scheme": rec.scenario.planner.scheme,
        "duration_s": rec.scenario.duration_s,
        "coverage": cov,
        "overlap": ovl,
        "first_sight_s": None if first is None else float(rec.t_s[first]),
        "max_range_m": max(rng_all) if rng_all else None,
        "replans": sum(pv["replans"] for pv in per_vehicle.values()),
        "failed_solves": sum(pv["failed_solves"] for pv in per_vehicle.values()),
        "fallbacks": sum(pv["fallbacks"] for pv in per_vehicle.values()),
        "solve_ms": percentiles_ms(all_times),
        "wall_s": rec.wall_s,
        "wall_per_sim_s": rec.wall_s / rec.scenario.duration_s,
        "per_vehicle": per_vehicle,
    }
    if window is not None:
        a, b = np.searchsorted(rec.t_s, window[0]), np.searchsorted(rec.t_s, window[1])
        wc, wo = coverage_overlap(views, int(a), int(b))
        out["window"] = {"from_s": window[0], "to_s": window[1], "coverage": wc, "overlap": wo}
    return out
