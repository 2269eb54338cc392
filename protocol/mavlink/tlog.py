"""Telemetry logs (.tlog), the format MAVProxy, Mission Planner and pymavlink's tools read."""

from __future__ import annotations

import struct
import threading
import time


class Tlog:
    """A telemetry log as MAVProxy and Mission Planner write it: each message in and out,
    prefixed by its big-endian microsecond UTC time stamp."""

    def __init__(self, path: str) -> None:
        self._fh = open(path, "ab")  # noqa: SIM115 -- closed in close()
        self._lock = threading.Lock()

    def write(self, buf: bytes) -> None:
        with self._lock:
            self._fh.write(struct.pack(">Q", int(time.time() * 1e6) & ~3) + bytes(buf))

    def close(self) -> None:
        with self._lock:
            self._fh.close()
