"""What a run leaves behind: sampled truth, first plans, agent statistics.

The same record comes from the one-process loop and from the simulator process of a
distributed launch (which writes it as JSON for the launcher to summarise).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cloverleaf.kernel.attitude_camera import footprint_centre_ne
from cloverleaf.kernel.gimbal import Gimbal
from cloverleaf.kernel.models import BANK, PSI, Camera
from cloverleaf.kernel.plan import Plan
from cloverleaf.kernel.scenario import Scenario, parse_scenario
from cloverleaf.kernel.stats import SolveStats
from cloverleaf.sim.reporting.extra import RunExtra
from cloverleaf.sim.reporting.metrics import Track
from cloverleaf.sim.truth.world import VehicleTruth, World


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
    extra: RunExtra = field(default_factory=RunExtra)  # footprint errors, the mesh figures of a launch, ...


class Recorder:
    """Samples the world's truth at every simulator step, and how far the footprint each
    vehicle's flown plan predicted was from the one its camera had."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.t: list[float] = []
        self.x: dict[str, list[np.ndarray]] = {vid: [] for vid in world.vehicles}
        self.bank: dict[str, list[float]] = {vid: [] for vid in world.vehicles}
        self.pose: dict[str, list[tuple[float, float, float, float]]] = {vid: [] for vid in world.flight_models()}
        self.footprint_err: dict[str, list[float]] = {vid: [] for vid in world.vehicles}
        self.gimbal: dict[str, list[tuple[float, float]]] = {vid: [] for vid, v in world.vehicles.items()
                                                               if v.spec.gimbal is not None}
        self.tgt: list[np.ndarray] = []

    def sample(self, plans: Mapping[str, Plan] | None = None) -> None:
        self.t.append(self.world.t_s)
        for vid, veh in self.world.vehicles.items():
            self.x[vid].append(veh.x.copy())
            self.bank[vid].append(veh.bank_rad)
            if vid in self.pose:
                self.pose[vid].append((veh.bank_rad, veh.pitch_rad, veh.yaw_rad, veh.alt_m))
            if vid in self.gimbal:
                self.gimbal[vid].append((veh.tilt_rad, veh.pan_rad))
            plan = (plans or {}).get(vid)
            if plan is not None and plan.gimbal is None and plan.start_s <= self.world.t_s <= plan.end_s:
                self.footprint_err[vid].append(footprint_error_m(plan, self.world.t_s, veh))
        self.tgt.append(np.array(self.world.target_positions()))

    def tracks(self) -> dict[str, Track]:
        out = {}
        for vid, veh in self.world.vehicles.items():
            pose = np.array(self.pose[vid]).T if vid in self.pose else None
            out[vid] = Track(np.array(self.t), np.array(self.x[vid]).T, np.array(self.bank[vid]),
                             veh.spec.alt_m, veh.spec.camera, attitude=None if pose is None else pose[:3],
                             height_m=None if pose is None else pose[3], gimbal=veh.spec.gimbal,
                             gimbal_rad=np.array(self.gimbal[vid]).T if vid in self.gimbal else None)
        return out

    def target_ne(self) -> np.ndarray:
        return np.transpose(np.array(self.tgt), (1, 2, 0))

    def finish(self, first_plans: dict[str, Plan], stats: dict[str, SolveStats], wall_s: float) -> RunRecord:
        w = self.world
        return RunRecord(
            scenario=w.scenario,
            t_s=np.array(self.t),
            tracks=self.tracks(),
            target_ne=self.target_ne(),
            first_plans=first_plans,
            stats=stats,
            wall_s=wall_s,
            limit_violations={vid: v.limit_violations for vid, v in w.vehicles.items()},
            speed_saturations={vid: v.speed_saturations for vid, v in w.vehicles.items()},
            extra=RunExtra(
                footprint_err_m={vid: [round(e, 3) for e in errs] for vid, errs in self.footprint_err.items()},
                flight_model={vid: {"airframe": v.spec.airframe, "bank_rate_clips": v.bank_rate_clips}
                              for vid, v in w.vehicles.items() if v.airframe is not None}),
        )


def footprint_error_m(plan: Plan, t_s: float, veh: VehicleTruth) -> float:
    """Distance between the footprint centre the plan predicts at t (its roll-and-heading
    camera at its altitude) and the true one (full attitude, true height)."""
    x, u = plan.sample(t_s)
    predicted = footprint_centre_ne(x[:2, 0], plan.alt_m, u[BANK, 0], plan.camera.pitch_rad, x[PSI, 0])
    true = footprint_centre_ne(veh.x[:2], veh.alt_m, veh.bank_rad, veh.pitch_rad, veh.yaw_rad)
    return float(np.hypot(*(predicted - true)))


def _plan_dict(p: Plan) -> dict[str, Any]:
    return {"t_s": p.t_s.tolist(), "states": p.states.tolist(), "controls": p.controls.tolist(),
            "wind_ne_m_s": list(p.wind_ne_m_s), "alt_m": p.alt_m, "camera": list(p.camera.pack()),
            **({} if p.gimbal is None else {"gimbal": list(p.gimbal.pack())})}


def _plan_from(d: dict[str, Any]) -> Plan:
    return Plan(np.array(d["t_s"]), np.array(d["states"]), np.array(d["controls"]), tuple(d["wind_ne_m_s"]),
                d["alt_m"], Camera.unpack(d["camera"]), gimbal=Gimbal.unpack(d["gimbal"]) if "gimbal" in d else None)


def record_to_dict(rec: RunRecord) -> dict[str, Any]:
    return {
        "scenario": rec.scenario.raw,
        "scheme": rec.scenario.planner.scheme,
        "t_s": rec.t_s.tolist(),
        "tracks": {vid: {"states": tr.states.tolist(), "bank_rad": tr.bank_rad.tolist(),
                         **({} if tr.attitude is None or tr.height_m is None else
                            {"attitude_rad": tr.attitude.tolist(), "height_m": tr.height_m.tolist()}),
                         **({} if tr.gimbal_rad is None else {"gimbal_rad": tr.gimbal_rad.tolist()})}
                   for vid, tr in rec.tracks.items()},
        "target_ne": rec.target_ne.tolist(),
        "first_plans": {vid: _plan_dict(p) for vid, p in rec.first_plans.items()},
        "stats": {vid: {"solve_times_s": st.solve_times_s, "iterations": st.iterations, "replans": st.replans,
                        "failed_solves": st.failed_solves, "fallbacks": st.fallbacks, "safe_loiters": st.safe_loiters,
                        "unconverged": st.unconverged}
                  for vid, st in rec.stats.items()},
        "wall_s": rec.wall_s,
        "limit_violations": rec.limit_violations,
        "speed_saturations": rec.speed_saturations,
        "extra": rec.extra.to_dict(),
    }


def record_from_dict(d: dict[str, Any], scenario: Scenario) -> RunRecord:
    t = np.array(d["t_s"])
    tracks = {}
    for v in scenario.vehicles:
        tr = d["tracks"][v.id]
        pose = ({"attitude": np.array(tr["attitude_rad"]), "height_m": np.array(tr["height_m"])}
                if "attitude_rad" in tr else {})
        if "gimbal_rad" in tr:
            pose.update(gimbal_rad=np.array(tr["gimbal_rad"]))
        tracks[v.id] = Track(t, np.array(tr["states"]), np.array(tr["bank_rad"]), v.alt_m, v.camera, **pose,
                             gimbal=v.gimbal)
    stats = {vid: SolveStats(**s) for vid, s in d["stats"].items()}
    for v in scenario.vehicles:
        stats.setdefault(v.id, SolveStats())
    return RunRecord(scenario=scenario, t_s=t, tracks=tracks, target_ne=np.array(d["target_ne"]),
                     first_plans={vid: _plan_from(p) for vid, p in d["first_plans"].items()}, stats=stats,
                     wall_s=d["wall_s"], limit_violations=d["limit_violations"],
                     speed_saturations=d["speed_saturations"], extra=RunExtra.from_dict(d.get("extra", {})))


def save_record(rec: RunRecord, path: str | Path) -> None:
    tmp = Path(f"{path}.tmp")
    tmp.write_text(json.dumps(record_to_dict(rec)))
    tmp.replace(path)


def load_record(path: str | Path, scenario: Scenario | None = None) -> RunRecord:
    """A saved run; without `scenario` the one stored in the record is used."""
    data = json.loads(Path(path).read_text())
    if scenario is None:
        scenario = parse_scenario(data["scenario"], str(path)).with_scheme(data.get("scheme", "sequential"))
    return record_from_dict(data, scenario)
