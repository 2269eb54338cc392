"""Fault injection on the receiving side of peer plans (`--plan-loss`, `--plan-delay`):
a deterministic pseudo-random loss pattern per agent, and a fixed hold per plan."""

from __future__ import annotations

import heapq
import random
import time
from collections.abc import Callable


class PlanFaults:
    def __init__(self, vehicle_id: str, loss: float, delay_s: float, deliver: Callable[[str, bytes], None]) -> None:
        self.loss, self.delay_s, self.deliver = loss, delay_s, deliver
        self.losses = 0
        self._held: list[tuple[float, int, str, bytes]] = []
        self._rng = random.Random(f"plan-loss-{vehicle_id}")
        self._count = 0

    def receive(self, key: str, payload: bytes) -> None:
        if "/plan/" in key and (self.loss or self.delay_s):
            if self._rng.random() < self.loss:
                self.losses += 1
                return
            if self.delay_s > 0:
                self._count += 1
                heapq.heappush(self._held, (time.monotonic() + self.delay_s, self._count, key, payload))
                return
        self.deliver(key, payload)

    def release_due(self) -> None:
        now = time.monotonic()
        while self._held and self._held[0][0] <= now:
            _, _, key, payload = heapq.heappop(self._held)
            self.deliver(key, payload)
