"""Team coordination schemes (SPEC §6): who plans against which peer plans, in what order.

A scheme is given the agents in priority order, the plans of the previous cycle and a
`solve(agent_id, peer_plans) -> Plan` callback, and returns the cycle's plans. It does
no I/O, so the one-process loop and the distributed agents share the same rules.
"""

from __future__ import annotations

from typing import Callable, Mapping, Sequence

from agents.plan import Plan

Solve = Callable[[str, Sequence[Plan]], Plan]


def peers_of(agent_id: str, plans: Mapping[str, Plan]) -> list[Plan]:
    return [p for aid, p in plans.items() if aid != agent_id]


def sequential_cycle(order: Sequence[str], previous: Mapping[str, Plan], solve: Solve) -> dict[str, Plan]:
    """Priority order: agent k plans against this cycle's plans of agents < k and the
    latest (previous-cycle) plans of agents > k — block-coordinate descent."""
    plans = dict(previous)
    for aid in order:
        plans[aid] = solve(aid, peers_of(aid, plans))
    return plans


def consensus_updates(round_index: int, position: int) -> bool:
    """Whether the agent at `position` re-plans in `round_index` of a consensus cycle.

    Round 0: everyone (Jacobi on the previous cycle's plans). Later rounds alternate
    halves of the team, so two agents never swap the same pass back and forth.
    """
    return round_index == 0 or (position + round_index) % 2 == 0


def consensus_cycle(order: Sequence[str], previous: Mapping[str, Plan], solve: Solve, rounds: int) -> dict[str, Plan]:
    """Simultaneous rounds: each round every updating agent sees only the previous round."""
    plans = dict(previous)
    for r in range(rounds):
        snapshot = dict(plans)
        for pos, aid in enumerate(order):
            if consensus_updates(r, pos):
                plans[aid] = solve(aid, peers_of(aid, snapshot))
    return plans
