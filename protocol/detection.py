"""The detection schema: what an image detector (or any outside tracker) publishes for
`cloverleaf target --detections` to turn into target fixes.

One JSON object per detection, UTF-8, on `cloverleaf/<mission>/detection/<target>`:

    {"t_unix": 1797000012.25,        # when the image was taken, UTC seconds (required)
     "lat_deg": 40.79412, "lon_deg": -77.85987,   # WGS-84 (required)
     "sigma_m": 8.0,                 # 1-sigma horizontal error, m (optional, default 10)
     "vel_north_m_s": 0.0, "vel_east_m_s": 7.9,   # optional, both or neither
     "vel_sigma_m_s": 1.0}           # optional, default 2

JSON so that a detector in any language can publish it with a Zenoh client and no
cloverleaf code. Anything else is a `ProtocolError` saying what is wrong.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from cloverleaf.protocol.codec import ProtocolError

MAX_BYTES = 4096


@dataclass(frozen=True)
class Detection:
    t_unix: float
    lat_deg: float
    lon_deg: float
    sigma_m: float = 10.0
    vel_ne_m_s: tuple[float, float] | None = None
    vel_sigma_m_s: float = 2.0


def _number(obj: dict[str, object], key: str, default: float | None = None) -> float:
    v = obj.get(key, default)
    if v is None:
        raise ProtocolError(f"detection needs {key!r}")
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ProtocolError(f"detection {key!r} must be a finite number, got {v!r}")
    return float(v)


def decode_detection(data: bytes) -> Detection:
    if len(data) > MAX_BYTES:
        raise ProtocolError(f"detection of {len(data)} bytes exceeds {MAX_BYTES}")
    try:
        obj = json.loads(bytes(data).decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise ProtocolError(f"detection is not UTF-8 JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise ProtocolError("detection must be a JSON object")
    known = {"t_unix", "lat_deg", "lon_deg", "sigma_m", "vel_north_m_s", "vel_east_m_s", "vel_sigma_m_s"}
    extra = set(obj) - known
    if extra:
        raise ProtocolError(f"detection has unknown field(s) {sorted(extra)}")
    lat, lon = _number(obj, "lat_deg"), _number(obj, "lon_deg")
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise ProtocolError(f"detection position ({lat}, {lon}) is not a latitude/longitude")
    sigma = _number(obj, "sigma_m", 10.0)
    if sigma <= 0:
        raise ProtocolError("detection sigma_m must be positive")
    has_vn, has_ve = "vel_north_m_s" in obj, "vel_east_m_s" in obj
    if has_vn != has_ve:
        raise ProtocolError("detection velocity needs both vel_north_m_s and vel_east_m_s")
    vel = (_number(obj, "vel_north_m_s"), _number(obj, "vel_east_m_s")) if has_vn else None
    return Detection(_number(obj, "t_unix"), lat, lon, sigma, vel, _number(obj, "vel_sigma_m_s", 2.0))
