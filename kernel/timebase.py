"""A device's time base that knows when it is lost (pure: the caller passes its clocks in).

`kernel.clock.BootClock` maps a device's boot clock to UTC. A mapping held past a reboot
stamps everything afterwards by the old power-up: minutes wrong, for good. So the mapping
is dropped, and nothing is stamped through it, when:

- the boot clock steps back: a stamp more than `STEP_BACK_S` below the newest seen (a link
  reorders messages by milliseconds; a reboot steps back by the uptime);
- GPS time is lost: a SYSTEM_TIME without it (time_unix_usec = 0) after one with it.
  ArduPilot sends 0 only while its RTC has no source (GCS_Common.cpp `send_system_time`,
  AP_RTC.cpp `get_utc_and_local_usec`), which after a first GPS time means a restart;
- a SYSTEM_TIME pairs the clocks more than `PAIRING_TOLERANCE_S` away from the held pairing
  (an armed ArduPilot only slews its RTC, by at most 500 ppm: AP_RTC.cpp `set_utc_usec_at`).

Re-pairing: source "gps" at the next SYSTEM_TIME with GPS time (at once, for the one that
disagreed); source "host" restarts the smallest-offset rule with the first stamp after the
reboot. Each drop and each pairing is a `TimeEvent` for the caller to log; stamps that
could not be mapped are counted, and `overdue` says so once per interval.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from cloverleaf.kernel.clock import BootClock, MissionClock

STEP_BACK_S = 1.0  # a stamp this far below the newest one is a new boot
PAIRING_TOLERANCE_S = 0.25  # a SYSTEM_TIME this far off the held pairing replaces it
WARN_AFTER_S = 3.0  # first warning of stamps that cannot be mapped, after this long
WARN_EVERY_S = 10.0  # and then once per this long while it lasts


@dataclass(frozen=True)
class TimeEvent:
    lost: bool  # True: the mapping was dropped; False: it was (re-)established
    what: str  # for the log: "rebooted (boot clock stepped back 412.3 s)", "SYSTEM_TIME"
    again: bool = False  # a pairing after a loss (not the first one)
    restart: bool = False  # a loss that means the device restarted (its settings are forgotten)


@dataclass(frozen=True)
class Unstamped:
    count: int
    kinds: str  # "40 FOLLOW_TARGET" or "30 ATTITUDE, 12 GLOBAL_POSITION_INT"
    why: str


class TimeBase:
    def __init__(self, source: str) -> None:
        self.source = source  # "gps" (SYSTEM_TIME) or "host" (the host clock at receipt)
        self.boot = BootClock()
        self.newest_ms: int | None = None
        self._boot_first_ms: int | None = None  # the first stamp after the last reboot seen, until re-paired
        self.system_times = 0  # SYSTEM_TIME messages seen
        self.had_gps = False  # since the last loss
        self.lost_what: str | None = None  # why the mapping is down, after a loss
        self.losses = 0
        self._events: list[TimeEvent] = []
        self._unstamped: Counter[str] = Counter()
        self._since: float | None = None  # when the unreported unstamped messages began
        self._warned = False

    @property
    def valid(self) -> bool:
        return self.boot.offset_s is not None

    def take_events(self) -> list[TimeEvent]:
        out, self._events = self._events, []
        return out

    # -- what arrives -----------------------------------------------------------------
    def system_time(self, unix_usec: int, boot_ms: int) -> None:
        self.system_times += 1
        self._boot_stamp(boot_ms)
        if self.source != "gps":
            return
        if unix_usec <= 0:
            if self.had_gps:
                self._lose("lost its GPS time (SYSTEM_TIME without it)", restart=True)
            return
        off = self.boot.disagreement_s(unix_usec, boot_ms)
        if self.valid and abs(off) > PAIRING_TOLERANCE_S:
            self._lose(f"changed its clock pairing (SYSTEM_TIME {off:+.2f} s off the held one)")
        was = self.valid
        self.boot.gps(unix_usec, boot_ms)
        self.had_gps = True
        if not was:
            self._paired("SYSTEM_TIME")

    def unix_s(self, boot_ms: int, host_unix_s: float | None = None, kind: str = "") -> float | None:
        """UTC of a stamp (None while there is no mapping; counted under `kind`);
        `host_unix_s`, the host's clock at receipt, feeds the host mapping."""
        self._boot_stamp(boot_ms)
        if self.source == "host" and host_unix_s is not None:
            was = self.valid
            self.boot.host(boot_ms, host_unix_s)
            if not was:
                self._paired("the host clock")
        unix = self.boot.unix_s(boot_ms)
        if unix is None:
            self._unstamped[kind or "message"] += 1
        return unix

    def mission_s(self, boot_ms: int, clock: MissionClock, host_unix_s: float | None = None,
                  kind: str = "") -> float | None:
        unix = self.unix_s(boot_ms, host_unix_s, kind)
        return None if unix is None else clock.mission_s(unix)

    # -- what to tell -----------------------------------------------------------------
    def why_unstamped(self) -> str:
        if self.source == "host":
            return "no stamp yet"
        if self.lost_what is not None:
            return f"no GPS time since it {self.lost_what}"
        if self.system_times == 0:
            return "no SYSTEM_TIME from that system"
        return "its SYSTEM_TIME carries no GPS time (no GPS fix yet?)"

    def overdue(self, now_s: float) -> Unstamped | None:
        """The stamps not mapped since the last report, once they have gone on for
        WARN_AFTER_S (WARN_EVERY_S after the last report, or after a loss already logged)."""
        if not self._unstamped:
            return None
        if self._since is None:
            self._since = now_s
        if now_s - self._since < (WARN_EVERY_S if self._warned else WARN_AFTER_S):
            return None
        counts = sorted(self._unstamped.items(), key=lambda kn: (-kn[1], kn[0]))  # most first
        out = Unstamped(sum(self._unstamped.values()), ", ".join(f"{n} {k}" for k, n in counts), self.why_unstamped())
        self._unstamped.clear()
        self._since, self._warned = now_s, True
        return out

    def note(self) -> str:
        """For a status note: what is wrong with the time base ("" when nothing is)."""
        if self.valid:
            return ""
        if self.lost_what is not None:
            waiting = "SYSTEM_TIME with GPS time" if self.source == "gps" else "a stamp"
            return f"time base dropped: it {self.lost_what}; waiting for {waiting}"
        return f"no time base yet: {self.why_unstamped()}"

    # -- rules ------------------------------------------------------------------------
    def _boot_stamp(self, boot_ms: int) -> None:
        newest = self.newest_ms
        if newest is not None and boot_ms < newest - STEP_BACK_S * 1000.0:
            # while already down after a reboot, a step back to within a second of the new boot's
            # first stamp is another reboot; one above that follows a late stamp of the old boot
            again = self._boot_first_ms is not None and boot_ms < self._boot_first_ms + STEP_BACK_S * 1000.0
            self.newest_ms = boot_ms
            if self.valid or self._boot_first_ms is None or again:
                self._boot_first_ms = boot_ms
                self._lose(f"rebooted (boot clock stepped back {(newest - boot_ms) / 1000.0:.1f} s)", restart=True)
            return
        self.newest_ms = boot_ms if newest is None else max(newest, boot_ms)

    def _lose(self, what: str, restart: bool = False) -> None:
        self.had_gps = False  # a new power-up has no GPS time until it says so
        if not self.valid:  # nothing to drop (never established, or already dropped)
            if self.losses:
                self.lost_what = what
                if restart:  # rebooted again before it was re-paired: it has forgotten its settings again
                    self._events.append(TimeEvent(True, what, restart=True))
            return
        self.boot.offset_s = None
        self.lost_what, self.losses = what, self.losses + 1
        self._events.append(TimeEvent(True, what, restart=restart))
        self._warned = True  # the loss is logged: the reminder comes WARN_EVERY_S later
        self._unstamped.clear()
        self._since = None

    def _paired(self, by: str) -> None:
        self._boot_first_ms = None
        self._events.append(TimeEvent(False, by, again=self.losses > 0))
        self.lost_what = None
        self._unstamped.clear()
        self._since, self._warned = None, False
