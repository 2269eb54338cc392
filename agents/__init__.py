"""One aircraft's agent: the planner (objective, transcription, solver pair), the central
baseline, the fallback rules, the vehicle links and the agent process's node.

Each name is imported on first use (`__getattr__`), so importing one module of the
package does not import them all (`cloverleaf --help` stays light)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from cloverleaf.kernel.lazy import exports

if TYPE_CHECKING:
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

_WHERE = {
    "AgentConfig": "cloverleaf.agents.config",
    "AgentNode": "cloverleaf.agents.node",
    "CentralAgent": "cloverleaf.agents.runtime",
    "CentralPlanner": "cloverleaf.agents.central",
    "JointResult": "cloverleaf.agents.central",
    "LINKS": "cloverleaf.agents.links",
    "LinkContext": "cloverleaf.agents.link",
    "LinkHealth": "cloverleaf.agents.link",
    "PlanResult": "cloverleaf.agents.planner",
    "Planner": "cloverleaf.agents.planner",
    "PlanningAgent": "cloverleaf.agents.runtime",
    "VehicleLink": "cloverleaf.agents.link",
    "loiter_plan": "cloverleaf.agents.runtime",
    "open_link": "cloverleaf.agents.links",
}

__getattr__ = exports(__name__, _WHERE)
