"""The agents as the simulator sees them: who is in the team (membership tokens), who
has reported ready, each one's state changes and last status, and at the end the run
record's solve statistics and membership events from their status messages."""

from __future__ import annotations

import logging
import time
from typing import Any

from cloverleaf.kernel.eventlog import EventLog
from cloverleaf.kernel.stats import SolveStats
from cloverleaf.protocol.messages import StatusMsg

log = logging.getLogger(__name__)


class AgentsNotReady(RuntimeError):
    """The mission did not start: these agents never reported ready."""

    def __init__(self, missing: list[str], waited_s: float) -> None:
        super().__init__(f"the mission did not run: agent(s) {', '.join(missing)} not ready within {waited_s:.0f} s")
        self.missing = missing


class TeamStatus:
    def __init__(self, team: tuple[str, ...], event_log: EventLog) -> None:
        self.team, self.log = team, event_log
        self.alive: set[str] = set()
        self.ready: set[str] = set()  # alive agents that have reported since they (re)appeared
        self.status: dict[str, StatusMsg] = {}
        self.membership: list[dict[str, Any]] = []  # the simulator's own observations
        self.agent_states: list[tuple[float, str, str]] = []  # (mission s, agent, new state)
        self.released_at: dict[str, float] = {}  # mission time a "released" status arrived
        self.contradicted_releases = 0  # "released" statuses its sender's later plans disproved

    def membership_change(self, agent: str, alive: bool, t_s: float) -> None:
        if agent not in self.team or alive == (agent in self.alive):
            return
        (self.alive.add if alive else self.alive.discard)(agent)
        if not alive:
            self.ready.discard(agent)
        self.membership.append({"observer": "sim", "agent": agent, "alive": alive, "t_s": t_s, "wall_s": time.time()})
        self.log.write("membership", agent=agent, alive=alive, t_s=t_s)
        (log.warning if not alive or t_s > 0 else log.info)(
            "t=%.1f s: %s %s the team", t_s, agent, "joined" if alive else "left")

    def on_status(self, msg: StatusMsg, t_s: float) -> None:
        last = self.status.get(msg.sender)
        if last is None or last.state != msg.state:
            self.agent_states.append((round(t_s, 3), msg.sender, msg.state))
        self.status[msg.sender] = msg
        if msg.state == "released":  # its pilot has the vehicle: not waited for
            self.ready.discard(msg.sender)
            self.released_at.setdefault(msg.sender, t_s)
        elif msg.sender in self.alive and msg.state != "final":
            self.ready.add(msg.sender)
            self.released_at.pop(msg.sender, None)

    def on_plan(self, sender: str, plan_t_s: float) -> None:
        """A released agent does not plan: a plan it made after its "released" status came
        proves the status false (forged, without TLS), and it is waited for again."""
        t = self.released_at.get(sender)
        if t is not None and plan_t_s > t and sender in self.alive:
            del self.released_at[sender]
            self.ready.add(sender)
            self.contradicted_releases += 1
            log.warning("%s planned at t=%.1f s after a 'released' status at t=%.1f s: the status was false", sender,
                        plan_t_s, t)

    def expected(self) -> list[str]:
        """The agents a lockstep cycle waits for: alive and reporting."""
        return [v for v in self.team if v in self.alive and v in self.ready]

    def not_ready(self, late: set[str]) -> list[str]:
        return [v for v in self.team if v not in late and v not in self.ready]

    def all_final(self, among: list[str] | None = None) -> bool:
        """Has every expected agent (or every one `among`) sent its final status?"""
        return all(self.status.get(v) is not None and self.status[v].state == "final"
                   for v in (self.expected() if among is None else among))

    def dropped_messages(self) -> dict[str, int | None]:
        return {v: (self.status[v].dropped_messages if v in self.status else None) for v in self.team}

    def solve_stats(self) -> dict[str, SolveStats]:
        """Each agent's solve statistics, from its final status (or its last one)."""
        stats = {}
        for vid in self.team:
            st = self.status.get(vid)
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
                                    failed_solves=st.failed_solves, fallbacks=st.fallbacks,
                                    safe_loiters=st.safe_loiters, unconverged=st.unconverged)
        return stats

    def observed_membership(self) -> list[dict[str, Any]]:
        """The simulator's membership events and every agent's, as the agents reported them."""
        observed = list(self.membership)
        for vid, st in self.status.items():
            observed += [{"observer": vid, "agent": a, "alive": al, "t_s": t, "wall_s": w}
                         for a, al, t, w in st.events]
        return observed
