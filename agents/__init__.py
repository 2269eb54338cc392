"""One aircraft's agent: the planner (objective, transcription, solver pair), the central
baseline, the fallback rules, the vehicle links and the agent process's node."""

from cloverleaf.agents.central import CentralPlanner, JointResult
from cloverleaf.agents.config import AgentConfig
from cloverleaf.agents.link import LinkContext, LinkHealth, VehicleLink
from cloverleaf.agents.links import LINKS, open_link
from cloverleaf.agents.node import AgentNode
from cloverleaf.agents.planner import Planner, PlanResult
from cloverleaf.agents.runtime import CentralAgent, PlanningAgent, loiter_plan

__all__ = [
    "LINKS",
    "AgentConfig",
    "AgentNode",
    "CentralAgent",
    "CentralPlanner",
    "JointResult",
    "LinkContext",
    "LinkHealth",
    "PlanResult",
    "Planner",
    "PlanningAgent",
    "VehicleLink",
    "loiter_plan",
    "open_link",
]
