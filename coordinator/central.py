"""Central scheme: the centralised baseline, one joint NLP of every aircraft."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from cloverleaf.coordinator.scheme import Round, Scheme, Solve
from cloverleaf.kernel.plan import Plan


class Central(Scheme):
    """Not a decomposition: the run loop solves one NLP of the whole team (the paper's
    case-4 team cost), so it runs only where every aircraft is in one process."""

    name = "central"
    distributed = False
    joint = True

    @property
    def n_rounds(self) -> int:
        return 1

    def round(self, team: Sequence[str], position: int, round_index: int) -> Round:
        return Round(replans=True, waits_for=(), against=None)

    def cycle(self, order: Sequence[str], previous: Mapping[str, Plan], solve: Solve) -> dict[str, Plan]:
        raise NotImplementedError("the central scheme plans jointly: the run loop calls the joint planner")
