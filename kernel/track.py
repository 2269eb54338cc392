"""Target track files: a path in time, latitude and longitude, as CSV or GeoJSON.

CSV: a header naming a time column (`t_s`: mission seconds; or `utc`: ISO 8601 or unix
seconds) and `lat_deg`, `lon_deg`. GeoJSON (RFC 7946): a FeatureCollection of Points,
each with a `t_s` or `utc` property, or one LineString Feature whose `t_s` or `utc`
property lists a time per coordinate ([lon, lat], as RFC 7946 orders them). Times must
increase. Positions become NED about the scenario's home (WGS-84). Between fixes the
path is linear; before the first and after the last it stands still.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cloverleaf.kernel.clock import MissionClock, parse_utc
from cloverleaf.kernel.file_limits import TRACK_MAX_BYTES, read_limited
from cloverleaf.kernel.geodesy import geodetic_to_ned
from cloverleaf.kernel.tables import ScenarioError


@dataclass(frozen=True)
class TrackPath:
    t_s: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray

    def position(self, t_s: float) -> tuple[float, float]:
        return float(np.interp(t_s, self.t_s, self.north_m)), float(np.interp(t_s, self.t_s, self.east_m))

    def velocity(self, t_s: float) -> tuple[float, float]:
        if len(self.t_s) < 2 or t_s < self.t_s[0] or t_s >= self.t_s[-1]:
            return 0.0, 0.0
        k = int(np.searchsorted(self.t_s, t_s, side="right")) - 1
        dt = float(self.t_s[k + 1] - self.t_s[k])
        return (float(self.north_m[k + 1] - self.north_m[k]) / dt, float(self.east_m[k + 1] - self.east_m[k]) / dt)


def _time(value: Any, column: str, clock: MissionClock | None, where: str) -> float:
    if column == "t_s":
        return float(value)
    if clock is None:
        raise ScenarioError(f"{where}: times are UTC but the mission has no start time (set start_utc or "
                            "--mission-start), or give mission seconds in a t_s column")
    return clock.mission_s(parse_utc(str(value)))


def _rows_csv(path: Path) -> tuple[str, list[tuple[Any, float, float]]]:
    text = read_limited(path, TRACK_MAX_BYTES, "track file").decode("utf-8")
    with io.StringIO(text, newline="") as fh:
        reader = csv.DictReader(fh)
        names = reader.fieldnames or []
        column = "t_s" if "t_s" in names else "utc" if "utc" in names else ""
        if not column or "lat_deg" not in names or "lon_deg" not in names:
            raise ScenarioError(f"{path}: the CSV header must name t_s (or utc), lat_deg and lon_deg; got {names}")
        return column, [(r[column], float(r["lat_deg"]), float(r["lon_deg"])) for r in reader]


def _rows_geojson(path: Path) -> tuple[str, list[tuple[Any, float, float]]]:
    doc = json.loads(read_limited(path, TRACK_MAX_BYTES, "track file").decode("utf-8"))
    feats = doc.get("features", [doc]) if isinstance(doc, dict) else []
    rows: list[tuple[Any, float, float]] = []
    column = ""
    for f in feats:
        geom, props = f.get("geometry") or {}, f.get("properties") or {}
        column = "t_s" if "t_s" in props else "utc" if "utc" in props else ""
        if not column:
            raise ScenarioError(f"{path}: each feature needs a t_s or utc property")
        if geom.get("type") == "Point":
            lon, lat = geom["coordinates"][:2]
            rows.append((props[column], float(lat), float(lon)))
        elif geom.get("type") == "LineString":
            times = props[column]
            if len(times) != len(geom["coordinates"]):
                raise ScenarioError(f"{path}: {len(times)} times for {len(geom['coordinates'])} coordinates")
            rows += [(t, float(c[1]), float(c[0])) for t, c in zip(times, geom["coordinates"], strict=True)]
        else:
            raise ScenarioError(f"{path}: geometry must be Point or LineString, got {geom.get('type')!r}")
    return column, rows


def load_track(path: str | Path, home_lat_deg: float, home_lon_deg: float,
               clock: MissionClock | None = None) -> TrackPath:
    """The track in `path` (CSV or GeoJSON by suffix); any problem is a ScenarioError."""
    path = Path(path)
    try:
        column, rows = (_rows_geojson if path.suffix.lower() in (".geojson", ".json") else _rows_csv)(path)
        t = np.array([_time(r[0], column, clock, str(path)) for r in rows], dtype=float)
        ne = np.array([geodetic_to_ned(lat, lon, home_lat_deg, home_lon_deg) for _, lat, lon in rows]).reshape(-1, 2)
    except ScenarioError:
        raise
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such track file") from None
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError, RecursionError) as exc:
        raise ScenarioError(f"{path}: not a readable track: {type(exc).__name__}: {exc}") from None
    if len(t) == 0:
        raise ScenarioError(f"{path}: the track has no points")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ScenarioError(f"{path}: track times must be finite and increase")
    return TrackPath(t, ne[:, 0], ne[:, 1])
