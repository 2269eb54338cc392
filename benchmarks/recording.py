"""A planning agent that keeps every problem it solved, so a benchmark can solve it again."""

from __future__ import annotations

from cloverleaf.agents.runtime import PlanningAgent


class RecordingAgent(PlanningAgent):
    """`problems` holds (x0, t0_s, tracks, wind_ne, peer_plans, warm plan) per replan, in order."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.problems = []

    def replan(self, x0, t0_s, tracks, wind_ne, peer_plans=(), pull=None):
        # (the benchmarks replay single-target scenarios, where there is no pull to record)
        self.problems.append((x0.copy(), t0_s, list(tracks), wind_ne.copy(), list(peer_plans), self.last_good))
        return super().replan(x0, t0_s, tracks, wind_ne, peer_plans, pull)
