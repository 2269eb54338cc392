"""Sequential scheme: priority order, block-coordinate descent."""

from __future__ import annotations

from collections.abc import Sequence

from cloverleaf.coordinator.scheme import Round, Scheme


class Sequential(Scheme):
    """Agent k plans against this cycle's plans of agents < k (waiting for them) and the
    latest plans of agents > k; in realtime the schedules are offset by priority, so each
    agent sees its predecessors' fresh plans."""

    name = "sequential"

    @property
    def n_rounds(self) -> int:
        return 1

    def round(self, team: Sequence[str], position: int, round_index: int) -> Round:
        return Round(replans=True, waits_for=tuple(team[:position]), against=0)

    def schedule_offset_s(self, position: int, team_size: int, replan_s: float) -> float:
        return position * replan_s / team_size
