"""What a child process tells its launcher on stdout: one JSON object per line, with an
"event" field (`encode` / `decode`, and nothing else reads or writes them). Run by hand,
the same process prints the same events as plain text lines for a person instead.

- announce: how to reach the mission (a listening endpoint, a MAVLink port): text
- ready: the process serves; the launcher may start the next ones
- progress: mission time reached (the simulator), t_s
- not-ready: the mission did not start: these agents were not ready in time
"""

from __future__ import annotations

import json
import logging
import os
import sys
from dataclasses import dataclass

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Announce:
    text: str


@dataclass(frozen=True)
class Ready:
    pass


@dataclass(frozen=True)
class Progress:
    t_s: float


@dataclass(frozen=True)
class NotReady:
    missing: tuple[str, ...]


ChildEvent = Announce | Ready | Progress | NotReady
_NAMES: dict[type, str] = {Announce: "announce", Ready: "ready", Progress: "progress", NotReady: "not-ready"}


def encode(event: ChildEvent) -> str:
    if isinstance(event, Announce):
        body: dict[str, object] = {"text": event.text}
    elif isinstance(event, Progress):
        body = {"t_s": event.t_s}
    elif isinstance(event, NotReady):
        body = {"missing": list(event.missing)}
    else:
        body = {}
    return json.dumps({"event": _NAMES[type(event)], **body})


def decode(line: str) -> ChildEvent | None:
    """The event on one stdout line; None for anything else (a stray print)."""
    try:
        data = json.loads(line)
    except ValueError:
        return None
    if not isinstance(data, dict):
        return None
    kind = data.get("event")
    try:
        if kind == "announce":
            return Announce(str(data["text"]))
        if kind == "ready":
            return Ready()
        if kind == "progress":
            return Progress(float(data["t_s"]))
        if kind == "not-ready":
            return NotReady(tuple(str(x) for x in data["missing"]))
    except (KeyError, TypeError, ValueError):
        return None
    return None


def text(event: ChildEvent) -> str:
    """The line a person reads."""
    if isinstance(event, Announce):
        return event.text
    if isinstance(event, Progress):
        return f"progress {event.t_s:.1f}"
    if isinstance(event, NotReady):
        return f"not-ready {' '.join(event.missing)}"
    return "ready"


class Reporter:
    """Writes events to stdout: JSON for a launcher (`json_lines`), else text. A reader
    gone (the launcher killed: a broken pipe) is no error: the process goes on without
    it, and its stdout goes to /dev/null so the interpreter's last flush cannot fail."""

    def __init__(self, json_lines: bool) -> None:
        self.json_lines = json_lines
        self.broken = False

    def __call__(self, event: ChildEvent) -> None:
        if self.broken:
            return
        try:
            print(encode(event) if self.json_lines else text(event), flush=True)
        except (BrokenPipeError, ValueError):  # ValueError: stdout already closed
            self.broken = True
            log.warning("nobody reads this process's events any more (its launcher is gone?)")
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
