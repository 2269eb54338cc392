"""A MAVLink connection as a companion computer holds it (the bridge's and the target source's).

Opens any pymavlink connection string (a failure is one `LinkError` line), announces
itself as an onboard computer (MAV_TYPE_ONBOARD_CONTROLLER, component 191, with the
vehicle's own system id), tells the configured vehicle's messages from everyone else's,
writes every message in and out to a .tlog if asked, and names modes, commands and
results from pymavlink's tables for the logs.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from typing import Any

from pymavlink import mavutil

from cloverleaf.protocol.mavlink.tlog import Tlog

M = mavutil.mavlink
ONBOARD_COMPONENT = M.MAV_COMP_ID_ONBOARD_COMPUTER  # 191


def enum_name(enum: str, value: int) -> str:
    entry = M.enums.get(enum, {}).get(value)
    return entry.name if entry is not None else f"{enum} {value}"


class LinkError(OSError):
    """The connection cannot be opened (one line: what and why)."""


class MavConnection:
    """`peer` is the (system, component) whose messages count; the rest are `foreign`."""

    def __init__(self, connection: str, sysid: int, peer: tuple[int, int], tlog: str | None = None) -> None:
        self.connection, self.peer = connection, peer
        try:
            self.conn = mavutil.mavlink_connection(connection, source_system=sysid, source_component=ONBOARD_COMPONENT,
                                                   dialect="ardupilotmega", autoreconnect=True)
        except Exception as exc:  # serial.SerialException, OSError, ValueError from pymavlink
            raise LinkError(f"cannot open MAVLink connection {connection!r}: {exc}") from None
        self.tlog = Tlog(tlog) if tlog else None
        if self.tlog is not None:
            log_file = self.tlog
            self.conn.mav.set_send_callback(lambda msg: log_file.write(msg.get_msgbuf()))
        self._lock = threading.Lock()
        self.foreign = 0

    def send(self, fn: str, *args: object) -> None:
        with self._lock:
            getattr(self.conn.mav, fn)(*args)

    def beat(self) -> None:
        self.send("heartbeat_send", M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)

    def command_long(self, cmd: int, p1: float = 0, p2: float = 0, p3: float = 0) -> None:
        self.send("command_long_send", self.peer[0], self.peer[1], cmd, 0, p1, p2, p3, 0, 0, 0, 0)

    def ours(self, msg: Any) -> bool:
        return bool((msg.get_srcSystem(), msg.get_srcComponent()) == self.peer)

    def recv(self, timeout_s: float) -> Any | None:
        msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        if msg is not None and self.tlog is not None and msg.get_type() != "BAD_DATA":
            self.tlog.write(msg.get_msgbuf())
        return msg

    def wait_heartbeat(self, deadline: float, mode: int | None = None,
                       other: Callable[[Any], None] | None = None) -> Any | None:
        """The peer's next heartbeat (in `mode`, if given) before `deadline`, announcing
        ourselves meanwhile; the peer's other messages go to `other`. None if there was none."""
        while time.monotonic() < deadline:
            self.beat()
            end = time.monotonic() + 0.5
            while time.monotonic() < end:
                msg = self.recv(0.1)
                if msg is None or msg.get_type() == "BAD_DATA":
                    continue
                if not self.ours(msg):
                    self.foreign += 1
                elif msg.get_type() != "HEARTBEAT":
                    if other is not None:
                        other(msg)
                elif mode is None or msg.custom_mode == mode:
                    return msg
        return None

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.conn.close()
        if self.tlog is not None:
            self.tlog.close()
