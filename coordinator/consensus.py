"""Consensus scheme: simultaneous rounds."""

from __future__ import annotations

from collections.abc import Sequence

from cloverleaf.coordinator.scheme import Round, Scheme


def consensus_updates(round_index: int, position: int) -> bool:
    """Whether the agent at `position` re-plans in `round_index` of a consensus cycle.

    Round 0: everyone (Jacobi on the previous cycle's plans). Later rounds alternate
    halves of the team, so two agents never swap the same pass back and forth.
    """
    return round_index == 0 or (position + round_index) % 2 == 0


class Consensus(Scheme):
    """Round 0: every agent plans at once from the previous cycle's plans; each later
    round, alternate halves of the team re-plan from the previous round's plans."""

    name = "consensus"

    @property
    def n_rounds(self) -> int:
        return self.rounds

    def round(self, team: Sequence[str], position: int, round_index: int) -> Round:
        if round_index == 0:
            return Round(replans=True, waits_for=(), against=None)
        peers = tuple(p for i, p in enumerate(team) if i != position)
        return Round(replans=consensus_updates(round_index, position), waits_for=peers, against=round_index - 1)
