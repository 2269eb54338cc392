"""WGS-84 geodetic <-> local NED about the scenario's home, by pymap3d (pure functions).

Everywhere latitude and longitude meet the planner's north/east metres (MAVLink
positions, target sources, track files) goes through here: a sphere is 2.4 m off at
1 km and 10 m at 5 km against the ellipsoid at the shipped home; pymap3d is exact.
Points are taken at the home's height (on the ellipsoid surface, not the tangent
plane, which is 2 m above it 5 km out), so the two directions are exact inverses.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pymap3d

EARTH_RADIUS_M = 6_378_137.0


def ned_to_geodetic(north_m: float, east_m: float, home_lat_deg: float, home_lon_deg: float,
                    home_alt_m: float = 0.0) -> tuple[float, float]:
    """(lat, lon) in degrees of a point `north_m`, `east_m` from home."""
    lat, lon = ned_to_geodetic_arrays(north_m, east_m, home_lat_deg, home_lon_deg, home_alt_m)
    return float(lat), float(lon)


def geodetic_to_ned(lat_deg: float, lon_deg: float, home_lat_deg: float, home_lon_deg: float,
                    home_alt_m: float = 0.0) -> tuple[float, float]:
    """(north, east) in metres of (lat, lon) from home."""
    n, e, _d = pymap3d.geodetic2ned(lat_deg, lon_deg, home_alt_m, home_lat_deg, home_lon_deg, home_alt_m)
    return float(n), float(e)


def ned_to_geodetic_arrays(north_m: Any, east_m: Any, home_lat_deg: float, home_lon_deg: float,
                           home_alt_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(lat, lon) arrays of points north/east of home, on the ellipsoid surface at the home's height."""
    n, e = np.asarray(north_m, dtype=float), np.asarray(east_m, dtype=float)
    down = (n ** 2 + e ** 2) / (2.0 * EARTH_RADIUS_M)  # the surface drops below the tangent plane
    lat, lon, _h = pymap3d.ned2geodetic(n, e, down, home_lat_deg, home_lon_deg, home_alt_m)
    return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)
