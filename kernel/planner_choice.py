"""Planner settings the scenario leaves unset, chosen from what the scenario knows.

A pure function of the wind, the aircraft's stall speeds, the team size per target and
the targets' speeds; a setting the file gives is never touched. Each choice carries the
reason, for the log and the run's JSON (`planner_choices`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

# Wind at or above this fraction of the slowest stall speed gets the paper's wind horizon
# (case 5: 7.7 m/s against 11.2 m/s stall = 0.69, 30 s): downwind legs cover ground
# faster than the 20 s horizon sees ahead. Three or more aircraft on a target that moves
# through the air that fast get it too: their hand-overs are planned a pass ahead
# (tuning seeds 1000-1005 of family I: overlap 0.34 -> 0.03 and 0.17 -> 0.10 on the two
# fast-target calm-air draws).
WIND_HORIZON_RATIO = 0.5
WIND_HORIZON_S = 30.0
CALM_HORIZON_S = 20.0
# Any team samples the objective 4 times per segment: hand-overs, and the moment a peer
# leaves a target, need sub-second timing (tuning seeds 1000-1005: families C and E lost
# 0.02 of median coverage with Simpson's 2). Three or more on one target hand over every
# few seconds and get 8, every 0.25 s (the same seeds of B and I, 3-4 aircraft, from 4 to
# 8 samples: overlap median 0.085 -> 0.048 and 0.083 -> 0.051; the held overlap weight of
# agents.planner then takes them to 0.043 and 0.026). A lone aircraft keeps the paper's 2.
CROWD_SAMPLES = 8
TEAM_SAMPLES = 4
COARSE_SAMPLES = 2


@dataclass(frozen=True)
class Choice:
    value: float | int
    why: str

    def as_dict(self) -> dict[str, Any]:
        return {"value": self.value, "why": self.why}


def target_velocities(targets: Sequence[Any]) -> list[tuple[float, float]]:
    """Each target's ground velocity (north, east) at its fastest: a track's fastest leg, else its
    declared velocity."""
    out: list[tuple[float, float]] = []
    for t in targets:
        track = t.track
        if track is not None and len(track.t_s) > 1:
            dt = np.diff(track.t_s)
            ok = dt > 0
            vn, ve = np.diff(track.north_m)[ok] / dt[ok], np.diff(track.east_m)[ok] / dt[ok]
            k = int(np.argmax(np.hypot(vn, ve))) if vn.size else None
            out.append((float(vn[k]), float(ve[k])) if k is not None else (0.0, 0.0))
        else:
            out.append((t.vel_north_m_s, t.vel_east_m_s))
    return out


def air_speed_ratio(target_vels: Sequence[tuple[float, float]], wind_ne: tuple[float, float],
                    stall_m_s: float) -> float:
    """The fastest target's speed through the air mass against stall (a target in wind moves
    through the air at the wind speed, even standing still); for a moving target in wind the
    worse of flying with or against it counts, so its speed and the wind's add."""
    if not target_vels:
        return 0.0
    wind = math.hypot(*wind_ne)
    return max(math.hypot(vn, ve) + wind for vn, ve in target_vels) / stall_m_s


def choose(explicit: frozenset[str], wind_ne: tuple[float, float], stall_speeds_m_s: Sequence[float],
           n_vehicles: int, target_vels: Sequence[tuple[float, float]]) -> dict[str, Choice]:
    """The unset settings' values and why (`explicit`: the [planner] keys the file gives)."""
    stall = min(stall_speeds_m_s) if stall_speeds_m_s else 11.176
    wind = math.hypot(*wind_ne)
    per_target = math.ceil(n_vehicles / max(len(target_vels), 1))
    out: dict[str, Choice] = {}
    if "horizon_s" not in explicit:
        r, air = wind / stall, air_speed_ratio(target_vels, wind_ne, stall)
        if r >= WIND_HORIZON_RATIO:
            out["horizon_s"] = Choice(WIND_HORIZON_S, f"wind {wind:.1f} m/s is {r:.2f} of stall speed "
                                                      f"(at least {WIND_HORIZON_RATIO:g})")
        elif per_target >= 3 and air >= WIND_HORIZON_RATIO:
            out["horizon_s"] = Choice(WIND_HORIZON_S, f"{per_target} aircraft per target, and it moves through "
                                                      f"the air at {air:.2f} of stall speed (at least "
                                                      f"{WIND_HORIZON_RATIO:g})")
        else:
            out["horizon_s"] = Choice(CALM_HORIZON_S, f"wind {wind:.1f} m/s is {r:.2f} of stall speed (below "
                                                      f"{WIND_HORIZON_RATIO:g})")
    if "samples_per_segment" not in explicit:
        if per_target >= 3:
            out["samples_per_segment"] = Choice(CROWD_SAMPLES, f"{per_target} aircraft per target hand over "
                                                               "every few seconds")
        elif n_vehicles >= 2:
            out["samples_per_segment"] = Choice(TEAM_SAMPLES, f"a team of {n_vehicles} hands over")
        else:
            out["samples_per_segment"] = Choice(COARSE_SAMPLES, "one aircraft")
    return out
