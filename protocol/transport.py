"""The transport seam: publish bytes on a key, subscribe a callback to a key expression,
hold a liveliness token. Production uses `protocol.zenoh_transport`; unit tests may use
`MemoryTransport`. Callbacks run on the transport's threads, so they must only enqueue.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Protocol

Callback = Callable[[str, bytes], None]
LivelinessCallback = Callable[[str, bool], None]  # (key, alive)


class Transport(Protocol):
    def publish(self, key: str, payload: bytes) -> None: ...

    def declare_publisher(self, key: str) -> None:
        """Get ready to publish on `key` well before the first sample (a sample put at once on
        a just-declared publisher may go before the subscribers' routes are known)."""

    def subscribe(self, key_expr: str, callback: Callback) -> None: ...

    def declare_token(self, key: str) -> None: ...

    def watch_liveliness(self, key_expr: str, callback: LivelinessCallback) -> None: ...

    def serve(self, key: str, reply: Callable[[], bytes | None]) -> None:
        """Answer queries on `key` with reply() (None: no answer)."""

    def query(self, key_expr: str, timeout_s: float) -> list[tuple[str, bytes]]: ...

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
        self.tokens: set[str] = set()
        self.watchers: list[tuple[str, LivelinessCallback]] = []
        self.queryables: dict[str, Callable[[], bytes | None]] = {}

    def token(self, key: str, alive: bool) -> None:
        (self.tokens.add if alive else self.tokens.discard)(key)
        for expr, cb in list(self.watchers):
            if key_matches(expr, key):
                cb(key, alive)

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

    def declare_publisher(self, key: str) -> None:
        pass  # the bus delivers at once

    def subscribe(self, key_expr: str, callback: Callback) -> None:
        self.bus.add(key_expr, lambda k, p: None if self.closed else callback(k, p))

    def declare_token(self, key: str) -> None:
        self._tokens = [*getattr(self, "_tokens", []), key]
        self.bus.token(key, True)

    def watch_liveliness(self, key_expr: str, callback: LivelinessCallback) -> None:
        self.bus.watchers.append((key_expr, callback))
        for key in sorted(self.bus.tokens):
            if key_matches(key_expr, key):
                callback(key, True)

    def serve(self, key: str, reply: Callable[[], bytes | None]) -> None:
        self.bus.queryables[key] = reply

    def query(self, key_expr: str, timeout_s: float) -> list[tuple[str, bytes]]:
        out = []
        for key, reply in list(self.bus.queryables.items()):
            if key_matches(key_expr, key):
                data = reply()
                if data is not None:
                    out.append((key, data))
        return out

    def close(self) -> None:
        self.closed = True
        for key in getattr(self, "_tokens", []):
            self.bus.token(key, False)
