"""An agent node on the in-memory transport, for the fast node tests."""

from cloverleaf.agents.link import LinkContext
from cloverleaf.agents.mesh_link import MeshLink
from cloverleaf.agents.node import AgentConfig, AgentNode
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.transport import MemoryTransport


def make_agent(scenario, vid, bus, **kw):
    team = tuple(v.id for v in scenario.vehicles)
    cfg = AgentConfig(vehicle_id=vid, mission="m", team=team, planner=scenario.planner_config(vid),
                      targets=tuple(t.id for t in scenario.targets), **kw)
    transport = MemoryTransport(bus)
    link = MeshLink(LinkContext.for_vehicle(scenario, vid, Keys("m"), transport))
    return AgentNode(cfg, transport, link)
