"""What an agent believes of its peers: a plan that makes its solve fail (and the solve
succeeds without it) is not fused again, and counted; a 'released' status its sender's
own later plan disproves is undone (in memory, a fast test)."""

import dataclasses

import numpy as np
import pytest

from cloverleaf.agents.link import LinkContext
from cloverleaf.agents.mesh_link import MeshLink
from cloverleaf.agents.node import AgentConfig, AgentNode
from cloverleaf.kernel.plan import VehicleState
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.kernel.target_filter import Fix
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.messages import PlanMsg
from cloverleaf.protocol.transport import MemoryBus, MemoryTransport


@pytest.fixture(scope="module")
def case4(scenario_dir):
    return load_scenario(scenario_dir / "case4.toml")


def agent_with_a_peer(case4):
    """uav2 at t = 0 with the target known and uav1's plan in hand."""
    transport = MemoryTransport(MemoryBus())
    cfg = AgentConfig(vehicle_id="uav2", mission="m", team=("uav1", "uav2"), planner=case4.planner_config("uav2"),
                      targets=("tgt1",))
    node = AgentNode(cfg, transport, MeshLink(LinkContext.for_vehicle(case4, "uav2", Keys("m"), transport)))
    node.state = VehicleState(0.0, case4.vehicles[1].initial_state(), 0.0, (0.0, 0.0))
    node.targets.add("tgt1", Fix(t_s=0.0, pos_ne_m=(0.0, 0.0), vel_ne_m_s=(0.0, 0.0)))
    x1 = case4.vehicles[0].initial_state()
    t = np.linspace(0.0, 20.0, 11)
    states = np.column_stack([x1[0] + 20.0 * t, np.full(11, x1[1]), np.full(11, 20.0), np.zeros(11)])
    peer = PlanMsg(sender="uav1", seq=5, t_s=0.0, cycle=0, round=0, t_nodes_s=t, states=states,
                   controls=np.zeros((11, 2)), wind_ne_m_s=(0.0, 0.0), alt_m=91.44,
                   camera=case4.vehicles[0].camera.pack())
    node.peers.membership("uav1", True, 0.0)
    node.peers.add(peer)
    return node, peer


def test_a_plan_that_makes_the_solve_fail_is_not_fused_again(case4, monkeypatch):
    node, peer = agent_with_a_peer(case4)
    planner = node.agent.planner
    real = planner.solve

    def poisoned(x0, t0, tracks, wind, peer_plans=(), **kw):
        res = real(x0, t0, tracks, wind, peer_plans, **kw)
        return dataclasses.replace(res, success=False, status="poisoned") if peer_plans else res

    monkeypatch.setattr(planner, "solve", poisoned)
    peers = node.peers.plans(0.0, 0, 0, 4)
    assert len(peers) == 1
    node.plan_and_publish(0.0, peers, 0, 0)
    assert node.agent.last_result.success and node.agent.consecutive_failures == 0  # flew the plan made alone
    assert dict(node.refused())["peer plan made the solve fail"] == 1
    assert node.peers.plans(0.0, 0, 0, 4) == []  # never fused again
    later = dataclasses.replace(peer, seq=6, cycle=1, t_s=2.0, t_nodes_s=peer.t_nodes_s + 2.0)
    node.peers.add(later)
    assert len(node.peers.plans(2.0, 1, 0, 4)) == 1  # the peer's next plan is judged on its own


def test_a_failure_the_peers_did_not_cause_blames_nobody(case4, monkeypatch):
    node, _ = agent_with_a_peer(case4)
    real = node.agent.planner.solve

    def broken(*args, **kw):
        res = real(*args, **kw)
        return dataclasses.replace(res, success=False, status="broken")

    monkeypatch.setattr(node.agent.planner, "solve", broken)
    node.plan_and_publish(0.0, node.peers.plans(0.0, 0, 0, 4), 0, 0)
    assert "peer plan made the solve fail" not in dict(node.refused())
    assert len(node.peers.plans(0.0, 0, 0, 4)) == 1


def test_a_release_disproved_by_a_later_plan_is_undone(case4):
    node, peer = agent_with_a_peer(case4)
    assert node.peers.set_released("uav1", True, 4.0)
    assert not node.peers.active("uav1")
    node.peers.add(dataclasses.replace(peer, seq=9, cycle=2, t_s=4.0, t_nodes_s=peer.t_nodes_s + 4.0))
    assert not node.peers.active("uav1")  # a plan of the same instant proves nothing
    node.peers.add(dataclasses.replace(peer, seq=10, cycle=3, t_s=6.0, t_nodes_s=peer.t_nodes_s + 6.0))
    assert node.peers.active("uav1") and dict(node.refused())["release contradicted by a later plan"] == 1

