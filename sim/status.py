"""The agents' final status messages turned into the run record's solve statistics."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

from cloverleaf.kernel.stats import SolveStats
from cloverleaf.protocol.messages import StatusMsg

log = logging.getLogger(__name__)


class AgentsNotReady(RuntimeError):
    """The mission did not start: these agents never reported ready."""

    def __init__(self, missing: list[str], waited_s: float) -> None:
        super().__init__(f"the mission did not run: agent(s) {', '.join(missing)} not ready within {waited_s:.0f} s")
        self.missing = missing


def collect_stats(team: tuple[str, ...], status: Mapping[str, StatusMsg]) -> dict[str, SolveStats]:
    stats = {}
    for vid in team:
        st = status.get(vid)
        if st is None:
            log.warning("no status at all from %s: its solve statistics are missing", vid)
            stats[vid] = SolveStats()
            continue
        if st.state != "final":
            # an agent that died keeps the counts of its last interim status (sent every
            # second); only its solve times travel in the final one
            log.warning("no final status from %s: its counts are from its last status at t=%.1f s, "
                        "its solve times are missing", vid, st.t_s)
            stats[vid] = SolveStats(replans=st.replans, failed_solves=st.failed_solves, fallbacks=st.fallbacks,
                                    safe_loiters=st.safe_loiters, unconverged=st.unconverged)
            continue
        stats[vid] = SolveStats(solve_times_s=[float(x) / 1e3 for x in st.solve_ms],
                                iterations=[int(x) for x in st.iterations], replans=st.replans,
                                failed_solves=st.failed_solves, fallbacks=st.fallbacks, safe_loiters=st.safe_loiters,
                                unconverged=st.unconverged)
    return stats


def observed_membership(sim_events: list[dict[str, Any]], status: Mapping[str, StatusMsg]) -> list[dict[str, Any]]:
    """The simulator's membership events and every agent's, as the agents reported them."""
    observed = list(sim_events)
    for vid, st in status.items():
        observed += [{"observer": vid, "agent": a, "alive": al, "t_s": t, "wall_s": w} for a, al, t, w in st.events]
    return observed

