"""A run on the map: GeoJSON (RFC 7946) and KML with WGS-84 coordinates from the home.

GeoJSON: one FeatureCollection of LineStrings (each vehicle's path, its first plan, each
target's track; properties `kind`, `vehicle`/`target`, `t_s` per vertex) and Polygons
(camera footprints at the marks of the paper figure, every 10 s, a gimbal's where it
pointed; property `t_s`).
Coordinates are [longitude, latitude, altitude] in RFC 7946 order (altitude: the home's
plus the height flown). KML (`simplekml`): a time-stamped `gx:Track` per vehicle and per
target, so Google Earth's time slider replays the run, and the footprints as placemarks
with their time.
"""

from __future__ import annotations

from datetime import UTC, datetime
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np

from cloverleaf.kernel.extras import missing_extra
from cloverleaf.kernel.geodesy import ned_to_geodetic_arrays
from cloverleaf.sim.reporting.metrics import footprint_at
from cloverleaf.sim.reporting.plot import mark_indices
from cloverleaf.sim.reporting.record import RunRecord

MARK_EVERY_S = 10.0


def _lonlat(rec: RunRecord, north: np.ndarray, east: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = rec.scenario
    lat, lon = ned_to_geodetic_arrays(north, east, s.home_lat_deg, s.home_lon_deg, s.home_alt_m)
    return lon, lat


def _line(lon: np.ndarray, lat: np.ndarray, alt: np.ndarray | float) -> list[list[float]]:
    alts = np.broadcast_to(np.asarray(alt, dtype=float), lon.shape)
    return [[round(float(a), 8), round(float(b), 8), round(float(c), 2)]
            for a, b, c in zip(lon, lat, alts, strict=True)]


def run_geojson(rec: RunRecord) -> dict[str, Any]:
    s, feats = rec.scenario, []
    t = [round(float(x), 3) for x in rec.t_s]
    for vid, tr in rec.tracks.items():
        height = tr.height_m if tr.height_m is not None else np.full(tr.t_s.shape, tr.alt_m)
        lon, lat = _lonlat(rec, tr.states[0], tr.states[1])
        feats.append({"type": "Feature", "properties": {"kind": "path", "vehicle": vid, "t_s": t},
                      "geometry": {"type": "LineString", "coordinates": _line(lon, lat, s.home_alt_m + height)}})
        plan = rec.first_plans.get(vid)
        if plan is not None:
            lon, lat = _lonlat(rec, plan.states[:, 0], plan.states[:, 1])
            feats.append({"type": "Feature", "properties": {"kind": "first_plan", "vehicle": vid,
                                                            "t_s": [round(float(x), 3) for x in plan.t_s]},
                          "geometry": {"type": "LineString",
                                       "coordinates": _line(lon, lat, s.home_alt_m + plan.alt_m)}})
        for k in mark_indices(rec, MARK_EVERY_S):
            fp = footprint_at(tr, int(k))
            lon, lat = _lonlat(rec, fp[:, 0], fp[:, 1])
            ring = _line(lon, lat, s.home_alt_m)
            ring.append(ring[0])  # a closed ring; corners go counter-clockwise
            if _signed_area(ring) < 0:
                ring.reverse()
            feats.append({"type": "Feature", "properties": {"kind": "footprint", "vehicle": vid,
                                                            "t_s": round(float(rec.t_s[k]), 3)},
                          "geometry": {"type": "Polygon", "coordinates": [ring]}})
    for j, spec in enumerate(s.targets):
        lon, lat = _lonlat(rec, rec.target_ne[j][0], rec.target_ne[j][1])
        feats.append({"type": "Feature", "properties": {"kind": "target", "target": spec.id, "t_s": t},
                      "geometry": {"type": "LineString", "coordinates": _line(lon, lat, s.home_alt_m)}})
    return {"type": "FeatureCollection", "name": s.name, "features": feats}


def _signed_area(ring: list[list[float]]) -> float:
    return 0.5 * sum(a[0] * b[1] - b[0] * a[1] for a, b in pairwise(ring))


def write_kml(rec: RunRecord, path: str | Path) -> None:
    try:
        import simplekml  # deferred: only reports need it
    except ImportError as exc:
        raise missing_extra("simplekml", "the report's KML") from exc

    s = rec.scenario
    start = s.start_unix_s if s.start_unix_s is not None else 0.0  # no start_utc: times from the Unix epoch

    def when(t_s: float) -> str:
        return datetime.fromtimestamp(start + t_s, tz=UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")

    kml = simplekml.Kml(name=f"cloverleaf {s.name}")
    times = [when(float(x)) for x in rec.t_s]
    for vid, tr in rec.tracks.items():
        height = tr.height_m if tr.height_m is not None else np.full(tr.t_s.shape, tr.alt_m)
        lon, lat = _lonlat(rec, tr.states[0], tr.states[1])
        trk = kml.newgxtrack(name=vid, altitudemode=simplekml.AltitudeMode.absolute)
        trk.newwhen(times)
        trk.newgxcoord(list(zip(lon.tolist(), lat.tolist(), (s.home_alt_m + height).tolist(), strict=True)))
        for k in mark_indices(rec, MARK_EVERY_S):
            fp = footprint_at(tr, int(k))
            flon, flat = _lonlat(rec, fp[:, 0], fp[:, 1])
            pol = kml.newpolygon(name=f"{vid} footprint t={rec.t_s[k]:.0f} s",
                                 outerboundaryis=[*zip(flon.tolist(), flat.tolist(), strict=True),
                                                  (float(flon[0]), float(flat[0]))])
            pol.timestamp.when = times[k]
    for j, spec in enumerate(s.targets):
        lon, lat = _lonlat(rec, rec.target_ne[j][0], rec.target_ne[j][1])
        trk = kml.newgxtrack(name=spec.id, altitudemode=simplekml.AltitudeMode.clamptoground)
        trk.newwhen(times)
        trk.newgxcoord(list(zip(lon.tolist(), lat.tolist(), [s.home_alt_m] * lon.size, strict=True)))
    kml.save(str(path))
