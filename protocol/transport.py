"""The transport seam: publish bytes on a key, subscribe a callback to a key expression,
hold a liveliness token. Production uses `protocol.zenoh_transport`; unit tests may use
`MemoryTransport`. Callbacks run on the transport's threads, so they must only enqueue.
"""

from __future__ import annotations

import threading
from typing import Callable, Protocol

Callback = Callable[[str, bytes], None]
LivelinessCallback = Callable[[str, bool], None]  # (key, alive)


class Transport(Protocol):
    def publish(self, key: str, payload: bytes) -> None: ...

    def subscribe(self, key_expr: str, callback: Callback) -> None: ...

    def close(self) -> None: ...


def key_matches(key_expr: str, key: str) -> bool:
    """Zenoh-style matching for the subset we use: '*' is one chunk, '**' any number."""
    pattern, parts = key_expr.split("/"), key.split("/")

    def match(i: int, j: int) -> bool:
        if i == len(pattern):
            return j == len(parts)
        if pattern[i] == "**":
            return any(match(i + 1, k) for k in range(j, len(parts) + 1))
        if j == len(parts):
            return False
        return (pattern[i] == "*" or pattern[i] == parts[j]) and match(i + 1, j + 1)

    return match(0, 0)


class MemoryBus:
    """In-process stand-in for a Zenoh mesh, for fast unit tests only."""

    def __init__(self) -> None:
        self._subs: list[tuple[str, Callback]] = []
        self._lock = threading.Lock()

    def deliver(self, key: str, payload: bytes) -> None:
        with self._lock:
            subs = list(self._subs)
        for expr, cb in subs:
            if key_matches(expr, key):
                cb(key, payload)

    def add(self, expr: str, cb: Callback) -> None:
        with self._lock:
            self._subs.append((expr, cb))


class MemoryTransport:
    def __init__(self, bus: MemoryBus) -> None:
        self.bus = bus
        self.closed = False

    def publish(self, key: str, payload: bytes) -> None:
        if not self.closed:
            self.bus.deliver(key, payload)

    def subscribe(self, key_expr: str, callback: Callback) -> None:
        self.bus.add(key_expr, lambda k, p: None if self.closed else callback(k, p))

    def close(self) -> None:
        self.closed = True
