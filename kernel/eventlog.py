"""The run log: one JSON object per line, flushed as it is written, so a process that
crashes loses at most the record it was writing."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any


class EventLog:
    def __init__(self, path: str | Path | None, process: str) -> None:
        self.process = process
        # line-buffered, open for the process's life; closed by close()
        self._f = open(path, "a", buffering=1) if path else None  # noqa: SIM115

    def write(self, event: str, **fields: Any) -> None:
        if self._f is None:
            return
        rec = {"wall_s": round(time.time(), 4), "process": self.process, "event": event, **fields}
        self._f.write(json.dumps(rec, default=float) + "\n")

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None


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
