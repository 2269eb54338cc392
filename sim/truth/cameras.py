"""Each aircraft's simulated detector (`--target-fixes camera`): the team knows where the
target is only when one of its cameras sees it.

At the detector's frame rate each aircraft looks: a target inside its image by the exact
J_tiv (the truth's full attitude and height for a flight-model airframe, the planner's
roll-and-heading camera for a kinematic one, a gimbal's actual angles within its
resolution limit, as the coverage figures count it) is found
with `p_detect`, and geolocated through the camera geometry with the errors of
`kernel.detection_model`. Optionally a false alarm somewhere in the image. Each detection
is a fix from that aircraft (`sender` its id, `sigma_m` its geolocation error, no
velocity), exactly what `cloverleaf target --detections` relays from a real onboard
detector. The simulator also fuses every detection as each agent does, to score the
team's estimate against the truth (`estimation` in the run record).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cloverleaf.kernel.attitude_camera import in_view_cost
from cloverleaf.kernel.detection_model import geolocate, pixel_of
from cloverleaf.kernel.gimbal import camera_attitude, pointed_in_view_cost
from cloverleaf.kernel.scenario import Scenario
from cloverleaf.kernel.search import camera_filter, start_filter, target_starts
from cloverleaf.kernel.target_filter import UNKNOWN_VELOCITY, Fix, TargetFilter
from cloverleaf.sim.truth.world import VehicleTruth, World


def cued_filters(scenario: Scenario) -> dict[str, TargetFilter]:
    """One filter per target, started from its cue or its handover fix (`kernel.search`)."""
    out = {}
    for st in target_starts(scenario):
        out[st.id] = TargetFilter(camera_filter(scenario.filter))
        start_filter(out[st.id], st)
    return out


def attitude_of(veh: VehicleTruth) -> tuple[float, float, float]:
    """The camera's attitude: the flight model's, or the kinematic camera's (bank, mount pitch,
    heading); a gimballed camera's from its actual angles and the body's yaw (kernel.gimbal)."""
    if veh.spec.gimbal is not None:
        r, p, y = camera_attitude(veh.yaw_rad, veh.tilt_rad, veh.pan_rad)
        return float(r), float(p), float(y)
    if veh.airframe is not None:
        return veh.bank_rad, veh.pitch_rad, veh.yaw_rad
    return veh.bank_rad, veh.spec.camera.pitch_rad, veh.yaw_rad


def height_of(veh: VehicleTruth) -> float:
    return veh.alt_m if veh.airframe is not None else veh.spec.alt_m


@dataclass
class Detected:
    vehicle: str
    target: str
    fix: Fix


@dataclass
class Cameras:
    scenario: Scenario
    next_s: float = 0.0
    made: int = 0
    false_alarms: int = 0
    lost: int = 0
    pending: list[Detected] = field(default_factory=list)  # made, not yet published
    rng: np.random.Generator = field(init=False)
    filters: dict[str, TargetFilter] = field(init=False)
    history: dict[str, list[list[float]]] = field(init=False)  # per target: [t, n, e, Pnn, Pne, Pee]
    seen: dict[str, list[float]] = field(init=False)  # per target: times of fused detections

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.scenario.detection.seed)
        self.filters = cued_filters(self.scenario)
        self.history = {t.id: [] for t in self.scenario.targets}
        self.seen = {t.id: [] for t in self.scenario.targets}

    def look(self, world: World) -> None:
        """The frame due now, if any: every aircraft's detections of the current truth."""
        s = self.scenario.detection
        if world.t_s + 1e-9 >= self.next_s:
            self.next_s = world.t_s + 1.0 / s.frame_hz
            blind = any(a <= world.t_s < b for a, b in s.blind)
            for vid, veh in ({} if blind else world.vehicles).items():
                self._frame(world, vid, veh)
        self._score(world.t_s)

    def _frame(self, world: World, vid: str, veh: VehicleTruth) -> None:
        s, cam = self.scenario.detection, veh.spec.camera
        att, h, pos = attitude_of(veh), height_of(veh), veh.x[:2].copy()
        g = veh.spec.gimbal
        for spec, truth in zip(self.scenario.targets, world.target_positions(), strict=True):
            # a gimbal's view also needs the resolution limit: too few pixels on the target find nothing
            j = in_view_cost(pos, h, *att, truth, cam) if g is None else \
                pointed_in_view_cost(pos, h, veh.yaw_rad, veh.tilt_rad, veh.pan_rad, truth, cam, g)
            if float(j) >= 1.0 or self.rng.random() >= s.p_detect:
                continue
            px = pixel_of(pos, h, att, truth, cam)
            if px is not None:
                self._report(vid, spec.id, world.t_s, geolocate(px, pos, h, att, cam, s, self.rng))
        if s.false_alarm > 0 and self.rng.random() < s.false_alarm:
            px = ((self.rng.random() - 0.5) * cam.width_px, (self.rng.random() - 0.5) * cam.height_px)
            tid = self.scenario.targets[int(self.rng.integers(len(self.scenario.targets)))].id
            self.false_alarms += 1
            self._report(vid, tid, world.t_s, geolocate(px, pos, h, att, cam, s, self.rng))

    def _report(self, vid: str, tid: str, t_s: float, got: tuple[np.ndarray, float] | None) -> None:
        if got is None:
            return
        self.made += 1
        if self.scenario.detection.dropout and self.rng.random() < self.scenario.detection.dropout:
            self.lost += 1
            return
        point, sigma = got
        fix = Fix(t_s=t_s, pos_ne_m=(float(point[0]), float(point[1])), sigma_m=sigma, vel_sigma_m_s=UNKNOWN_VELOCITY)
        self.pending.append(Detected(vid, tid, fix))
        if self.filters[tid].update(fix):
            self.seen[tid].append(t_s)

    def _score(self, t_s: float) -> None:
        for tid, f in self.filters.items():
            if f.x is None:
                continue
            mean, P = f.position_cov(t_s)
            self.history[tid].append([t_s, float(mean[0]), float(mean[1]), float(P[0, 0]), float(P[0, 1]),
                                      float(P[1, 1])])

    def take(self) -> list[Detected]:
        """The detections made since the last call (to publish, or to hand to the agents)."""
        out, self.pending = self.pending, []
        return out

    def extra(self) -> dict[str, object]:
        """The run record's `estimation`: what the team knew, when, for the figures."""
        return {"made": self.made, "false_alarms": self.false_alarms, "lost": self.lost,
                "gated": {tid: f.gated for tid, f in self.filters.items()},
                "targets": {tid: {"estimate": self.history[tid], "detections": self.seen[tid]}
                            for tid in self.filters}}
