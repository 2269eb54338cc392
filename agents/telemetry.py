"""Autopilot telemetry to the planner's state, as a real autopilot sends it (pure).

ArduPlane stamps each message when it sends it (`time_boot_ms` of its own boot), at its
own rate, so GLOBAL_POSITION_INT and ATTITUDE almost never carry the same stamp. The
state is built at the newest ATTITUDE's instant (the roll stream is paced by it): the
newest position is carried there by its own ground velocity, if it is recent enough.
Mission time comes from the boot clock's UTC mapping (`kernel.clock`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cloverleaf.kernel.plan import VehicleState

MAX_PAIR_GAP_S = 0.5  # a position older than this next to an attitude is not paired


@dataclass(frozen=True)
class Position:
    t_s: float  # mission time of the stamp
    north_m: float
    east_m: float
    vn_m_s: float
    ve_m_s: float


@dataclass(frozen=True)
class Attitude:
    t_s: float
    roll_rad: float
    yaw_rad: float


def compose(pos: Position, att: Attitude, airspeed_m_s: float | None,
            wind_ne_m_s: tuple[float, float]) -> VehicleState | None:
    """The state at the attitude's instant, or None if the two are too far apart."""
    dt = att.t_s - pos.t_s
    if abs(dt) > MAX_PAIR_GAP_S:
        return None
    north, east = pos.north_m + pos.vn_m_s * dt, pos.east_m + pos.ve_m_s * dt
    wn, we = wind_ne_m_s
    speed = airspeed_m_s if airspeed_m_s is not None else math.hypot(pos.vn_m_s - wn, pos.ve_m_s - we)
    return VehicleState(att.t_s, np.array([north, east, speed, att.yaw_rad]), att.roll_rad, wind_ne_m_s)
