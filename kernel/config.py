"""The planner's configuration types: objective weights and one aircraft's NLP settings.

Pure data (no CasADi, no I/O), so the scenario loader, the wire and the run record can
name them without reaching up into the planner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cloverleaf.kernel.gimbal import Gimbal
from cloverleaf.kernel.models import Camera, Limits, Packed, Surrogate


@dataclass(frozen=True, kw_only=True)
class Weights(Packed):
    """Objective weights (docs/design.md §4); each term is normalised so 1.0 means 'at the limit'.

    L = accel (a/a_max)^2 + bank (phi/phi_max)^2 + distance (d/distance_scale_m)^2
        + view * sum_targets J_tiv,team + overlap * sum_targets I(J_own) I(J_peers)

    with I the smooth in-view indicator of `in_view_indicator` and J_peers the peers'
    soft minimum (the same that enters J_tiv,team).

    The overlap term is the paper's "simultaneous coverage is not advantageous" made an
    incentive: with three or more aircraft the team minimum alone leaves an agent
    indifferent to watching what a peer already watches.
    """

    accel: float = 0.01
    bank: float = 0.01
    distance: float = 0.2
    distance_scale_m: float = 500.0
    view: float = 1.0
    overlap: float = 0.5
    # The overlap weight scaled by how nearly one aircraft can hold the target alone
    # (agents.planner.holdability: 0 in calm air over a stationary target, where the team
    # minimum alone staggers the passes, paper case 4; 0.85 in a 20 kt wind, where the
    # aircraft could watch side by side, and without it do). With one peer it is the
    # weight; with two or more the larger of it and `overlap`.
    overlap_pair: float = 2.0


@dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    horizon_s: float = 20.0
    n_segments: int = 10
    alt_m: float = 91.44
    limits: Limits = field(default_factory=Limits)
    camera: Camera = field(default_factory=Camera)
    gimbal: Gimbal | None = None  # a pointed camera (kernel.gimbal); None: fixed to the body
    weights: Weights = field(default_factory=Weights)
    surrogate: Surrogate = field(default_factory=Surrogate)
    n_targets: int = 1
    n_peer_slots: int = 3
    max_iter: int = 100
    max_wall_s: float = 1.0
    # Speed limits at the segment midpoints too (see `midpoint_speed_limits`). Off by
    # default: it makes every plan flyable at stall but costs ~30 % solve time (measured
    # on cases 2 and 4), and only a slow target keeps the aircraft at stall.
    midpoint_speed_limits: bool = False
    # Speed limits over every whole segment (`agents.transcription.segment_speed_limits`):
    # the speed the aircraft is asked to fly between nodes never leaves the band.
    segment_speed_limits: bool = False
    # Quadrature steps per segment for the objective (even; 2 = Simpson on nodes and
    # midpoints). The peers' view profiles are exchanged on the same grid.
    samples_per_segment: int = 2
    compiled: bool = True  # C code of the NLP compiled once and cached (agents.codegen)

    @property
    def seg_s(self) -> float:
        return self.horizon_s / self.n_segments

    @property
    def n_nodes(self) -> int:
        return self.n_segments + 1

    @property
    def n_grid(self) -> int:
        """Points of the quadrature grid that the peers' views are given on."""
        return self.samples_per_segment * self.n_segments + 1

    def grid_offsets_s(self) -> np.ndarray:
        return np.linspace(0.0, self.horizon_s, self.n_grid)


@dataclass(frozen=True, kw_only=True)
class Fence:
    """The mission geofence: the bridge commands no point farther from home, nor an
    altitude (above home) outside the band."""

    radius_m: float = 5000.0
    alt_min_m: float = 30.0
    alt_max_m: float = 500.0

    def breach(self, north_m: float, east_m: float, alt_m: float) -> str | None:
        d = math.hypot(north_m, east_m)
        if d > self.radius_m:
            return f"{d:.0f} m from home, beyond the fence radius {self.radius_m:.0f} m"
        if not self.alt_min_m <= alt_m <= self.alt_max_m:
            return f"altitude {alt_m:.0f} m outside the fence band [{self.alt_min_m:.0f}, {self.alt_max_m:.0f}] m"
        return None

    def first_breach(self, ne_m: Any, alt_m: float) -> str | None:
        """The first of the points (rows of north, east) outside the fence, described."""
        return next((b for b in (self.breach(float(n), float(e), alt_m) for n, e in ne_m) if b), None)
