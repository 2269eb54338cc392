"""What a coordination scheme is (docs/design.md §6): the rules of who plans, in which round,
against whose plans — asked alike by the one-process loop, the agents and the simulator.

A cycle is one replan instant; it has `n_rounds` rounds. In each round every agent
either re-plans against its peers' plans of a given round of this cycle (falling back to
their newest plan from an earlier cycle where that has not arrived), or carries its own
plan of the previous round forward. Distributed agents wait (bounded) for the plans they
are told to wait for; the simulator flies each agent's plan of the final round. A scheme
does no I/O. New schemes subclass `Scheme` in a module of their own in this package; the
registry (`coordinator.registry`) finds them by their `name`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import ClassVar

from cloverleaf.kernel.plan import Plan

Solve = Callable[[str, Sequence[Plan]], Plan]


@dataclass(frozen=True)
class Round:
    """What the agent at one position does in one round of a cycle."""

    replans: bool  # False: publish its previous round's plan again for this round
    waits_for: tuple[str, ...]  # peers whose plan of round `against` it waits for (bounded)
    against: int | None  # peers' plans of this cycle's round `against`; None: earlier cycles only


class Scheme(ABC):
    """One coordination scheme; `rounds` is the scenario's `consensus_rounds` (schemes
    with a fixed round count ignore it)."""

    name: ClassVar[str]
    distributed: ClassVar[bool] = True  # False: needs every aircraft in one process (`cloverleaf run`)
    joint: ClassVar[bool] = False  # True: one NLP of every aircraft instead of one per agent

    def __init__(self, rounds: int = 2) -> None:
        if rounds < 1:
            raise ValueError(f"a cycle needs at least one round, got {rounds}")
        self.rounds = rounds

    @property
    @abstractmethod
    def n_rounds(self) -> int:
        """Rounds per cycle."""

    @property
    def final_round(self) -> int:
        """The round whose plans are flown."""
        return self.n_rounds - 1

    @abstractmethod
    def round(self, team: Sequence[str], position: int, round_index: int) -> Round:
        """What `team[position]` does in round `round_index` of a cycle."""

    def schedule_offset_s(self, position: int, team_size: int, replan_s: float) -> float:
        """Realtime clock: how far into each replan period this agent plans."""
        return 0.0

    def cycle(self, order: Sequence[str], previous: Mapping[str, Plan], solve: Solve) -> dict[str, Plan]:
        """One cycle in one process: the same rules, run in priority order; `previous` holds
        each agent's plan of the last cycle. Returns every agent's plan of the final round."""
        rounds: list[dict[str, Plan]] = []
        for r in range(self.n_rounds):
            this: dict[str, Plan] = {}
            rounds.append(this)
            for pos, aid in enumerate(order):
                step = self.round(order, pos, r)
                if not step.replans:
                    this[aid] = rounds[r - 1][aid] if r else previous[aid]
                    continue
                source = rounds[step.against] if step.against is not None else {}
                peers = [source.get(pid, previous.get(pid)) for pid in order if pid != aid]
                this[aid] = solve(aid, [p for p in peers if p is not None])
        return {**previous, **rounds[-1]}
