"""The message intake every process uses: the agent, the simulator and the mesh-fed link.

Transport callbacks only enqueue (a full queue counts a drop and returns); each key has a
token bucket ahead of the queue, so a flood on one key costs a counter increment per
message and never crowds out the others. The owner's thread drains the queue, bounded in
time so a flood never starves it, decodes each message (a malformed one is counted and
dropped), checks that it came on its own key (`Keys.for_message`) and that it is plausible
for the mission (`protocol.door`, when the owner gives one), and hands typed messages and
liveliness changes to its handlers. A handler returns False for a well-formed message that
is not for it: counted too. `refused` counts every drop by its reason.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable

from cloverleaf.protocol.codec import ProtocolError, decode
from cloverleaf.protocol.door import Door
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.messages import Message
from cloverleaf.protocol.transport import Transport

log = logging.getLogger(__name__)

DRAIN_BUDGET_S = 0.02  # longest one drain reads before its owner gets the thread back
# Per key: what a legitimate sender never exceeds (a fast lockstep run: ~40 plans/s per agent,
# a realtime simulator ~10 states/s per vehicle), and the burst a slow drain may see at once.
RATE_PER_KEY_HZ = 200.0
BURST_PER_KEY = 400.0
MAX_KEYS = 256  # keys with a bucket of their own; the rest share one

MessageHandler = Callable[[str, Message], bool]  # (key, message) -> accepted
MembershipHandler = Callable[[str, bool], None]  # (agent, alive)
Receive = Callable[[str, bytes], None]


class RateLimit:
    """Token buckets by key (transport threads call `allow`; it never blocks for long)."""

    def __init__(self, rate_hz: float = RATE_PER_KEY_HZ, burst: float = BURST_PER_KEY) -> None:
        self.rate_hz, self.burst = rate_hz, burst
        self._buckets: dict[str, list[float]] = {}  # key -> [tokens, last refill (monotonic)]
        self._lock = threading.Lock()

    def allow(self, key: str) -> bool:
        now = time.monotonic()
        with self._lock:
            bucket = self._buckets.get(key)
            if bucket is None:
                key = key if len(self._buckets) < MAX_KEYS else "*"
                bucket = self._buckets.setdefault(key, [self.burst, now])
            tokens = min(self.burst, bucket[0] + (now - bucket[1]) * self.rate_hz)
            bucket[1] = now
            if tokens < 1.0:
                bucket[0] = tokens
                return False
            bucket[0] = tokens - 1.0
            return True


class Inbox:
    def __init__(self, keys: Keys, on_message: MessageHandler, on_membership: MembershipHandler | None = None,
                 maxsize: int = 10000, door: Door | None = None) -> None:
        self.keys = keys
        self.on_message = on_message
        self.on_membership = on_membership
        self.door = door
        self._queue: queue.Queue[tuple[str, bytes | bool]] = queue.Queue(maxsize=maxsize)
        self._limit = RateLimit()
        self._counts_lock = threading.Lock()  # transport threads and the owner both count
        self.refused: Counter[str] = Counter()  # every drop, by reason
        self.dropped = 0  # all of them
        self.overflows = 0  # of those, the ones that found the queue full

    def _drop(self, reason: str) -> None:
        with self._counts_lock:
            self.dropped += 1
            self.refused[reason] += 1
            if reason == "queue full":
                self.overflows += 1

    # -- transport threads ----------------------------------------------------------
    def listen(self, transport: Transport, *key_exprs: str) -> None:
        for expr in key_exprs:
            transport.subscribe(expr, self.put)

    def watch(self, transport: Transport, key_expr: str) -> None:
        transport.watch_liveliness(key_expr, self._put_liveliness)

    def put(self, key: str, payload: bytes) -> None:
        if not self._limit.allow(key):
            self._drop("rate limit")
            return
        try:
            self._queue.put_nowait((key, payload))
        except queue.Full:
            self._drop("queue full")

    def _put_liveliness(self, key: str, alive: bool) -> None:
        try:
            self._queue.put_nowait((key, alive))
        except queue.Full:
            self._drop("queue full")

    # -- the owner's thread ---------------------------------------------------------
    def handle(self, key: str, payload: bytes) -> None:
        """Decode one message, check its key and hand it on (also for replies to queries)."""
        try:
            msg = decode(payload)
        except ProtocolError as exc:
            self._drop("malformed")
            log.debug("dropped malformed message on %s: %s", key, exc)
            return
        if key != self.keys.for_message(msg):
            self._drop("on a key not its own")
        elif self.door is not None and not self.door.admit(msg):
            self._drop(f"implausible: {self.door.last_reason}")
        elif not self.on_message(key, msg):
            self._drop("not for us")  # well formed and plausible, but not for this process

    def drain(self, timeout_s: float, receive: Receive | None = None) -> int:
        """Wait up to `timeout_s` for a first item, then take what else is there for at most
        DRAIN_BUDGET_S. `receive(key, payload)` (default `handle`) sees each message;
        liveliness changes go to the membership handler. Returns the items taken."""
        take = receive or self.handle
        taken = 0
        try:
            item = self._queue.get(timeout=timeout_s) if timeout_s > 0 else self._queue.get_nowait()
            deadline = time.monotonic() + DRAIN_BUDGET_S
            while True:
                key, body = item
                taken += 1
                if isinstance(body, bool):
                    if self.on_membership is not None:
                        self.on_membership(self.keys.last_segment(key), body)
                else:
                    take(key, body)
                if time.monotonic() >= deadline:
                    break
                item = self._queue.get_nowait()
        except queue.Empty:
            pass
        return taken
