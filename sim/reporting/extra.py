"""A run's figures beyond the sampled truth: what the recorder, the simulator process
and the launcher add to the run record.

Every field is optional: a one-process run has only the recorder's; a record of a
launch has the simulator's and the launcher's too. In record.json it is the `extra`
object, one key per field that is set, in this order; keys this version does not know
are kept as they were.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np


@dataclass
class RunExtra:
    # the recorder's (every run): how far each flown plan's predicted footprint was from the
    # camera's, and each flight-model airframe's own figures
    footprint_err_m: dict[str, list[float]] | None = None
    flight_model: dict[str, dict[str, Any]] | None = None
    # camera detections only (`sim.truth.cameras`): the team's estimate and its detections
    estimation: dict[str, Any] | None = None
    # the simulator process's: the vehicle side
    target_fixes: dict[str, Any] | None = None
    agent_states: list[tuple[float, str, str]] | None = None  # (mission s, agent, its new state)
    mavlink: dict[str, dict[str, int]] | None = None  # per vehicle, when flown through MAVLink
    vehicle_events: dict[str, Any] | None = None  # per vehicle: modes, commands, heartbeats
    # ... the mesh side
    membership_observed: list[dict[str, Any]] | None = None  # the simulator's and every agent's
    clock: str | None = None
    speed: float | None = None
    startup_s: float | None = None
    sim_dropped_messages: int | None = None
    missing_plans: int | None = None
    plan_latency_ms: dict[str, float | int | None] | None = None
    agent_dropped_messages: dict[str, int | None] | None = None
    sim_refused: dict[str, int] | None = None  # what the simulator dropped, by reason (protocol.inbox)
    agent_refused: dict[str, dict[str, int]] | None = None  # each agent's, from its last status
    # each agent's autopilot commands {sent, acked, refused, unanswered}, from its last status
    # (only agents flying through an autopilot link)
    commands: dict[str, dict[str, int]] | None = None
    # ... where the mission stopped, when it stopped before its duration (unset: it completed,
    # as in every record older than these fields)
    completed: bool | None = None
    ended_at_s: float | None = None  # mission time reached
    stop_reason: str | None = None  # e.g. "received SIGTERM", "launcher gone"
    # the launcher's
    faults: list[dict[str, Any]] | None = None
    logs: str | None = None
    other: dict[str, Any] = field(default_factory=dict)  # keys of a record this version does not know

    def to_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "other"}
        return {**{k: v for k, v in out.items() if v is not None}, **self.other}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunExtra:
        known = {f.name for f in fields(cls)} - {"other"}
        extra = cls(**{k: v for k, v in d.items() if k in known}, other={k: v for k, v in d.items() if k not in known})
        if extra.agent_states is not None:
            extra.agent_states = [(float(t), str(a), str(s)) for t, a, s in extra.agent_states]
        return extra

    def interruption(self, duration_s: float) -> dict[str, Any] | None:
        """{at_s, of_s, why} when the mission stopped before its duration, else None."""
        if self.completed is not False:
            return None
        return {"at_s": self.ended_at_s, "of_s": duration_s, "why": self.stop_reason or "stopped early"}

    def mesh_figures(self) -> dict[str, Any]:
        """A launch summary's "mesh" block: every figure but those summarised elsewhere (the
        footprint errors and flight model in the summary, the membership events in their
        own block); of the vehicle events the modes, heartbeats, reboots and link drops
        (the commands stay in the record)."""
        own = ("footprint_err_m", "flight_model", "membership_observed", "vehicle_events", "commands")
        out = {k: v for k, v in self.to_dict().items() if k not in own}
        out["vehicle_modes"] = {v: {"modes": e["modes"], "heartbeats": e["heartbeats"],
                                    **{k: e[k] for k in ("reboots", "links") if e.get(k)}}
                                for v, e in (self.vehicle_events or {}).items()}
        return out


def latency_ms(latencies_s: list[float]) -> dict[str, float | int | None]:
    """Median and p99 of the plan messages' latency, publish to the simulator's intake."""
    if not latencies_s:
        return {"n": 0, "median": None, "p99": None}
    ms = np.asarray(latencies_s) * 1e3
    return {"n": len(ms), "median": float(np.median(ms)), "p99": float(np.percentile(ms, 99))}
