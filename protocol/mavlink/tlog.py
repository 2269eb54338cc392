"""Telemetry logs (.tlog), the format MAVProxy, Mission Planner and pymavlink's tools read."""

from __future__ import annotations

import contextlib
import logging
import struct
import threading
import time
from typing import BinaryIO

log = logging.getLogger(__name__)


class Tlog:
    """A telemetry log as MAVProxy and Mission Planner write it: each message in and out,
    prefixed by its big-endian microsecond UTC time stamp.

    A failed write (a full disk) never reaches the link: it is counted, warned about once,
    and the file tried again every few seconds; what came meanwhile is not in the log."""

    RETRY_S = 5.0

    def __init__(self, path: str) -> None:
        self.path = path
        self.failed_writes = 0
        self._fh: BinaryIO | None = None
        self._retry_at = 0.0
        self._lock = threading.Lock()
        with self._lock:
            self._open()

    def _open(self) -> None:
        try:
            self._fh = open(self.path, "ab")  # noqa: SIM115 -- closed in close()
        except OSError as exc:
            self._failed(exc)

    def _failed(self, exc: OSError) -> None:
        if self.failed_writes == 0:
            log.warning("cannot write the tlog %s (%s): the link goes on without it", self.path, exc.strerror or exc)
        self.failed_writes += 1
        self._retry_at = time.monotonic() + self.RETRY_S
        if self._fh is not None:
            with contextlib.suppress(OSError):
                self._fh.close()
            self._fh = None

    def write(self, buf: bytes) -> None:
        with self._lock:
            if self._fh is None:
                if time.monotonic() < self._retry_at:
                    self.failed_writes += 1
                    return
                self._open()
                if self._fh is None:
                    return
            try:
                self._fh.write(struct.pack(">Q", int(time.time() * 1e6) & ~3) + bytes(buf))
            except OSError as exc:
                self._failed(exc)

    def close(self) -> None:
        with self._lock:
            if self._fh is not None:
                with contextlib.suppress(OSError):
                    self._fh.close()
                self._fh = None
