"""Agent and simulator nodes over the in-memory transport (fast; the real mesh is
exercised by test_mesh_processes.py)."""

import threading

import numpy as np
import pytest
from _messages import samples

from agents.node import AgentConfig, AgentNode
from cloverleaf.scenario import load_scenario
from protocol.codec import decode, encode
from protocol.keys import Keys
from protocol.messages import PlanMsg, StateMsg, TargetMsg, TickMsg
from protocol.transport import MemoryBus, MemoryTransport
from sim.node import SimConfig, SimNode
from sim.summary import summarize


@pytest.fixture(scope="module")
def case4(scenario_dir):
    return load_scenario(scenario_dir / "case4.toml")


def make_agent(scenario, vid, bus, **kw):
    team = tuple(v.id for v in scenario.vehicles)
    cfg = AgentConfig(vehicle_id=vid, mission="m", team=team, planner=scenario.planner_config(vid), **kw)
    return AgentNode(cfg, MemoryTransport(bus))


def test_malformed_and_misaddressed_messages_are_counted_and_dropped(case4):
    bus = MemoryBus()
    agent = make_agent(case4, "uav2", bus)
    keys = Keys("m")
    agent.handle(keys.plan("uav1"), b"\x00garbage")
    agent.handle(keys.tick(), encode(samples()["plan"])[:40])
    forged = PlanMsg.from_plan(samples()["plan"].to_plan(), sender="uav1", seq=1, cycle=0, round=0)
    agent.handle(keys.plan("uav3"), encode(forged))  # uav1's plan on another key
    assert agent.dropped == 3
    assert not any(agent.history.values())
    agent.handle(keys.plan("uav1"), encode(forged))
    assert len(agent.history["uav1"]) == 1


def test_sequential_agent_waits_for_its_predecessor_but_not_forever(case4):
    bus = MemoryBus()
    keys = Keys("m")
    seen = []
    MemoryTransport(bus).subscribe(keys.plan(), lambda k, p: seen.append(decode(p)))
    agent = make_agent(case4, "uav2", bus, peer_wait_s=0.3)
    thread = threading.Thread(target=agent.run, kwargs={"max_wall_s": 5.0})
    thread.start()
    sim = MemoryTransport(bus)
    x = case4.vehicles[1].initial_state()
    sim.publish(keys.state("uav2"), encode(StateMsg(sender="sim", seq=1, t_s=0.0, vehicle="uav2", state=x,
                                                    bank_rad=0.0, wind_ne_m_s=(0.0, 0.0))))
    sim.publish(keys.target("tgt1"), encode(TargetMsg(sender="sim", seq=2, t_s=0.0, target="tgt1",
                                                      pos_ne_m=(0.0, 0.0), vel_ne_m_s=(0.0, 0.0))))
    sim.publish(keys.tick(), encode(TickMsg(sender="sim", seq=3, t_s=0.0, cycle=0)))
    thread.join(timeout=0.15)
    assert not seen  # still waiting for uav1's plan
    thread.join(timeout=3.0)
    assert [m.sender for m in seen] == ["uav2"] and seen[0].cycle == 0
    np.testing.assert_allclose(seen[0].states[0], x)
    sim.publish(keys.tick(), encode(TickMsg(sender="sim", seq=4, t_s=2.0, cycle=0, final=True)))
    thread.join(timeout=3.0)
    assert not thread.is_alive()


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["sequential", "consensus"])
def test_in_memory_mesh_matches_one_process_loop(case4, scheme):
    """Same planner, same order, same plans: the lockstep mesh flies the same mission."""
    from dataclasses import replace

    from sim.closed_loop import run_closed_loop

    short = replace(case4.with_scheme(scheme), duration_s=30.0)
    bus = MemoryBus()
    agents = [make_agent(short, v.id, bus, scheme=scheme) for v in short.vehicles]
    sim = SimNode(short, SimConfig(mission="m", scheme=scheme), MemoryTransport(bus))
    threads = [threading.Thread(target=a.run, kwargs={"max_wall_s": 120}) for a in agents]
    for t in threads:
        t.start()
    rec = sim.run()
    for t in threads:
        t.join(10)
    ref_rec = run_closed_loop(short)
    mesh, ref = summarize(rec), summarize(ref_rec)
    assert mesh["replans"] == ref["replans"]
    assert mesh["coverage"] == pytest.approx(ref["coverage"], abs=0.01)
    np.testing.assert_allclose(rec.tracks["uav1"].states[:, -1], ref_rec.tracks["uav1"].states[:, -1], atol=1.0)
