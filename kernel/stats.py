"""Counters of one agent's planning, shared by the agent, the wire and the run record."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class SolveStats:
    solve_times_s: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    replans: int = 0
    failed_solves: int = 0
    fallbacks: int = 0
    safe_loiters: int = 0
    unconverged: int = 0  # failed solves whose (feasible enough) iterate was flown
