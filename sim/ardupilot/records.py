"""What a simulated vehicle's endpoint keeps for the run record: its counters and its
event log (mode changes, commands, who announced itself, reboots, link drops), and home."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field


@dataclass
class EndpointCounters:
    datagrams: int = 0
    bad_data: int = 0
    unexpected: int = 0
    commands: int = 0
    denied: int = 0
    unsupported: int = 0
    attitude_targets: int = 0
    mount_refused: int = 0  # mount commands not ACCEPTED (a vehicle with a gimbal only)


@dataclass
class Home:
    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass
class EndpointLog:
    modes: list[tuple[float, str, str]] = field(default_factory=list)  # (mission s, mode, "sys/comp")
    commands: list[tuple[float, str, str]] = field(default_factory=list)  # (mission s, command, "sys/comp")
    heartbeats: Counter[str] = field(default_factory=Counter)  # "sys/comp/TYPE" -> count
    reboots: list[tuple[float, float]] = field(default_factory=list)  # (mission s, GPS time gone for s)
    links: list[tuple[float, str, str]] = field(default_factory=list)  # (mission s, new/lost/back, "host:port")
