"""MAVLink 2 signing: the key file, the signing clock, and the receiver's checks.

The key is the 32 bytes ArduPilot's SETUP_SIGNING carries. A key file holds one line:
64 hex digits (the key itself; what `launch --signing` writes), or `passphrase:TEXT`,
whose key is SHA-256 of TEXT as UTF-8 — the key MAVProxy's `signing setup TEXT` and
Mission Planner's "MAVLink Signing" ADD make from the same text. Anything else, an
all-zero key (SETUP_SIGNING's "signing off"), or a file others may read is refused with
one line.

Timestamps are 10 µs units since 2015-01-01 00:00 UTC and must never go back on a stream
(system, component, link id): a receiver drops a repeat, and a new stream more than 60 s
behind its own timestamp (mavlink_helpers.h, mavlink_signature_check). A sender starts at
max(clock, last mark + 1) and keeps up with its clock (pymavlink only adds 1 per message,
so a long-lived link would fall behind); the mark is kept beside the key
(`KEYFILE.timestamp`), so a computer without a real-time clock that boots with its clock
behind does not send timestamps the autopilot takes for replays.

No pymavlink here: the checks work on the raw frame, as the C library does.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import logging
import os
import secrets
import stat
import time
from dataclasses import dataclass, field
from pathlib import Path

log = logging.getLogger(__name__)

KEY_BYTES = 32
EPOCH_UNIX_S = 1_420_070_400  # 2015-01-01 00:00 UTC, the signing clock's zero
TICKS_PER_S = 100_000  # 10 µs units
NEW_STREAM_LIMIT = 60 * TICKS_PER_S  # MAVLINK_SIGNING_TIMESTAMP_LIMIT (60 s)
IFLAG_SIGNED = 0x01
STX_V2 = 0xFD
SIGNATURE_LEN = 13  # link id (1), timestamp (6), signature (6)
# ArduPilot's accept_unsigned_callback (GCS_Signing.cpp): a telemetry radio's own messages
# are taken unsigned (RADIO_STATUS 109, RADIO 166); nothing else is, heartbeats included.
UNSIGNED_ACCEPTED = frozenset({109, 166})
MARK_EVERY_S = 10.0
MAX_KEY_FILE = 4096
MAX_TIMESTAMP = 2**48 - 1  # six bytes on the wire: a mark beyond it is a corrupt file, not a time


class SigningKeyError(ValueError):
    """A key file that cannot be used (one line: which file and why)."""


def passphrase_key(text: str) -> bytes:
    return hashlib.sha256(text.encode("utf-8")).digest()


def parse_key(text: str, where: str = "key") -> bytes:
    line = text.strip()
    if line.startswith("passphrase:"):
        phrase = line[len("passphrase:"):]
        if not phrase:
            raise SigningKeyError(f"{where}: an empty passphrase")
        key = passphrase_key(phrase)
    else:
        try:
            key = bytes.fromhex(line)
        except ValueError:
            key = b""
        if len(key) != KEY_BYTES or len(line) != 2 * KEY_BYTES:
            raise SigningKeyError(f"{where}: a signing key is 64 hex digits (32 bytes) or 'passphrase:TEXT', "
                                  f"got {len(line)} characters")
    if not any(key):
        raise SigningKeyError(f"{where}: an all-zero key turns signing off; it cannot sign")
    return key


def load_key(path: str | Path) -> bytes:
    """The key in `path`, which must be a regular file only its owner may read (mode 0600)."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError as exc:
        raise SigningKeyError(f"signing key {p}: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise SigningKeyError(f"signing key {p}: not a regular file")
    if st.st_mode & 0o077:
        raise SigningKeyError(f"signing key {p}: readable by others (mode {stat.S_IMODE(st.st_mode):04o}); "
                              f"chmod 600 {p}")
    if st.st_size > MAX_KEY_FILE:
        raise SigningKeyError(f"signing key {p}: {st.st_size} bytes, a key file is one line")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SigningKeyError(f"signing key {p}: cannot read it: {exc}") from None
    return parse_key(text, f"signing key {p}")


def write_new_key(path: str | Path) -> bytes:
    """A fresh random key written to `path` (created, mode 0600; an existing file is an error)."""
    key = secrets.token_bytes(KEY_BYTES)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(key.hex() + "\n")
    return key


def ticks(unix_s: float) -> int:
    """The signing clock at `unix_s` (a clock before 2015 counts as 2015, as pymavlink does)."""
    return int(max(unix_s - EPOCH_UNIX_S, 0.0) * TICKS_PER_S)


@dataclass
class TimestampMark:
    """The highest timestamp sent with a key, kept in `KEYFILE.timestamp` (shared by every
    process using the key: merged under a lock, never lowered). Where it cannot be kept,
    the clock alone is trusted (said once)."""

    path: Path
    _warned: bool = field(default=False, repr=False)

    @staticmethod
    def beside(key_file: str | Path) -> TimestampMark:
        return TimestampMark(Path(f"{key_file}.timestamp"))

    def start(self, unix_s: float | None = None) -> int:
        return max(ticks(time.time() if unix_s is None else unix_s), self._read() + 1)

    def _read(self) -> int:
        try:  # (non-blocking: a FIFO in its place must not hang the start)
            fd = os.open(self.path, os.O_RDONLY | os.O_NONBLOCK)
        except OSError:
            return 0
        with os.fdopen(fd) as f:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                self._cannot("not a regular file")
                return 0
            try:
                mark = int(f.read(64).strip() or 0)
            except (OSError, ValueError, UnicodeDecodeError):
                mark = 0
        if not 0 <= mark < MAX_TIMESTAMP:
            self._cannot(f"a mark of {mark}, beyond any signing timestamp")
            return 0
        return mark

    def _cannot(self, why: str) -> None:
        if not self._warned:
            self._warned = True
            log.warning("cannot keep the signing timestamp in %s (%s): relying on this host's clock", self.path, why)

    def save(self, timestamp: int) -> None:
        try:
            # (never through a link: one planted beside the key would have its target truncated)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NONBLOCK | os.O_NOFOLLOW, 0o600)
        except OSError as exc:
            self._cannot(exc.strerror or str(exc))
            return
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            self._cannot("not a regular file")
            return
        with os.fdopen(fd, "r+") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            with contextlib.suppress(ValueError, UnicodeDecodeError):
                kept = int(f.read(64).strip() or 0)
                if kept < MAX_TIMESTAMP:  # (a corrupt mark is overwritten)
                    timestamp = max(timestamp, kept)
            f.seek(0)
            f.truncate()
            f.write(f"{timestamp}\n")


@dataclass
class SignedClock:
    """A sender's signing timestamp: raised to the clock now and then, marked every 10 s."""

    mark: TimestampMark | None
    _last_mark: float = 0.0

    def keep_up(self, timestamp: int, force: bool = False) -> int:
        """The timestamp to send with next (never below `timestamp` nor the clock)."""
        timestamp = max(timestamp, ticks(time.time()))
        now = time.monotonic()
        if self.mark is not None and (force or now - self._last_mark >= MARK_EVERY_S):
            self._last_mark = now
            self.mark.save(timestamp)
        return timestamp


def frame_source(buf: bytes) -> tuple[int, int] | None:
    """(system, component) from a raw MAVLink frame's header, if it has one."""
    if len(buf) >= 7 and buf[0] == STX_V2:
        return buf[5], buf[6]
    if len(buf) >= 5 and buf[0] == 0xFE:
        return buf[3], buf[4]
    return None


def is_signed(buf: bytes) -> bool:
    return len(buf) > 2 and buf[0] == STX_V2 and bool(buf[2] & IFLAG_SIGNED)


def signature(key: bytes, buf: bytes) -> bytes:
    """The 48-bit signature of a signed frame: SHA-256 over key, frame and the signature
    block's link id and timestamp, first 6 bytes."""
    return hashlib.sha256(key + bytes(buf[:-6])).digest()[:6]


@dataclass
class StreamCheck:
    """The receiver's side (mavlink_signature_check): the signature first, then the
    timestamp against the stream's last one, or within 60 s of ours for a new stream.
    A forged frame changes nothing, not even the stream table."""

    streams: dict[tuple[int, int, int], int] = field(default_factory=dict)

    def check(self, key: bytes, buf: bytes, ours: int) -> tuple[str | None, int]:
        """(why it is refused or None, our timestamp after it)."""
        if not is_signed(buf) or len(buf) < 12 + SIGNATURE_LEN:
            return "unsigned", ours
        if signature(key, buf) != bytes(buf[-6:]):
            return "bad_signature", ours
        link_id = buf[-13]
        stamp = int.from_bytes(bytes(buf[-12:-6]), "little")
        stream = (buf[5], buf[6], link_id)
        last = self.streams.get(stream)
        if last is not None and stamp <= last:
            return "replayed", ours
        if last is None and stamp + NEW_STREAM_LIMIT < ours:
            return "replayed", ours
        self.streams[stream] = stamp
        return None, max(ours, stamp)
