"""Targets that move like vehicles: a constant turn, stop-and-go, or a road of waypoints,
declared in the scenario and turned into the simulator's truth path (pure functions).

Each gives a `kernel.track.TrackPath` sampled every `dt_s` over the mission, so the
simulator treats it exactly as a track file; the agents are told only fixes (position
and the current velocity) and predict at constant velocity, as the paper's model does.
"""

from __future__ import annotations

import math

import numpy as np

from cloverleaf.kernel.track import TrackPath


def constant_turn(n0: float, e0: float, vn: float, ve: float, turn_rate_rad_s: float, duration_s: float,
                  dt_s: float = 0.1) -> TrackPath:
    """Speed held, heading changing at `turn_rate_rad_s` (positive: clockwise from above)."""
    t = np.arange(0.0, duration_s + dt_s, dt_s)
    speed, psi0 = math.hypot(vn, ve), math.atan2(ve, vn)
    if abs(turn_rate_rad_s) < 1e-12:
        return TrackPath(t, n0 + vn * t, e0 + ve * t)
    r = speed / turn_rate_rad_s
    psi = psi0 + turn_rate_rad_s * t
    return TrackPath(t, n0 + r * (np.sin(psi) - math.sin(psi0)), e0 - r * (np.cos(psi) - math.cos(psi0)))


def stop_and_go(n0: float, e0: float, vn: float, ve: float, go_s: float, stop_s: float, duration_s: float,
                dt_s: float = 0.1) -> TrackPath:
    """At the velocity for `go_s`, standing for `stop_s`, and again."""
    t = np.arange(0.0, duration_s + dt_s, dt_s)
    period = go_s + stop_s
    moving = np.minimum(t % period, go_s) + (t // period) * go_s  # seconds spent moving so far
    return TrackPath(t, n0 + vn * moving, e0 + ve * moving)


def waypoints(points_ne_m: list[tuple[float, float]], speed_m_s: float, duration_s: float) -> TrackPath:
    """Straight legs between the points at `speed_m_s`; standing at the last one."""
    pts = np.asarray(points_ne_m, dtype=float)
    legs = np.hypot(*np.diff(pts, axis=0).T)
    t = np.concatenate([[0.0], np.cumsum(legs / speed_m_s)])
    keep = np.concatenate([[True], legs > 0])
    t, pts = t[keep], pts[keep]
    if t[-1] < duration_s:
        t, pts = np.append(t, duration_s + 1.0), np.vstack([pts, pts[-1]])
    return TrackPath(t, pts[:, 0], pts[:, 1])
