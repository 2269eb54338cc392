"""Fault injection on the receiving side of peer plans: a deterministic pseudo-random
loss pattern per agent, and a fixed hold per plan. The settings are declared here once;
the command line's flags are generated from them."""

from __future__ import annotations

import heapq
import random
import time
from collections.abc import Callable
from dataclasses import dataclass

from cloverleaf.kernel.settings import setting


@dataclass(frozen=True, kw_only=True)
class PlanFaultSettings:
    plan_loss: float = setting(0.0, metavar="P", help="every agent drops this fraction of the peer plans it receives")
    plan_delay_s: float = setting(0.0, flag="--plan-delay", metavar="S",
                                  help="every agent holds each received peer plan this many wall seconds")


class PlanFaults:
    def __init__(self, vehicle_id: str, settings: PlanFaultSettings, deliver: Callable[[str, bytes], None]) -> None:
        self.loss, self.delay_s, self.deliver = settings.plan_loss, settings.plan_delay_s, deliver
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
