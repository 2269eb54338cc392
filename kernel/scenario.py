"""Scenario files (TOML): vehicles, targets, wind, planner settings.

Loading is strict: an unknown key, a wrong type or a value out of range raises
`ScenarioError` naming the file, the field path and the problem, before anything runs.
Degrees are accepted only here (`*_deg` keys); everything past this module is SI.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from cloverleaf.kernel.clock import MissionClock, parse_utc
from cloverleaf.kernel.config import Fence, PlannerConfig, Weights
from cloverleaf.kernel.detection_model import Cue, DetectionSettings
from cloverleaf.kernel.file_limits import MAX_DEPTH, SCENARIO_MAX_BYTES, check_depth, read_limited
from cloverleaf.kernel.gimbal import Gimbal
from cloverleaf.kernel.models import Camera, Limits, Surrogate
from cloverleaf.kernel.planner_choice import Choice, choose, target_velocities
from cloverleaf.kernel.scenario_tables import (
    camera_table,
    cue_table,
    detection_table,
    fence_table,
    filter_table,
    limits_table,
    motion_table,
    portable,
    surrogate_table,
    weights_table,
)
from cloverleaf.kernel.tables import ScenarioError, Table, positive, within
from cloverleaf.kernel.target_filter import FilterSettings
from cloverleaf.kernel.track import TrackPath, load_track

TURBULENCE_LEVELS = ("none", "light", "moderate", "severe")


@dataclass(frozen=True, kw_only=True)
class VehicleSpec:
    id: str
    alt_m: float
    north_m: float
    east_m: float
    speed_m_s: float
    heading_rad: float
    limits: Limits = field(default_factory=Limits)
    camera: Camera = field(default_factory=Camera)
    gimbal: Gimbal | None = None  # camera.mount = "gimbal": the camera is pointed (kernel.gimbal)
    # what flies it in the simulator: "kinematic" (docs/design.md §2) or "jsbsim:<aircraft>", a 6-DOF
    # JSBSim model under an ArduPlane-like inner loop (sim.truth.jsbsim_airframe)
    airframe: str = "kinematic"

    def initial_state(self) -> np.ndarray:
        return np.array([self.north_m, self.east_m, self.speed_m_s, self.heading_rad])


@dataclass(frozen=True, kw_only=True)
class TargetSpec:
    id: str
    north_m: float = 0.0
    east_m: float = 0.0
    vel_north_m_s: float = 0.0
    vel_east_m_s: float = 0.0
    track: TrackPath | None = field(default=None, compare=False)  # a track file's path, if given
    cue: Cue | None = None  # known only as a region (camera detections only: `--target-fixes camera`)


@dataclass(frozen=True, kw_only=True)
class PlannerSettings:
    horizon_s: float = 20.0
    segments: int = 10
    replan_s: float = 2.0
    scheme: str = "sequential"
    consensus_rounds: int = 2
    max_wall_s: float = 1.0
    max_iter: int = 100
    midpoint_speed_limits: bool = False
    segment_speed_limits: bool = False
    samples_per_segment: int = 2
    weights: Weights = field(default_factory=Weights)
    surrogate: Surrogate = field(default_factory=Surrogate)
    explicit: frozenset[str] = frozenset()  # the keys the file gives (the rest are chosen or defaults)


@dataclass(frozen=True, kw_only=True)
class Scenario:
    name: str
    duration_s: float
    step_s: float
    wind_ne_m_s: tuple[float, float]
    planner: PlannerSettings
    vehicles: tuple[VehicleSpec, ...]
    targets: tuple[TargetSpec, ...]
    turbulence: str = "none"  # Dryden turbulence for flight-model airframes (TURBULENCE_LEVELS)
    home_lat_deg: float = 40.7934
    home_lon_deg: float = -77.8600
    home_alt_m: float = 350.0
    start_unix_s: float | None = None  # the mission's start (UTC), if the file sets it
    fence: Fence = field(default_factory=Fence)
    filter: FilterSettings = field(default_factory=FilterSettings)
    detection: DetectionSettings = field(default_factory=DetectionSettings)  # each aircraft's simulated detector
    raw: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)  # the file as parsed, for run records
    # the planner settings the file left unset and `kernel.planner_choice` chose, with why
    planner_choices: dict[str, Choice] = field(default_factory=dict, compare=False)

    def vehicle(self, vehicle_id: str) -> VehicleSpec:
        for v in self.vehicles:
            if v.id == vehicle_id:
                return v
        raise ScenarioError(f"{self.name}: no vehicle with id {vehicle_id!r} (have {[v.id for v in self.vehicles]})")

    def planner_config(self, vehicle_id: str, n_peer_slots: int | None = None) -> PlannerConfig:
        v, p = self.vehicle(vehicle_id), self.planner
        slots = max(len(self.vehicles) - 1, 1) if n_peer_slots is None else n_peer_slots
        return PlannerConfig(
            horizon_s=p.horizon_s,
            n_segments=p.segments,
            alt_m=v.alt_m,
            limits=v.limits,
            camera=v.camera,
            gimbal=v.gimbal,
            weights=p.weights,
            surrogate=p.surrogate,
            n_targets=len(self.targets),
            n_peer_slots=slots,
            max_iter=p.max_iter,
            max_wall_s=p.max_wall_s,
            midpoint_speed_limits=p.midpoint_speed_limits,
            segment_speed_limits=p.segment_speed_limits,
            samples_per_segment=p.samples_per_segment,
        )

    def with_scheme(self, scheme: str, schemes: Sequence[str] | None = None) -> Scenario:
        """The same scenario under another scheme (checked against `schemes` if given)."""
        if schemes is not None and scheme not in schemes:
            raise ScenarioError(f"{self.name}: scheme must be one of {list(schemes)}, got {scheme!r}")
        return replace(self, planner=replace(self.planner, scheme=scheme))


def _vehicle(t: Table) -> VehicleSpec:
    vid = t.name("id")
    alt = t.num("alt_m", 91.44, positive)
    limits = limits_table(t.table("limits"))
    camera, gimbal = camera_table(t.table("camera"), alt)
    init = t.table("initial")
    speed_ok = within(limits.speed_min_m_s, limits.speed_max_m_s)
    airframe = t.text("airframe", "kinematic")
    if airframe != "kinematic" and not (airframe.startswith("jsbsim:") and airframe[7:].replace("_", "").isalnum()):
        raise t.error("airframe", f'must be "kinematic" or "jsbsim:<aircraft>" (e.g. "jsbsim:J3Cub"), got {airframe!r}')
    spec = VehicleSpec(
        id=vid,
        alt_m=alt,
        north_m=init.num("north_m"),
        east_m=init.num("east_m"),
        speed_m_s=init.num("speed_m_s", check=speed_ok),
        heading_rad=math.radians(init.num("heading_deg", 0.0, within(-360.0, 360.0))),
        limits=limits,
        camera=camera,
        gimbal=gimbal,
        airframe=airframe,
    )
    init.done()
    t.done()
    return spec


def _target(t: Table, base: Path, home: tuple[float, float], clock: MissionClock | None,
            duration_s: float) -> TargetSpec:
    spec = TargetSpec(
        id=t.name("id"),
        north_m=t.num("north_m", 0.0),
        east_m=t.num("east_m", 0.0),
        vel_north_m_s=t.num("vel_north_m_s", 0.0),
        vel_east_m_s=t.num("vel_east_m_s", 0.0),
    )
    track_file = t.text("track_file", "")
    spec = replace(spec, cue=cue_table(t.table("cue")))
    track = motion_table(t, spec, duration_s)
    t.done()
    if track_file and track is not None:
        raise t.error("track_file", "a target follows either a track file or a motion (turn, stop_go, waypoints)")
    if track_file:
        track = load_track(base / track_file, home[0], home[1], clock)
    if track is not None:
        n0, e0 = track.position(0.0)
        spec = replace(spec, north_m=n0, east_m=e0, track=track)
    return spec


def _planner(t: Table, schemes: Sequence[str] | None) -> PlannerSettings:
    d = PlannerSettings()
    p = PlannerSettings(
        horizon_s=t.num("horizon_s", d.horizon_s, within(1.0, 120.0)),
        segments=t.integer("segments", d.segments, 2, 100),
        replan_s=t.num("replan_s", d.replan_s, within(0.1, 60.0)),
        scheme=t.text("scheme", d.scheme, tuple(schemes) if schemes is not None else None),
        consensus_rounds=t.integer("consensus_rounds", d.consensus_rounds, 1, 10),
        max_wall_s=t.num("max_wall_s", d.max_wall_s, within(0.001, 60.0)),
        max_iter=t.integer("max_iter", d.max_iter, 1, 10000),
        midpoint_speed_limits=t.boolean("midpoint_speed_limits", d.midpoint_speed_limits),
        segment_speed_limits=t.boolean("segment_speed_limits", d.segment_speed_limits),
        samples_per_segment=t.integer("samples_per_segment", d.samples_per_segment, 2, 16),
        weights=weights_table(t.table("weights")),
        surrogate=surrogate_table(t.table("surrogate")),
        explicit=frozenset(k for k in t.data if k not in ("weights", "surrogate")),
    )
    t.done()
    if p.samples_per_segment % 2:
        raise t.error("samples_per_segment", f"must be even (Simpson's rule), got {p.samples_per_segment}")
    return p


def parse_scenario(data: dict[str, Any], source: str = "<scenario>", schemes: Sequence[str] | None = None) -> Scenario:
    """A validated scenario; `schemes` are the scheme names to accept (the coordinator's
    registry, passed in from above: the kernel does not know the schemes)."""
    top = Table(data, "", source)
    name = top.text("name", Path(source).stem)
    duration = top.num("duration_s", check=within(0.1, 86400.0))
    sim = top.table("sim")
    step = sim.num("step_s", 0.1, within(0.001, 0.1))
    sim.done()
    wind = top.table("wind")
    wind_ne = (wind.num("north_m_s", 0.0), wind.num("east_m_s", 0.0))
    turbulence = wind.text("turbulence", "none", TURBULENCE_LEVELS)
    wind.done()
    home = top.table("home")
    home_vals = dict(
        home_lat_deg=home.num("lat_deg", 40.7934, within(-90.0, 90.0)),
        home_lon_deg=home.num("lon_deg", -77.8600, within(-180.0, 180.0)),
        home_alt_m=home.num("alt_m", 350.0),
    )
    home.done()
    start_text = top.text("start_utc", "")
    try:
        start = parse_utc(start_text) if start_text else None
    except ValueError as exc:
        raise top.error("start_utc", str(exc)) from None
    planner = _planner(top.table("planner"), schemes)
    vehicles = tuple(_vehicle(v) for v in top.tables("vehicles"))
    home_ll = (home_vals["home_lat_deg"], home_vals["home_lon_deg"])
    clock = MissionClock(start) if start is not None else None
    targets = tuple(_target(t, Path(source).parent, home_ll, clock, duration) for t in top.tables("targets"))
    fence = fence_table(top.table("fence"))
    estimation = filter_table(top.table("estimation"))
    detection = detection_table(top.table("detection"))
    top.done()
    choices = choose(planner.explicit, wind_ne, [v.limits.speed_min_m_s for v in vehicles], len(vehicles),
                     target_velocities(targets))
    planner = replace(planner, **{k: c.value for k, c in choices.items()})  # type: ignore[arg-type]
    if planner.replan_s >= planner.horizon_s:
        raise ScenarioError(f"{source}: planner.replan_s: must be shorter than horizon_s ({planner.horizon_s:g})")
    for kind, items in (("vehicles", vehicles), ("targets", targets)):
        ids = [i.id for i in items]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ScenarioError(f"{source}: {kind}: duplicate id {dup[0]!r}")
    if planner.replan_s < step or abs(planner.replan_s / step - round(planner.replan_s / step)) > 1e-6:
        raise ScenarioError(f"{source}: planner.replan_s: must be a whole multiple of sim.step_s ({step:g})")
    return Scenario(
        name=name,
        duration_s=duration,
        step_s=step,
        wind_ne_m_s=wind_ne,
        turbulence=turbulence,
        planner=planner,
        vehicles=vehicles,
        targets=targets,
        start_unix_s=start,
        fence=fence,
        filter=estimation,
        detection=detection,
        raw=portable(data, Path(source).parent),
        planner_choices=choices,
        **home_vals,
    )


def load_scenario(path: str | Path, schemes: Sequence[str] | None = None) -> Scenario:
    path = Path(path)
    raw = read_limited(path, SCENARIO_MAX_BYTES, "scenario file")
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not a UTF-8 text file (byte {exc.start}: {exc.reason})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:  # tomllib parses nested inline tables and arrays recursively
        raise ScenarioError(f"{path}: tables and arrays nested deeper than {MAX_DEPTH} levels") from None
    check_depth(data, str(path))
    return parse_scenario(data, str(path), schemes)
