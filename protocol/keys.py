"""Zenoh key expressions, all built here. One mission name prefixes every key, so two
missions sharing a mesh (or a router) never see each other's messages."""

from __future__ import annotations

from dataclasses import dataclass

from cloverleaf.kernel.tables import NAME_RE, NAME_RULE
from cloverleaf.protocol.messages import Message, PlanMsg, StateMsg, StatusMsg, TargetMsg


def check_name(kind: str, name: str) -> str:
    if not NAME_RE.match(name):
        raise ValueError(f"{kind} name must be {NAME_RULE}, got {name!r}")
    return name


@dataclass(frozen=True)
class Keys:
    mission: str

    def __post_init__(self) -> None:
        check_name("mission", self.mission)

    @property
    def prefix(self) -> str:
        return f"cloverleaf/{self.mission}"

    def plan(self, vehicle: str = "*") -> str:
        return f"{self.prefix}/plan/{vehicle}"

    def state(self, vehicle: str = "*") -> str:
        return f"{self.prefix}/state/{vehicle}"

    def target(self, target: str = "*") -> str:
        return f"{self.prefix}/target/{target}"

    def detection(self, target: str = "*") -> str:
        """Where an image detector publishes what it sees (JSON, `protocol.detection`)."""
        return f"{self.prefix}/detection/{target}"

    def tick(self) -> str:
        return f"{self.prefix}/tick"

    def status(self, agent: str = "*") -> str:
        return f"{self.prefix}/status/{agent}"

    def alive(self, agent: str = "*") -> str:
        return f"{self.prefix}/alive/{agent}"

    def last_segment(self, key: str) -> str:
        """The vehicle/agent/target name a concrete key ends with."""
        return key.rsplit("/", 1)[-1]

    def for_message(self, msg: Message) -> str:
        """The one key a message may travel on: each key carries one type and names its subject."""
        if isinstance(msg, PlanMsg):
            return self.plan(msg.sender)
        if isinstance(msg, StateMsg):
            return self.state(msg.vehicle)
        if isinstance(msg, TargetMsg):
            return self.target(msg.target)
        if isinstance(msg, StatusMsg):
            return self.status(msg.sender)
        return self.tick()
