"""The run log: one JSON object per line, flushed as it is written, so a process that
crashes loses at most the record it was writing.

A log is a witness, never a reason to stop: a write that fails (a full disk, a vanished
folder) is counted, warned about once, and the record kept in a bounded buffer that is
written out when the disk takes writes again. Planning and flying go on either way.
"""

from __future__ import annotations

import contextlib
import json
import logging
import time
from collections import deque
from pathlib import Path
from typing import IO, Any

log = logging.getLogger(__name__)

BUFFER_RECORDS = 10_000  # kept in memory while writes fail; the oldest go first
RETRY_S = 5.0  # how often a failing log tries the disk again


class EventLog:
    def __init__(self, path: str | Path | None, process: str) -> None:
        self.process = process
        self.path = str(path) if path else None
        self.failed_writes = 0  # records that could not be written when they came
        self.lost = 0  # records dropped from the full buffer: never written
        self._warned = False
        self._pending: deque[str] = deque()
        self._retry_at = 0.0
        self._f: IO[str] | None = None
        if path:
            try:  # line-buffered, open for the process's life; closed by close()
                self._f = open(path, "a", buffering=1)  # noqa: SIM115
            except OSError as exc:
                self._failed(exc)

    def _failed(self, exc: OSError) -> None:
        if not self._warned:
            self._warned = True
            log.warning("%s: cannot write the run log %s (%s): keeping it in memory and going on",
                        self.process, self.path, exc.strerror or exc)
        self._retry_at = time.monotonic() + RETRY_S

    def write(self, event: str, **fields: Any) -> None:
        if self.path is None:
            return
        rec = {"wall_s": round(time.time(), 4), "process": self.process, "event": event, **fields}
        line = json.dumps(rec, default=float) + "\n"
        if self._pending or self._f is None:
            self._keep(line)
            if time.monotonic() >= self._retry_at:
                self._flush_pending()
            return
        try:
            self._f.write(line)
        except OSError as exc:
            self._failed(exc)
            self._keep(line)
            self._drop_handle()

    def _drop_handle(self) -> None:
        """Forget a file whose buffer holds a failed write (closing it fails too); reopen later."""
        if self._f is not None:
            with contextlib.suppress(OSError):
                self._f.close()
            self._f = None

    def _keep(self, line: str) -> None:
        self.failed_writes += 1
        if len(self._pending) >= BUFFER_RECORDS:
            self._pending.popleft()
            self.lost += 1
        self._pending.append(line)

    def _flush_pending(self) -> None:
        try:
            if self._f is None:
                assert self.path is not None
                self._f = open(self.path, "a", buffering=1)  # noqa: SIM115
            while self._pending:
                self._f.write(self._pending[0])
                self._pending.popleft()
        except OSError as exc:
            self._failed(exc)
            self._drop_handle()
            return
        self._warned = False  # a later failure is news again
        log.warning("%s: the run log %s takes writes again (%d records were late, %d lost)", self.process,
                    self.path, self.failed_writes, self.lost)

    def close(self) -> None:
        if self._pending:
            self._flush_pending()
        self._drop_handle()


def last_record(path: str | Path) -> dict[str, Any] | None:
    """The last complete record of a log (a torn last line is skipped)."""
    try:
        lines = Path(path).read_text().splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        try:
            record: dict[str, Any] = json.loads(line)
            return record
        except json.JSONDecodeError:
            continue
    return None
