"""Confirmed commands: every command the bridge sends that has a COMMAND_ACK is tracked by
command id until its ACK comes, or until it times out.

ArduPilot answers each COMMAND_LONG / COMMAND_INT with one COMMAND_ACK on the channel it
came from (`GCS_MAVLINK::handle_command_long` and `handle_command_int` in
libraries/GCS_MAVLink/GCS_Common.cpp), its MAVLink2 target_system/target_component set to
the sender; SET_ATTITUDE_TARGET has none. A refused command (any result but ACCEPTED or
IN_PROGRESS) and an unanswered one are counted and logged by name, one line per kind per
`LOG_EVERY_S` at most. When a command timed out `deaf_after_s` after it was sent and none
sent since has been answered (two commands at least), the autopilot is not hearing us (a
broken uplink, or signing it enforces and we do not meet): `deaf` until any ACK comes back. Pure bookkeeping on the
caller's clock; `ConfirmedCommands` sends through the connection.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

from cloverleaf.protocol.mavlink.connection import ONBOARD_COMPONENT, M, enum_name

log = logging.getLogger(__name__)

# While commanding, the bridge sends a command with an ACK at least this often, even when
# nothing changed: the speed again (DO_CHANGE_SPEED is idempotent), or, before any speed, a
# REQUEST_MESSAGE for GPS time. SET_ATTITUDE_TARGET, the stream, has no ACK; without this a
# deaf autopilot would go unnoticed for as long as the speed holds, and a hearing one again too.
CONFIRM_EVERY_S = 1.0
STALL_S = 0.5  # the reader checks every 0.1 s or faster; a longer gap is the process, not the autopilot
LOG_EVERY_S = 10.0  # repeated refusals or timeouts of one command: one log line this often
DEAF_AFTER_N = 2  # one lost ACK on a lossy radio is not a deaf autopilot
KEEP_REJECTED = 20  # the refusals remembered by name (all are counted)


@dataclass(frozen=True)
class CommandCounts:
    sent: int = 0
    acked: int = 0
    refused: int = 0
    unanswered: int = 0

    def as_pairs(self) -> tuple[tuple[str, int], ...]:
        return (("sent", self.sent), ("acked", self.acked), ("refused", self.refused),
                ("unanswered", self.unanswered))


class CommandTracker:
    def __init__(self, vehicle_id: str, ack_timeout_s: float = 1.5, deaf_after_s: float = 2.0) -> None:
        self.vehicle_id = vehicle_id
        self.ack_timeout_s, self.deaf_after_s = ack_timeout_s, deaf_after_s
        self.counts = CommandCounts()
        self._pending: dict[int, deque[float]] = {}  # command id -> send times, oldest first
        self._names: dict[int, str] = {}
        self._streak: list[float] = []  # send times of the commands unanswered since the last ACK
        self.last_unanswered = ""
        self.last_refused = ""  # e.g. "DO_CHANGE_SPEED DENIED"
        self._logged: dict[str, float] = {}  # log key -> when last logged
        self._quiet: dict[str, int] = {}  # log key -> lines not logged since

    def sent(self, command: int, name: str, now: float) -> None:
        self.counts = _add(self.counts, sent=1)
        self._pending.setdefault(command, deque()).append(now)
        self._names[command] = name

    def acked(self, command: int, result_name: str, accepted: bool, now: float) -> bool:
        """An ACK for `command`; False if we have nothing pending of that id (someone else's)."""
        times = self._pending.get(command)
        if not times:
            return False
        times.popleft()
        self._streak.clear()  # it hears us
        name = self._names.get(command, str(command))
        if accepted:
            self.counts = _add(self.counts, acked=1)
        else:
            self.counts = _add(self.counts, refused=1)
            self.last_refused = f"{name} {result_name}"
            self._say(f"refused {name} {result_name}", now, "%s: the autopilot refused %s: %s", name, result_name)
        return True

    def stalled(self, gap_s: float) -> None:
        """The reader could not read for `gap_s` (a busy process): the ACKs may be waiting in
        the socket, so that time does not count against the commands."""
        for times in self._pending.values():
            for k in range(len(times)):
                times[k] += gap_s
        self._streak = [t + gap_s for t in self._streak]

    def expire(self, now: float) -> None:
        """Count the commands older than the ACK timeout as unanswered."""
        for command, times in self._pending.items():
            while times and now - times[0] > self.ack_timeout_s:
                sent_at = times.popleft()
                name = self._names[command]
                self.counts = _add(self.counts, unanswered=1)
                self.last_unanswered = name
                self._streak.append(sent_at)
                self._say(f"unanswered {name}", now, "%s: %s unanswered (no COMMAND_ACK within %.1f s)", name,
                          self.ack_timeout_s)

    def unanswered_since(self) -> float | None:
        """When the first command unanswered since the last ACK was sent."""
        return min(self._streak) if self._streak else None

    def deaf(self, now: float) -> bool:
        """The autopilot has answered none of the commands of the last `deaf_after_s`: one timed
        out that long ago, and at least one more has been sent since without an answer."""
        if not self._streak or now - min(self._streak) < self.deaf_after_s:
            return False
        first = min(self._streak)
        waiting = sum(1 for times in self._pending.values() for t in times if t > first)
        return len(self._streak) + waiting >= DEAF_AFTER_N

    def note(self) -> str:
        return (f"autopilot not acknowledging commands: {len(self._streak)} unanswered, "
                f"last {self.last_unanswered}")

    def _say(self, key: str, now: float, fmt: str, *args: object) -> None:
        last = self._logged.get(key)
        if last is not None and now - last < LOG_EVERY_S:
            self._quiet[key] = self._quiet.get(key, 0) + 1
            return
        more = self._quiet.pop(key, 0)
        self._logged[key] = now
        log.warning(fmt + (f" ({more} more since the last line)" if more else ""), self.vehicle_id, *args)


def _add(c: CommandCounts, sent: int = 0, acked: int = 0, refused: int = 0, unanswered: int = 0) -> CommandCounts:
    return CommandCounts(c.sent + sent, c.acked + acked, c.refused + refused, c.unanswered + unanswered)


class ConfirmedCommands:
    """The bridge's commands over `mav` (a `protocol.mavlink.connection.MavConnection`),
    each tracked until its ACK; shared by the reader thread and the agent's."""

    def __init__(self, mav: Any, vehicle_id: str, ack_timeout_s: float, deaf_after_s: float) -> None:
        self.mav, self.vehicle_id = mav, vehicle_id
        self.tracker = CommandTracker(vehicle_id, ack_timeout_s, deaf_after_s)
        self._lock = threading.Lock()
        self.last_sent = 0.0  # monotonic time of the last command that has an ACK
        self.deaf = False
        self.deaf_since = self.deaf_at = self.engaged_at = 0.0  # the last change: first unanswered send, when
        self._checked: float | None = None
        self.rejected: list[str] = []  # "MAV_CMD_... MAV_RESULT_..." of the last KEEP_REJECTED refusals

    @property
    def counts(self) -> CommandCounts:
        return self.tracker.counts

    def _track(self, cmd: int) -> None:
        with self._lock:
            self.last_sent = now = time.monotonic()
            self.tracker.sent(cmd, enum_name("MAV_CMD", cmd).removeprefix("MAV_CMD_"), now)

    def command_long(self, cmd: int, p1: float = 0, p2: float = 0, p3: float = 0) -> None:
        self._track(cmd)
        self.mav.command_long(cmd, p1, p2, p3)

    def command_int(self, frame: int, cmd: int, *params: float) -> None:
        """COMMAND_INT to the peer: p1..p4, x (lat e7), y (lon e7), z."""
        self._track(cmd)
        self.mav.send("command_int_send", self.mav.peer[0], self.mav.peer[1], frame, cmd, 0, 0, *params)

    def probe(self, now: float, speed_m_s: float | None) -> None:
        """One confirmed command every CONFIRM_EVERY_S while commanding."""
        if now - self.last_sent < CONFIRM_EVERY_S:
            return
        if speed_m_s is not None:
            self.command_long(M.MAV_CMD_DO_CHANGE_SPEED, 0, speed_m_s, -1)
        else:
            self.command_long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_SYSTEM_TIME)

    def ask_streams(self, telemetry_hz: float) -> None:
        """The telemetry the bridge lives on, at its rate (heartbeats too: a mode change is seen
        at once); wind and GPS time at 1 Hz, and GPS time at once."""
        for mid in (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_VFR_HUD,
                    M.MAVLINK_MSG_ID_HEARTBEAT):
            self.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 1e6 / telemetry_hz)
        for mid in (M.MAVLINK_MSG_ID_WIND, M.MAVLINK_MSG_ID_SYSTEM_TIME):
            self.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 1e6)
        self.command_long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_SYSTEM_TIME)

    def on_ack(self, msg: Any, our_sysid: int) -> None:
        # a MAVLink2 ACK names whom it answers: another client's (a ground station's) is not ours
        to = (getattr(msg, "target_system", 0), getattr(msg, "target_component", 0))
        if to[0] and to != (our_sysid, ONBOARD_COMPONENT):
            return
        ok = msg.result in (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_IN_PROGRESS)
        result = enum_name("MAV_RESULT", msg.result)
        with self._lock:
            ours = self.tracker.acked(msg.command, result.removeprefix("MAV_RESULT_"), ok, time.monotonic())
        if ours and not ok:
            self.rejected.append(f"{enum_name('MAV_CMD', msg.command)} {result}")
            del self.rejected[:-KEEP_REJECTED]  # an autopilot refusing the speed every second, for hours

    def check(self, now: float) -> bool | None:
        """Expire what is unanswered; True/False when the autopilot has just gone deaf / hears us
        again, None when that has not changed."""
        with self._lock:
            if self._checked is not None and now - self._checked > STALL_S:
                self.tracker.stalled(now - self._checked)
            self._checked = now
            self.tracker.expire(now)
            deaf = self.tracker.deaf(now)
            since = self.tracker.unanswered_since()
        if deaf == self.deaf:
            return None
        self.deaf = deaf
        if deaf:
            self.deaf_since, self.deaf_at = since or now, now
        else:
            self.engaged_at = now
        if deaf:
            log.warning("%s: %s: released, the autopilot flies its guided point", self.vehicle_id,
                        self.tracker.note())
        else:
            log.warning("%s: the autopilot acknowledges commands again: engaged", self.vehicle_id)
        return deaf

    def note(self) -> str:
        return self.tracker.note() if self.deaf else ""
