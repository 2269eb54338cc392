"""The bridge's time base, and what it does when that is lost: a mixin of `MavlinkBridge`.

Every stamp the autopilot sends is mapped through `kernel.timebase.TimeBase`. When the
mapping is dropped (the autopilot rebooted, lost its GPS time, or re-paired its clocks)
the bridge stops the attitude stream at once and forgets the plan and the telemetry of the
old boot: no state, no roll and no speed command is ever made through a stale time base,
and the agent's state goes stale rather than wrong. Until it is re-paired the link reports
the vehicle released (as for a pilot override: the agent stops planning, the team plans
without it) and not engaged, with the reason. The guided point is sent again at the next
plan, since a rebooted autopilot has forgotten it, and so are the stream intervals
(SET_MESSAGE_INTERVAL does not survive a reboot). GUIDED, without the roll stream, circles
its guided point, as on a safe loiter. Commanding resumes with the agent's first plan
after the time base is re-paired.

A rebooted ArduPlane comes back in its INITIAL_MODE. With `engage` (the operator let the
bridge select GUIDED at start) and a vehicle that was in GUIDED until the reboot, the
bridge selects GUIDED again, once per reboot; without it, the vehicle stays released
until someone selects GUIDED.
"""

from __future__ import annotations

import logging
import time
from typing import Any

from cloverleaf.agents.config import BridgeConfig
from cloverleaf.kernel.clock import MissionClock
from cloverleaf.kernel.timebase import TimeBase
from cloverleaf.protocol.mavlink.connection import M
from cloverleaf.protocol.mavlink.modes import GUIDED, mode_name

log = logging.getLogger(__name__)

REBOOT_MODE_WINDOW_S = 3.0  # a mode change this near a reboot is the reboot's, not a pilot's
STREAMS_QUIET_S = 3.0  # no ATTITUDE this long while the autopilot still beats: its streams were stopped


class TimeHandling:
    cfg: BridgeConfig
    clock: MissionClock
    mode: int | None
    _pos: Any
    _att: Any
    _held_at: tuple[float, float] | None
    _plan: Any
    _last_speed_cmd: tuple[float, float] | None
    link_lost: bool

    commands: Any  # agents.mavlink_commands.ConfirmedCommands

    def _command_long(self, cmd: int, p1: float = 0, p2: float = 0, p3: float = 0) -> None: ...

    def _init_time(self) -> None:
        self.timebase = TimeBase(self.cfg.time_source)
        self.boot = self.timebase.boot  # its UTC mapping (offset_s None: none now)
        self._lost_at: float | None = None  # (monotonic) when the time base was last dropped
        self._left_guided_at: float | None = None  # when the mode last went from GUIDED to another
        self._reengaged_for: float | None = None  # the loss a re-engagement answered
        self._streams_asked_at = -1e9
        self._rebooted = False  # the time base was lost to a restart, not yet re-paired
        self._attitude_at: float | None = None  # (monotonic) the last ATTITUDE received
        self.streams_quiet = False

    def _request_streams(self) -> None:
        """At start, and again after a reboot (an autopilot forgets SET_MESSAGE_INTERVAL)."""
        self._streams_asked_at = time.monotonic()
        self.commands.ask_streams(self.cfg.telemetry_hz)
        gimbal = getattr(self, "gimbal", None)  # (agents.bridge_pointing) its stream and ROI again at once
        if gimbal is not None:
            gimbal.forget()

    @property
    def time_valid(self) -> bool:
        return self.timebase.valid

    @property
    def time_lost(self) -> bool:
        """Dropped after a loss, not yet re-paired (not: never established yet)."""
        return not self.timebase.valid and self.timebase.lost_what is not None

    def _watch_streams(self, now: float) -> None:
        """The telemetry the bridge lives on stopped while heartbeats go on (a ground station's
        REQUEST_DATA_STREAM 0 on this port — ArduPilot's rates belong to the channel — or SRn_
        rates of 0): not engaged, said once, the streams asked for again every STREAMS_QUIET_S. Not
        released to the team: a lockstep simulator that waits for a slow agent is as quiet."""
        since = now - (self._attitude_at if self._attitude_at is not None else now)
        quiet = since > STREAMS_QUIET_S and not self.link_lost
        if quiet and now - self._streams_asked_at > STREAMS_QUIET_S:
            if not self.streams_quiet:
                log.warning("%s: no ATTITUDE for %.0f s while the autopilot beats: streams stopped? asking again",
                            self.cfg.vehicle_id, since)
                self._plan = None  # the agent replans once they are back
            self.streams_quiet = True
            self._request_streams()
        elif not quiet and self.streams_quiet:
            self.streams_quiet = False
            log.warning("%s: telemetry streams back", self.cfg.vehicle_id)

    def _mission_s(self, boot_ms: int, kind: str = "") -> float | None:
        if kind == "ATTITUDE":
            self._attitude_at = time.monotonic()
        host = time.time() if self.cfg.time_source == "host" else None
        t = self.timebase.mission_s(int(boot_ms), self.clock, host, kind)
        self._on_time_events()
        late = self.timebase.overdue(time.monotonic())
        if late is not None:
            hint = "; use --time-source host" if self.timebase.lost_what is None else ""
            log.warning("%s: %s message%s from system %d not stamped: %s%s", self.cfg.vehicle_id, late.kinds,
                        "" if late.count == 1 else "s", self.cfg.sysid, late.why, hint)
        return t

    def _on_system_time(self, msg: Any) -> None:
        self.timebase.system_time(int(msg.time_unix_usec), int(msg.time_boot_ms))
        self._on_time_events()

    def _on_time_events(self) -> None:
        vid = self.cfg.vehicle_id
        for ev in self.timebase.take_events():
            if ev.lost:
                self._pos = self._att = None  # the old boot's telemetry: never paired with the new
                self._plan = None  # planned from the old boot's state: the agent plans anew when it is back
                self._last_speed_cmd = None
                self._held_at = None  # a rebooted autopilot has forgotten its guided point
                if ev.restart:
                    self._lost_at = time.monotonic()
                log.warning("%s: autopilot %s: time base dropped, attitude stream stopped", vid, ev.what)
                if ev.restart:  # a reboot forgets SET_MESSAGE_INTERVAL; a clock re-pairing does not
                    self._rebooted = True
                    self._request_streams()
                self._reengage_after_reboot()
            elif ev.again:
                log.warning("%s: time base re-paired by %s: resuming", vid, ev.what)
                if self._rebooted and time.monotonic() - self._streams_asked_at > 1.0:  # those sent at the
                    self._request_streams()  # loss may have met an autopilot still booting
                self._rebooted = False
            else:
                log.info("%s: time base paired by %s", vid, ev.what)

    def _on_mode_changed(self, before: int | None, mode: int) -> None:
        """The mode changed: remember when GUIDED was left, in case a reboot did it."""
        if before == GUIDED and mode != GUIDED:
            self._left_guided_at = time.monotonic()
            self._reengage_after_reboot()

    def _reengage_after_reboot(self) -> None:
        """A reboot took the vehicle out of GUIDED (both within REBOOT_MODE_WINDOW_S): with
        `engage`, select GUIDED again, once for this reboot."""
        lost, left = self._lost_at, self._left_guided_at
        if not self.cfg.engage or lost is None or left is None or self._reengaged_for == lost:
            return
        if abs(lost - left) > REBOOT_MODE_WINDOW_S or self.mode == GUIDED:
            return
        self._reengaged_for = lost
        log.warning("%s: the autopilot came back from its reboot in %s: selecting GUIDED again (--engage)",
                    self.cfg.vehicle_id, mode_name(self.mode))
        self._command_long(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)

    def _time_note(self) -> str:
        """The time base's trouble and the streams', for the status note ("" if none)."""
        quiet = "no telemetry streams from the autopilot (asking again)" if self.streams_quiet else ""
        return "; ".join(n for n in (self.timebase.note(), quiet) if n)
