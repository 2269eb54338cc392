"""The team's one time base: mission time is UTC less the mission's start (pure functions).

Every aircraft and target source stamps in its own clock (an autopilot's `time_boot_ms`
counts from its own power-up). They meet only through UTC: an autopilot's SYSTEM_TIME
pairs its boot clock with GPS time, and a host disciplined by NTP/chrony/PTP reads UTC
directly. The mission's start (UTC) is set once, for the whole team (`--mission-start`
or `start_utc` in the mission file). Mission times are rounded to the millisecond, the
resolution MAVLink stamps have, so the same instant reads the same on every host.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime

CLOCKS = ("lockstep", "realtime")  # a mission clock: the simulator's steps, or the wall clock
TIME_SOURCES = ("gps", "host")  # where a process reads UTC: the autopilot's SYSTEM_TIME, or its host's clock
CLOCK_TOLERANCE_S = 0.5  # peers whose clocks disagree by more than this are reported


def parse_utc(text: str) -> float:
    """Unix seconds from '1765915200', '1765915200.5' or ISO 8601 ('2026-12-16T20:00:00Z')."""
    try:
        return float(text)
    except ValueError:
        pass
    try:
        when = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise ValueError(f"not a UTC time: {text!r} (unix seconds or ISO 8601, e.g. 2026-12-16T20:00:00Z)") from None
    if when.tzinfo is None:
        raise ValueError(f"{text!r} has no time zone: write it in UTC with a trailing Z")
    return when.timestamp()


def format_utc(unix_s: float) -> str:
    return datetime.fromtimestamp(unix_s, UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def round_ms(t_s: float) -> float:
    return round(t_s * 1000.0) / 1000.0


@dataclass(frozen=True)
class MissionClock:
    start_unix_s: float

    def mission_s(self, unix_s: float) -> float:
        return round_ms(unix_s - self.start_unix_s)

    def unix_s(self, mission_s: float) -> float:
        return self.start_unix_s + mission_s


class BootClock:
    """One device's boot clock mapped to UTC.

    `gps(unix_usec, boot_ms)`: from SYSTEM_TIME (exact pairing, both stamped together).
    `host(boot_ms, host_unix_s)`: from the host's clock at receipt; the smallest offset
    seen is kept, since transport only ever delays a message."""

    def __init__(self) -> None:
        self.offset_s: float | None = None  # unix - boot
        self.source = ""

    def gps(self, unix_usec: int, boot_ms: int) -> None:
        if unix_usec <= 0:  # no GPS time yet
            return
        self.offset_s, self.source = unix_usec / 1e6 - boot_ms / 1000.0, "gps"

    def host(self, boot_ms: int, host_unix_s: float) -> None:
        off = host_unix_s - boot_ms / 1000.0
        if self.source != "host" or self.offset_s is None or off < self.offset_s:
            self.offset_s, self.source = off, "host"

    def unix_s(self, boot_ms: int) -> float | None:
        return None if self.offset_s is None else self.offset_s + boot_ms / 1000.0

    def mission_s(self, boot_ms: int, clock: MissionClock, host_unix_s: float | None = None) -> float | None:
        """Mission time of a stamp (None before any mapping); `host_unix_s`, the host's
        clock at receipt, first feeds the host mapping."""
        if host_unix_s is not None:
            self.host(boot_ms, host_unix_s)
        unix = self.unix_s(boot_ms)
        return None if unix is None else clock.mission_s(unix)

    def disagreement_s(self, unix_usec: int, boot_ms: int) -> float:
        """How far a SYSTEM_TIME pair is from this mapping (0 if there is none yet)."""
        if self.offset_s is None or unix_usec <= 0:
            return 0.0
        return (unix_usec / 1e6 - boot_ms / 1000.0) - self.offset_s

