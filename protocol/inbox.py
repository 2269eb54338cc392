"""The message intake every process uses: the agent, the simulator and the mesh-fed link.

Transport callbacks only enqueue (a full queue counts a drop and returns); the owner's
thread drains the queue, bounded in time so a flood never starves it, decodes each
message (a malformed one is counted and dropped), checks that it came on its own key
(`Keys.for_message`), and hands typed messages and liveliness changes to its handlers.
A handler returns False for a well-formed message that is not for it: counted too.
"""

from __future__ import annotations

import logging
import queue
import time
from collections.abc import Callable

from cloverleaf.protocol.codec import ProtocolError, decode
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.messages import Message
from cloverleaf.protocol.transport import Transport

log = logging.getLogger(__name__)

DRAIN_BUDGET_S = 0.02  # longest one drain reads before its owner gets the thread back

MessageHandler = Callable[[str, Message], bool]  # (key, message) -> accepted
MembershipHandler = Callable[[str, bool], None]  # (agent, alive)
Receive = Callable[[str, bytes], None]


class Inbox:
    def __init__(self, keys: Keys, on_message: MessageHandler, on_membership: MembershipHandler | None = None,
                 maxsize: int = 10000) -> None:
        self.keys = keys
        self.on_message = on_message
        self.on_membership = on_membership
        self._queue: queue.Queue[tuple[str, bytes | bool]] = queue.Queue(maxsize=maxsize)
        self.dropped = 0  # full queue, malformed, on a foreign key, or refused by the handler
        self.overflows = 0  # of those, the ones that found the queue full

    # -- transport threads ----------------------------------------------------------
    def listen(self, transport: Transport, *key_exprs: str) -> None:
        for expr in key_exprs:
            transport.subscribe(expr, self.put)

    def watch(self, transport: Transport, key_expr: str) -> None:
        transport.watch_liveliness(key_expr, self._put_liveliness)

    def put(self, key: str, payload: bytes) -> None:
        try:
            self._queue.put_nowait((key, payload))
        except queue.Full:
            self.dropped += 1
            self.overflows += 1

    def _put_liveliness(self, key: str, alive: bool) -> None:
        try:
            self._queue.put_nowait((key, alive))
        except queue.Full:
            self.dropped += 1
            self.overflows += 1

    # -- the owner's thread ---------------------------------------------------------
    def handle(self, key: str, payload: bytes) -> None:
        """Decode one message, check its key and hand it on (also for replies to queries)."""
        try:
            msg = decode(payload)
        except ProtocolError as exc:
            self.dropped += 1
            log.debug("dropped malformed message on %s: %s", key, exc)
            return
        if key != self.keys.for_message(msg) or not self.on_message(key, msg):
            self.dropped += 1  # well formed, but on a key that is not its own, or not for us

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
