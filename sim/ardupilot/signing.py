"""A simulated autopilot's MAVLink 2 signing, as ArduPilot does it (GCS_Signing.cpp and the
C library's mavlink_signature_check, checked against ArduPilot master and the MAVLink
signing spec):

- with a key, every message it sends is signed, and of what arrives only what is signed
  with that key is taken: the signature first, then the stream's timestamp (a repeat, or a
  new stream more than 60 s behind ours, is a replay). Unsigned messages are dropped —
  heartbeats too — except a radio's own RADIO_STATUS and RADIO. ArduPilot also takes
  everything on its USB port (channel 0); a simulated vehicle has none. ArduPilot says
  nothing to the sender; neither does this: each refusal is counted by reason
  (`unsigned`, `bad_signature`, `replayed`; the run record's `mavlink` counters) and logged
  once per sender and reason. Telemetry still goes to whoever sends datagrams, signed.
- SETUP_SIGNING, itself taken only if it passes the check above, is refused while armed
  ("ERROR: Won't setup signing when armed", ArduPilot 4.x); otherwise its key and timestamp
  become the vehicle's (timestamp + 60 s, as load_signing_key does), and an all-zero key
  with timestamp 0 turns signing off. ArduPilot keeps the key in its storage across
  reboots; a simulated vehicle keeps it for its lifetime.

The MAVLink object parses with the key set but lets pymavlink accept everything: the
verdict is ours (pymavlink's own check moves the stream's timestamp before it verifies
the signature, so a forged frame could lock a sender out; the C library's does not).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from cloverleaf.protocol.mavlink.signing import (
    TICKS_PER_S,
    UNSIGNED_ACCEPTED,
    SignedClock,
    StreamCheck,
    TimestampMark,
)

log = logging.getLogger(__name__)

SETUP_ARMED_TEXT = "ERROR: Won't setup signing when armed"


@dataclass(frozen=True)
class VehicleKey:
    """The key every simulated vehicle starts with, and the file it came from (whose
    timestamp mark the vehicles share with the rest of the mission)."""

    key: bytes
    file: str


@dataclass
class SigningCounters:
    unsigned: int = 0
    bad_signature: int = 0
    replayed: int = 0
    setup_signing: int = 0  # SETUP_SIGNING taken
    setup_refused: int = 0  # SETUP_SIGNING refused (armed)


@dataclass
class VehicleSigning:
    vehicle_id: str
    mav: Any  # the endpoint's pymavlink MAVLink object: it packs (signs) what the vehicle sends
    start: VehicleKey | None = None
    counters: SigningCounters = field(default_factory=SigningCounters)

    def __post_init__(self) -> None:
        self.key: bytes | None = None
        self.check = StreamCheck()
        self.clock = SignedClock(TimestampMark.beside(self.start.file) if self.start else None)
        self._said: set[tuple[str, str]] = set()
        if self.start is not None:
            self._enable(self.start.key, TimestampMark.beside(self.start.file).start())

    @property
    def active(self) -> bool:
        return self.key is not None

    def _enable(self, key: bytes, timestamp: int) -> None:
        self.key = key
        self.check = StreamCheck()
        s = self.mav.signing
        s.secret_key, s.sign_outgoing, s.link_id, s.timestamp = key, True, 0, timestamp
        s.allow_unsigned_callback = lambda _mav, _msg_id: True  # the verdict is admit()'s

    def _disable(self) -> None:
        self.key = None
        s = self.mav.signing
        s.secret_key, s.sign_outgoing, s.allow_unsigned_callback = None, False, None

    def keep_up(self) -> None:
        """Keep the signing clock up with this host's (pymavlink adds only 1 per message)."""
        if self.key is not None:
            self.mav.signing.timestamp = self.clock.keep_up(self.mav.signing.timestamp)

    def admit(self, msg: Any) -> bool:
        """Whether `msg` may be handled at all; a refusal is counted and logged once per
        sender and reason."""
        if self.key is None:
            return True
        buf = bytes(msg.get_msgbuf())
        why, self.mav.signing.timestamp = self.check.check(self.key, buf, self.mav.signing.timestamp)
        if why is None or msg.get_msgId() in UNSIGNED_ACCEPTED:
            return True
        setattr(self.counters, why, getattr(self.counters, why) + 1)
        sender = f"{msg.get_srcSystem()}/{msg.get_srcComponent()}"
        if (sender, why) not in self._said:
            self._said.add((sender, why))
            log.warning("%s: signing on: ignoring %s %s from %s (%s)", self.vehicle_id,
                        "an unsigned" if why == "unsigned" else "a", msg.get_type(), sender,
                        why.replace("_", " "))
        return False

    def intercept(self, msg: Any, armed: bool, say: Callable[[str], None]) -> bool:
        """The endpoint's receive hook: True if `msg` ends here (refused, or SETUP_SIGNING)."""
        if not self.admit(msg):
            return True
        self.keep_up()
        if msg.get_type() != "SETUP_SIGNING":
            return False
        if msg.target_system in (0, self.mav.srcSystem):
            self.setup(msg, armed, say)
        return True

    def setup(self, msg: Any, armed: bool, say: Callable[[str], None]) -> None:
        """SETUP_SIGNING (already admitted): refused while armed, else the new key."""
        if armed:
            self.counters.setup_refused += 1
            say(SETUP_ARMED_TEXT)
            log.warning("%s: SETUP_SIGNING from %d/%d refused: armed", self.vehicle_id, msg.get_srcSystem(),
                        msg.get_srcComponent())
            return
        key, stamp = bytes(msg.secret_key), int(msg.initial_timestamp)
        self.counters.setup_signing += 1
        if not any(key) and stamp == 0:
            self._disable()
            log.warning("%s: SETUP_SIGNING: signing off", self.vehicle_id)
        else:
            self._enable(key, stamp + 60 * TICKS_PER_S)
            log.warning("%s: SETUP_SIGNING: signing on with a new key", self.vehicle_id)
