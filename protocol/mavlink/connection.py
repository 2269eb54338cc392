"""A MAVLink connection as a companion computer holds it (the bridge's and the target source's).

Opens any pymavlink connection string (a failure is one `LinkError` line), announces
itself as an onboard computer (MAV_TYPE_ONBOARD_CONTROLLER, component 191, with the
vehicle's own system id), tells the configured vehicle's messages from everyone else's,
writes every message in and out to a .tlog if asked, and names modes, commands and
results from pymavlink's tables for the logs. With a signing key (`protocol.mavlink.signing`)
it signs what it sends and takes from others only what is signed with that key (and a
radio's own RADIO_STATUS, as ArduPilot does); without one it notices a peer that signs,
whose commands from us it would ignore.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
from collections.abc import Callable
from typing import Any

from pymavlink import mavutil

from cloverleaf.protocol.mavlink.signing import (
    STX_V2,
    UNSIGNED_ACCEPTED,
    SignedClock,
    TimestampMark,
    frame_source,
    is_signed,
    load_key,
)
from cloverleaf.protocol.mavlink.tlog import Tlog

log = logging.getLogger(__name__)
M = mavutil.mavlink
ONBOARD_COMPONENT = M.MAV_COMP_ID_ONBOARD_COMPUTER  # 191


def enum_name(enum: str, value: int) -> str:
    entry = M.enums.get(enum, {}).get(value)
    return entry.name if entry is not None else f"{enum} {value}"


class LinkError(OSError):
    """The connection cannot be opened (one line: what and why)."""


NETWORK_PREFIXES = ("udp", "tcp", "udpin:", "udpout:", "udpbcast:", "mcast:")


def check_connection(connection: str) -> None:
    """Refuse at once a serial connection whose device is not there (a process that then
    waits for its network must not find that out only when the network appears)."""
    if connection.startswith(NETWORK_PREFIXES) or ":" in connection.split(",", 1)[0]:
        return
    device = connection.split(",", 1)[0]
    if not os.path.exists(device):
        raise LinkError(f"cannot open MAVLink connection {connection!r}: no device {device}")


class MavConnection:
    """`peer` is the (system, component) whose messages count; the rest are `foreign`."""

    def __init__(self, connection: str, sysid: int, peer: tuple[int, int], tlog: str | None = None,
                 signing_key: str | None = None) -> None:
        self.connection, self.peer = connection, peer
        key = load_key(signing_key) if signing_key else None  # SigningKeyError: one line, before opening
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
        self.signing: SignedClock | None = None
        self.peer_signs = False  # the peer's last message was signed (without a key: our commands are ignored)
        self.refused = 0  # the peer's messages refused: unsigned, or signed with another key
        self.refused_signed = False  # the last refused one was signed (another key, or a replay)
        if key is not None and signing_key:
            # mavutil speaks MAVLink 1 until a MAVLink 2 frame arrives, then swaps in a new parser
            # that has lost the signing set-up: switch first (MAVLink 1 cannot be signed)
            self.conn.auto_mavlink_version(bytes([STX_V2]))
            mark = TimestampMark.beside(signing_key)
            self.signing = SignedClock(mark)
            self.conn.setup_signing(key, sign_outgoing=True, link_id=0, initial_timestamp=mark.start(),
                                    allow_unsigned_callback=lambda _mav, msg_id: msg_id in UNSIGNED_ACCEPTED)

    def send(self, fn: str, *args: object) -> None:
        with self._lock:
            getattr(self.conn.mav, fn)(*args)

    def beat(self) -> None:
        if self.signing is not None:  # about once a second: keep the signing clock up with ours
            with self._lock:
                self.conn.mav.signing.timestamp = self.signing.keep_up(self.conn.mav.signing.timestamp)
        self.send("heartbeat_send", M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)

    def command_long(self, cmd: int, p1: float = 0, p2: float = 0, p3: float = 0) -> None:
        self.send("command_long_send", self.peer[0], self.peer[1], cmd, 0, p1, p2, p3, 0, 0, 0, 0)

    def ours(self, msg: Any) -> bool:
        return bool((msg.get_srcSystem(), msg.get_srcComponent()) == self.peer)

    def recv(self, timeout_s: float) -> Any | None:
        msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        if msg is None:
            return None
        if msg.get_type() == "BAD_DATA":
            self._refused(msg)
            return msg
        if self.tlog is not None:
            self.tlog.write(msg.get_msgbuf())
        if self.ours(msg) and is_signed(msg.get_msgbuf()) != self.peer_signs:  # signing turned on or off
            self.peer_signs = not self.peer_signs
            if self.signing is None:
                log.log(logging.ERROR if self.peer_signs else logging.WARNING, "%s: %s", self.connection,
                        self.signing_problem() or f"system {self.peer[0]} no longer signs: our commands count again")
        return msg

    def _refused(self, msg: Any) -> None:
        """A frame pymavlink refused: count the peer's that failed the signature check."""
        if self.signing is None or "signature" not in str(getattr(msg, "reason", "")):
            return
        raw = bytes(getattr(msg, "data", b""))
        if frame_source(raw) != self.peer:
            return
        self.refused += 1
        self.refused_signed = is_signed(raw)
        if self.refused == 1:
            log.error("%s: %s", self.connection, self.signing_problem())

    def signing_problem(self) -> str:
        """Why the peer and we cannot talk, as far as signing goes ("" if nothing is wrong)."""
        if not (self.peer_signs or self.refused):
            return ""
        who = f"system {self.peer[0]} component {self.peer[1]}"
        if self.signing is None and self.peer_signs:
            return (f"{who} signs its messages and this link has no signing key (--signing-key): "
                    "it ignores our commands")
        if self.signing is not None and self.refused and not self.peer_signs:
            how = "signs with another key" if self.refused_signed else "does not sign"
            return (f"{who} {how}: {self.refused} of its messages refused (load our key into it: "
                    "docs/mavlink.md, signing)")
        return ""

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
        if self.signing is not None:
            self.signing.keep_up(self.conn.mav.signing.timestamp, force=True)
        with contextlib.suppress(Exception):
            self.conn.close()
        if self.tlog is not None:
            self.tlog.close()
