"""The one wire codec: versioned msgpack, validated on the way in.

    encode(msg) -> bytes          decode(bytes) -> msg

Layout: a msgpack map {"v": version, "type": name, "sender", "seq", "t_s", ...fields}.
Arrays travel as lists of floats. `decode` rejects — with `ProtocolError`, and nothing
else — anything that is not exactly a known message: wrong version or type, missing or
extra fields, wrong types, wrong array shapes, NaN or infinity. Version 1 is current;
golden files under tests/golden/ keep it decodable.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import fields
from typing import Any

import msgpack
import numpy as np

from cloverleaf.kernel.gimbal import Gimbal
from cloverleaf.kernel.models import Camera
from cloverleaf.protocol.messages import AGENT_STATES, Message, PlanMsg, StateMsg, StatusMsg, TargetMsg, TickMsg

VERSION = 1
SUPPORTED_VERSIONS = (1,)
MAX_MESSAGE_BYTES = 1 << 20
MAX_NODES = 1000
MAX_TEXT = 256


class ProtocolError(ValueError):
    """A message could not be decoded; the text says what is wrong with it."""


TYPES: dict[str, type] = {"plan": PlanMsg, "state": StateMsg, "target": TargetMsg, "tick": TickMsg, "status": StatusMsg}
NAMES = {cls: name for name, cls in TYPES.items()}


# ---------------------------------------------------------------------------- encode


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.astype(float).tolist()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def encode(msg: Message) -> bytes:
    name = NAMES.get(type(msg))
    if name is None:
        raise ProtocolError(f"cannot encode {type(msg).__name__}: not a protocol message")
    body: dict[str, Any] = {"v": VERSION, "type": name}
    for f in fields(msg):
        body[f.name] = _plain(getattr(msg, f.name))
    packed: bytes = msgpack.packb(body, use_bin_type=True)
    return packed


# ---------------------------------------------------------------------------- decode


def _finite(name: str, x: float) -> float:
    if not math.isfinite(x):
        raise ProtocolError(f"field {name!r} is not finite: {x!r}")
    return x


def _float(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ProtocolError(f"field {name!r} must be a number, got {type(v).__name__}")
    return _finite(name, float(v))


def _int(name: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ProtocolError(f"field {name!r} must be an integer, got {type(v).__name__}")
    if not 0 <= v < 1 << 62:
        raise ProtocolError(f"field {name!r} out of range: {v}")
    return v


def _bool(name: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise ProtocolError(f"field {name!r} must be a boolean, got {type(v).__name__}")
    return v


def _text(name: str, v: Any) -> str:
    if not isinstance(v, str):
        raise ProtocolError(f"field {name!r} must be a string, got {type(v).__name__}")
    if len(v) > MAX_TEXT:
        raise ProtocolError(f"field {name!r} longer than {MAX_TEXT} characters")
    return str(v)


def _ident(name: str, v: Any) -> str:
    text = _text(name, v)
    if not text or not all(c.isalnum() or c in "_-" for c in text):
        raise ProtocolError(f"field {name!r} must be a non-empty identifier [A-Za-z0-9_-], got {text!r}")
    return text


def _array(name: str, v: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    if not isinstance(v, list):
        raise ProtocolError(f"field {name!r} must be an array, got {type(v).__name__}")
    try:
        arr = np.array(v, dtype=float)
    except (TypeError, ValueError):
        raise ProtocolError(f"field {name!r} is not a numeric array of shape {shape}") from None
    if arr.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, arr.shape, strict=True)):
        raise ProtocolError(f"field {name!r} has shape {arr.shape}, expected {shape}")
    if any(isinstance(x, bool) for x in np.ravel(np.array(v, dtype=object))):
        raise ProtocolError(f"field {name!r} contains booleans")
    if not np.all(np.isfinite(arr)):
        raise ProtocolError(f"field {name!r} contains NaN or infinity")
    return arr


def _camera(name: str, v: Any) -> tuple[float, ...]:
    """Camera.pack(); messages from before the planner's pitch (3 numbers) mean pitch 0."""
    a = _array(name, v, (None,))
    if len(a) == Camera.size() - 1:
        a = np.append(a, 0.0)
    if len(a) != Camera.size():
        raise ProtocolError(f"field {name!r} has {len(a)} numbers, expected {Camera.size()}")
    return tuple(float(x) for x in a)


def _gimbal(name: str, v: Any) -> tuple[float, ...]:
    """Gimbal.pack() or empty (a fixed camera); limits a gimbal can have (kernel.scenario_tables)."""
    a = _array(name, v, (None,))
    if len(a) == 0:
        return ()
    if len(a) != Gimbal.size():
        raise ProtocolError(f"field {name!r} has {len(a)} numbers, expected 0 or {Gimbal.size()}")
    g = Gimbal.unpack([float(x) for x in a])
    if not (0.0 <= g.tilt_max_rad <= math.pi / 2 and -math.pi <= g.pan_min_rad < g.pan_max_rad <= math.pi
            and g.rate_max_rad_s > 0 and g.gsd_max_m > 0):
        raise ProtocolError(f"field {name!r} is not a gimbal's limits: {g}")
    return g.pack()


def _aim(name: str, v: Any) -> tuple[float, ...]:
    a = _array(name, v, (None,))
    if len(a) not in (0, 4):
        raise ProtocolError(f"field {name!r} has {len(a)} numbers, expected 0 or 4 (N, E, vN, vE)")
    return tuple(float(x) for x in a)


def _pair(name: str, v: Any) -> tuple[float, float]:
    a = _array(name, v, (2,))
    return float(a[0]), float(a[1])


Check = Callable[[str, Any], Any]

SCHEMA: dict[str, dict[str, Check]] = {
    "plan": {
        "cycle": _int, "round": _int,
        "t_nodes_s": lambda n, v: _array(n, v, (None,)),
        "states": lambda n, v: _array(n, v, (None, 4)),
        "controls": lambda n, v: _array(n, v, (None, 2)),
        "wind_ne_m_s": _pair, "alt_m": _float,
        "camera": lambda n, v: _camera(n, v),
        "fallback": _bool,
    },
    "state": {
        "vehicle": _ident, "state": lambda n, v: _array(n, v, (4,)), "bank_rad": _float, "wind_ne_m_s": _pair,
    },
    "target": {"target": _ident, "pos_ne_m": _pair, "vel_ne_m_s": _pair},
    "tick": {"cycle": _int, "final": _bool},
    "status": {
        "state": _text, "replans": _int, "failed_solves": _int, "fallbacks": _int, "dropped_messages": _int,
        "late_peer_plans": _int, "solve_ms": lambda n, v: _array(n, v, (None,)),
        "iterations": lambda n, v: _array(n, v, (None,)), "note": _text,
    },
}
def _events(name: str, v: Any) -> tuple[tuple[str, bool, float, float], ...]:
    if not isinstance(v, list) or len(v) > 1000:
        raise ProtocolError(f"field {name!r} must be a list of at most 1000 events")
    out = []
    for e in v:
        if not isinstance(e, list) or len(e) != 4:
            raise ProtocolError(f"field {name!r}: each event is [agent, alive, t_s, wall_s]")
        out.append((_ident(name, e[0]), _bool(name, e[1]), _float(name, e[2]), _float(name, e[3])))
    return tuple(out)


def _estimates(name: str, v: Any) -> tuple[tuple[str, tuple[float, float, float, float]], ...]:
    if not isinstance(v, list) or len(v) > 64:
        raise ProtocolError(f"field {name!r} must be a list of at most 64 [target, [N, E, vN, vE]]")
    out = []
    for e in v:
        if not isinstance(e, list) or len(e) != 2:
            raise ProtocolError(f"field {name!r}: each estimate is [target, [N, E, vN, vE]]")
        a = _array(name, e[1], (4,))
        out.append((_ident(name, e[0]), (float(a[0]), float(a[1]), float(a[2]), float(a[3]))))
    return tuple(out)


def _estimate_cov(name: str, v: Any) -> tuple[tuple[str, tuple[float, float, float]], ...]:
    if not isinstance(v, list) or len(v) > 64:
        raise ProtocolError(f"field {name!r} must be a list of at most 64 [target, [P_NN, P_NE, P_EE]]")
    out = []
    for e in v:
        if not isinstance(e, list) or len(e) != 2:
            raise ProtocolError(f"field {name!r}: each entry is [target, [P_NN, P_NE, P_EE]]")
        a = _array(name, e[1], (3,))
        out.append((_ident(name, e[0]), (float(a[0]), float(a[1]), float(a[2]))))
    return tuple(out)


def _refused(name: str, v: Any) -> tuple[tuple[str, int], ...]:
    if not isinstance(v, list) or len(v) > 64:
        raise ProtocolError(f"field {name!r} must be a list of at most 64 [reason, count]")
    out = []
    for e in v:
        if not isinstance(e, list) or len(e) != 2:
            raise ProtocolError(f"field {name!r}: each entry is [reason, count]")
        out.append((_text(name, e[0]), _int(name, e[1])))
    return tuple(out)


HEADER: dict[str, Check] = {"sender": _ident, "seq": _int, "t_s": _float}
# Fields added after version 1 was first published: absent in old messages, so optional.
OPTIONAL: dict[str, dict[str, Check]] = {"status": {"events": _events, "safe_loiters": _int, "unconverged": _int,
                                                     "refused": _refused, "commands": _refused},
                                          "plan": {"sent_unix_s": _float, "estimates": _estimates,
                                                   "estimate_cov": _estimate_cov, "gimbal": _gimbal, "aim": _aim},
                                          "target": {"sigma_m": _float, "vel_sigma_m_s": _float},
                                          "tick": {"fixes": _int}}


def _semantic(name: str, values: dict[str, Any]) -> None:
    """Cross-field rules a well-formed message must also satisfy."""
    if name == "plan":
        n = len(values["t_nodes_s"])
        if not 2 <= n <= MAX_NODES:
            raise ProtocolError(f"plan has {n} nodes, expected 2..{MAX_NODES}")
        if values["states"].shape[0] != n or values["controls"].shape[0] != n:
            raise ProtocolError("plan arrays disagree on the number of nodes")
        if np.any(np.diff(values["t_nodes_s"]) <= 0):
            raise ProtocolError("plan node times must increase")
        if values["alt_m"] <= 0 or min(values["camera"][:3]) <= 0:
            raise ProtocolError("plan altitude and camera parameters must be positive")
        if np.any(values["states"][:, 2] <= 0):
            raise ProtocolError("plan airspeeds must be positive")
    if name == "target" and values.get("sigma_m", 0.0) < 0:
        raise ProtocolError("target sigma_m must not be negative")
    if name == "state" and values["state"][2] <= 0:
        raise ProtocolError("state airspeed must be positive")
    if name == "status" and values["state"] not in AGENT_STATES:
        raise ProtocolError(f"status state must be one of {AGENT_STATES}, got {values['state']!r}")


def decode(data: bytes) -> Message:
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ProtocolError(f"expected bytes, got {type(data).__name__}")
    if len(data) > MAX_MESSAGE_BYTES:
        raise ProtocolError(f"message of {len(data)} bytes exceeds {MAX_MESSAGE_BYTES}")
    try:
        raw = msgpack.unpackb(bytes(data), raw=False, strict_map_key=True, max_bin_len=0, max_ext_len=0)
    except Exception as exc:  # msgpack raises several types for malformed input
        raise ProtocolError(f"not a msgpack message: {type(exc).__name__}: {exc}") from None
    if not isinstance(raw, dict):
        raise ProtocolError(f"message must be a map, got {type(raw).__name__}")
    version = raw.get("v")
    if version not in SUPPORTED_VERSIONS or isinstance(version, bool):
        raise ProtocolError(f"unsupported protocol version {version!r} (supported: {SUPPORTED_VERSIONS})")
    name = raw.get("type")
    if not isinstance(name, str) or name not in SCHEMA:
        raise ProtocolError(f"unknown message type {name!r}")
    spec = {**HEADER, **SCHEMA[name]}
    optional = OPTIONAL.get(name, {})
    keys = set(raw) - {"v", "type"}
    missing, extra = set(spec) - keys, keys - set(spec) - set(optional)
    if missing:
        raise ProtocolError(f"{name} message is missing field(s) {sorted(missing)}")
    if extra:
        raise ProtocolError(f"{name} message has unknown field(s) {sorted(map(str, extra))}")
    values = {k: check(k, raw[k]) for k, check in spec.items()}
    values.update({k: check(k, raw[k]) for k, check in optional.items() if k in raw})
    _semantic(name, values)
    msg: Message = TYPES[name](**values)
    return msg
