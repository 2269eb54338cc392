"""Reading a user's file with limits: a regular file only (a FIFO or a device would hang or
never end), and no bigger than a mission file can sensibly be; nested no deeper than any
scenario needs."""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

from cloverleaf.kernel.tables import ScenarioError

SCENARIO_MAX_BYTES = 1 << 20  # the shipped scenarios are under 4 KB; a mission file is text someone wrote
TRACK_MAX_BYTES = 256 << 20  # a day of 10 Hz fixes as CSV is ~30 MB
MAX_DEPTH = 16  # tables and arrays inside each other; the deepest shipped scenario has 4


def read_limited(path: Path, max_bytes: int, what: str) -> bytes:
    """The bytes of a regular file of at most `max_bytes`, else a ScenarioError naming why."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such {what}") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot be read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ScenarioError(f"{path}: is a directory, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise ScenarioError(f"{path}: not a regular file (a FIFO, socket or device): refused as a {what}")
    if st.st_size > max_bytes:
        raise ScenarioError(f"{path}: {st.st_size} bytes: a {what} may have at most {max_bytes}")
    try:
        with open(path, "rb") as f:
            data = f.read(max_bytes + 1)  # the file may have grown since stat
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot be read: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise ScenarioError(f"{path}: more than {max_bytes} bytes: a {what} may have at most {max_bytes}")
    return data


def check_depth(data: Any, source: str, limit: int = MAX_DEPTH) -> None:
    """Refuse tables and arrays nested deeper than `limit` (iteratively: no recursion to exhaust)."""
    stack: list[tuple[Any, int]] = [(data, 0)]
    while stack:
        item, depth = stack.pop()
        if depth > limit:
            raise ScenarioError(f"{source}: tables and arrays nested deeper than {limit} levels")
        if isinstance(item, dict):
            stack += [(v, depth + 1) for v in item.values()]
        elif isinstance(item, list):
            stack += [(v, depth + 1) for v in item]
