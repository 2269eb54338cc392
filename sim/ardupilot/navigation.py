"""Guidance laws of the simulated ArduPlane: the roll that flies to a point or circles one.
Pure functions of the state x = (north, east, speed, heading)."""

from __future__ import annotations

import math

import numpy as np

from cloverleaf.kernel.models import GRAVITY_M_S2, PSI, V
from cloverleaf.protocol.mavlink.units import wrap_pi

TURN_GAIN_1_S = 0.5  # turn rate per rad of course error


def _roll_for_course(x: np.ndarray, course_rad: float) -> float:
    err = wrap_pi(course_rad - x[PSI])
    return math.atan(x[V] * TURN_GAIN_1_S * err / GRAVITY_M_S2)


def loiter_roll(x: np.ndarray, centre_ne_m: tuple[float, float], radius_m: float, direction: int = 1) -> float:
    """Fly to the centre and circle it (direction 1: clockwise, -1: counter-clockwise),
    a vector-field guidance law."""
    dn, de = x[0] - centre_ne_m[0], x[1] - centre_ne_m[1]
    d = math.hypot(dn, de)
    r = max(radius_m, 1.0)
    theta = math.atan2(de, dn)  # bearing from the centre to the aircraft
    course = theta + direction * (math.pi / 2 + math.atan(2.0 * (d - r) / r))
    return _roll_for_course(x, course)


def goto_roll(x: np.ndarray, target_ne_m: tuple[float, float]) -> float:
    """Head straight for the point."""
    return _roll_for_course(x, math.atan2(target_ne_m[1] - x[1], target_ne_m[0] - x[0]))
