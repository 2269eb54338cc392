"""One aircraft's agent: the planner (objective, transcription, solver pair), the central
baseline, the fallback rules, the vehicle links and the agent process's node."""

from agents.central import CentralPlanner, JointResult
from agents.config import AgentConfig
from agents.link import LinkContext, LinkHealth, VehicleLink
from agents.links import LINKS, open_link
from agents.node import AgentNode
from agents.planner import Planner, PlanResult
from agents.runtime import PlanningAgent, loiter_plan

__all__ = [
    "LINKS",
    "AgentConfig",
    "AgentNode",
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
