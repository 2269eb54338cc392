"""Agent and simulator nodes over the in-memory transport (fast; the real mesh is
exercised by test_launch.py)."""

import threading
import time

import numpy as np
import pytest
from _agent_nodes import make_agent
from _messages import samples

from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.protocol.codec import decode, encode
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.messages import PlanMsg, StateMsg, TargetMsg, TickMsg
from cloverleaf.protocol.transport import MemoryBus, MemoryTransport
from cloverleaf.sim.node import SimConfig, SimNode
from cloverleaf.sim.reporting.summary import summarize


@pytest.fixture(scope="module")
def case4(scenario_dir):
    return load_scenario(scenario_dir / "case4.toml")


def open_cycle_zero(scenario, bus, keys):
    """What the simulator sends uav2 at t = 0: its state, the target fix, the first tick."""
    sim = MemoryTransport(bus)
    x = scenario.vehicles[1].initial_state()
    sim.publish(keys.state("uav2"), encode(StateMsg(sender="sim", seq=1, t_s=0.0, vehicle="uav2", state=x,
                                                    bank_rad=0.0, wind_ne_m_s=(0.0, 0.0))))
    sim.publish(keys.target("tgt1"), encode(TargetMsg(sender="sim", seq=2, t_s=0.0, target="tgt1",
                                                      pos_ne_m=(0.0, 0.0), vel_ne_m_s=(0.0, 0.0))))
    sim.publish(keys.tick(), encode(TickMsg(sender="sim", seq=3, t_s=0.0, cycle=0)))
    return sim, x


def test_malformed_and_misaddressed_messages_are_counted_and_dropped(case4):
    bus = MemoryBus()
    agent = make_agent(case4, "uav2", bus)
    keys = Keys("m")
    agent.inbox.handle(keys.plan("uav1"), b"\x00garbage")
    agent.inbox.handle(keys.tick(), encode(samples()["plan"])[:40])
    forged = PlanMsg.from_plan(samples()["plan"].to_plan(), sender="uav1", seq=1, cycle=0, round=0)
    agent.inbox.handle(keys.plan("uav3"), encode(forged))  # uav1's plan on another key
    assert agent.dropped == 3
    assert not any(agent.peers.history.values())
    agent.inbox.handle(keys.plan("uav1"), encode(samples()["target"]))  # a target fix on a plan key
    agent.inbox.handle(keys.target("tgt1"), encode(samples()["tick"]))  # a tick on a target key
    assert agent.dropped == 5 and not agent.targets.any_ready() and agent.clock.pending is None
    agent.inbox.handle(keys.plan("uav1"), encode(forged))
    assert len(agent.peers.history["uav1"]) == 1


def test_sequential_agent_waits_for_its_predecessor_but_not_forever(case4):
    bus = MemoryBus()
    keys = Keys("m")
    seen = []
    MemoryTransport(bus).subscribe(keys.plan(), lambda k, p: seen.append(decode(p)))
    MemoryTransport(bus).declare_token(keys.alive("uav1"))  # the predecessor is up, but silent
    agent = make_agent(case4, "uav2", bus, peer_wait_s=0.3)
    thread = threading.Thread(target=agent.run, kwargs={"max_wall_s": 5.0})
    thread.start()
    sim, x = open_cycle_zero(case4, bus, keys)
    thread.join(timeout=0.15)
    assert not seen  # still waiting for uav1's plan
    thread.join(timeout=3.0)
    assert [m.sender for m in seen] == ["uav2"] and seen[0].cycle == 0
    np.testing.assert_allclose(seen[0].states[0], x)
    sim.publish(keys.tick(), encode(TickMsg(sender="sim", seq=4, t_s=2.0, cycle=0, final=True)))
    thread.join(timeout=3.0)
    assert not thread.is_alive()


def mesh_plans(scenario, scheme):
    cycles = round(scenario.duration_s / scenario.planner.replan_s)
    return cycles * len(scenario.vehicles) * (1 if scheme == "sequential" else scenario.planner.consensus_rounds)


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["sequential", "consensus"])
def test_in_memory_mesh_matches_one_process_loop(case4, scheme):
    """Same planner, same order, same plans: the lockstep mesh flies the same mission."""
    from dataclasses import replace

    from cloverleaf.closed_loop import run_closed_loop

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
    lat = rec.extra.plan_latency_ms
    assert lat["n"] == mesh_plans(short, scheme) and lat["median"] >= 0.0  # every plan was timed
    ref_rec = run_closed_loop(short)
    mesh, ref = summarize(rec), summarize(ref_rec)
    assert mesh["replans"] == ref["replans"]
    assert mesh["coverage"] == pytest.approx(ref["coverage"], abs=0.01)
    np.testing.assert_allclose(rec.tracks["uav1"].states[:, -1], ref_rec.tracks["uav1"].states[:, -1], atol=1.0)


def test_a_departed_predecessor_is_not_waited_for(case4):
    bus = MemoryBus()
    keys = Keys("m")
    seen = []
    MemoryTransport(bus).subscribe(keys.plan(), lambda k, p: seen.append(decode(p)))
    uav1 = MemoryTransport(bus)
    uav1.declare_token(keys.alive("uav1"))
    agent = make_agent(case4, "uav2", bus, peer_wait_s=30.0)
    uav1.close()  # its liveliness token goes: it left the team
    thread = threading.Thread(target=agent.run, kwargs={"max_wall_s": 5.0})
    thread.start()
    sim, _x = open_cycle_zero(case4, bus, keys)
    deadline = time.monotonic() + 3.0
    while not seen and time.monotonic() < deadline:
        time.sleep(0.02)
    assert seen and seen[0].sender == "uav2"  # well before the 30 s peer wait
    assert ("uav1", False) in [(a, alive) for a, alive, _, _ in agent.peers.events]
    sim.publish(keys.tick(), encode(TickMsg(sender="sim", seq=4, t_s=2.0, cycle=0, final=True)))
    thread.join(timeout=3.0)


def test_late_joiner_fetches_the_latest_plans(case4):
    bus = MemoryBus()
    keys = Keys("m")
    plan = PlanMsg.from_plan(samples()["plan"].to_plan(), sender="uav1", seq=5, cycle=3, round=0)
    MemoryTransport(bus).serve(keys.plan("uav1"), lambda: encode(plan))
    agent = make_agent(case4, "uav2", bus)
    assert agent.fetch_latest_plans(0.1) == 1
    assert agent.peers.history["uav1"][-1].cycle == 3


def test_fuzz_100k_messages_into_an_agent_every_drop_counted(case4):
    """Random bytes and mutations of valid messages through the agent's own subscription
    path: nothing raises, and every message is either accepted or counted as dropped."""
    import random

    from cloverleaf.protocol.codec import ProtocolError

    bus = MemoryBus()
    agent = make_agent(case4, "uav2", bus, queue_size=200_000)
    keys = Keys("m")
    valid = [encode(m) for m in samples().values()]
    rng = random.Random(11)
    topics = [keys.plan("uav1"), keys.state("uav2"), keys.target("tgt1"), keys.tick()]
    fuzzer = MemoryTransport(bus)
    n, decodable = 100_000, 0
    for i in range(n):
        base = bytearray(rng.choice(valid))
        kind = i % 4
        if kind == 0:
            data = bytes(rng.getrandbits(8) for _ in range(rng.randrange(1, 64)))
        elif kind == 1:
            data = bytes(base[: rng.randrange(len(base))])
        else:
            for _ in range(1 + kind):
                base[rng.randrange(len(base))] = rng.getrandbits(8)
            data = bytes(base)
        try:
            decode(data)
            decodable += 1
        except ProtocolError:
            pass
        fuzzer.publish(rng.choice(topics), data)
    handled = 0
    for inbox in (agent.inbox, agent.link.inbox):  # the state topic is the mesh link's
        while taken := inbox.drain(0.0):
            handled += taken
    overflows = agent.inbox.overflows + agent.link.inbox.overflows  # the link's state queue is short
    # a flood on one key is cut ahead of the queue (per-key rate limit): counted, never queued
    limited = agent.inbox.refused["rate limit"] + agent.link.inbox.refused["rate limit"]
    assert limited > 0
    assert handled + overflows + limited == n + 1  # and the agent's own liveliness token
    assert agent.dropped >= n - decodable  # every undecodable message was counted


def test_the_simulator_does_not_fly_a_mission_without_its_agents(case4):
    from cloverleaf.sim.status import AgentsNotReady

    sim = SimNode(case4, SimConfig(mission="m", ready_timeout_s=0.3), MemoryTransport(MemoryBus()))
    with pytest.raises(AgentsNotReady, match="uav1, uav2 not ready") as err:
        sim.run()
    assert err.value.missing == ["uav1", "uav2"]


def test_an_agent_whose_solves_fail_asks_its_link_to_loiter(case4):
    """The vehicle-link contract's `loiter`: with no good plan to fall back on, the agent
    hands the aircraft to the link's safe loiter (through MAVLink: the autopilot's own
    circle over the guided point, tests/test_sim_autopilot.py) and counts it."""
    bus = MemoryBus()
    keys = Keys("m")
    agent = make_agent(case4, "uav2", bus)
    calls = []
    agent.link.fly = lambda plan, hold: calls.append(("fly", hold))
    agent.link.loiter = lambda plan, hold: calls.append(("loiter", hold))
    planner = agent.agent.planner
    planner.solve = lambda x0, t0_s, tracks, wind_ne, *a, **k: planner._failed("forced", 0.0, x0, t0_s + np.arange(
        planner.cfg.n_nodes) * planner.cfg.seg_s, wind_ne)
    MemoryTransport(bus).declare_token(keys.alive("uav1"))
    thread = threading.Thread(target=agent.run, kwargs={"max_wall_s": 5.0})
    thread.start()
    sim, _ = open_cycle_zero(case4, bus, keys)
    deadline = time.monotonic() + 4.0
    while not calls and time.monotonic() < deadline:
        time.sleep(0.02)
    sim.publish(keys.tick(), encode(TickMsg(sender="sim", seq=4, t_s=2.0, cycle=0, final=True)))
    thread.join(timeout=5.0)
    assert calls and calls[0] == ("loiter", (0.0, 0.0))  # over the target
    assert agent.agent.stats.safe_loiters == 1 and agent.agent.stats.failed_solves == 1


def test_a_peer_whose_clock_disagrees_is_reported_and_a_released_peer_is_not_planned_against(case4):
    from cloverleaf.protocol.messages import StatusMsg

    bus = MemoryBus()
    agent = make_agent(case4, "uav2", bus)
    keys = Keys("m")
    plan = samples()["plan"].to_plan()
    late = PlanMsg.from_plan(plan, sender="uav1", seq=1, cycle=0, round=0, sent_unix_s=time.time() - 3.0)
    agent.inbox.handle(keys.plan("uav1"), encode(late))
    assert agent.clocks.reports == 1 and "uav1 host" in agent.clocks.note()
    agent.inbox.handle(keys.plan("uav1"), encode(PlanMsg.from_plan(plan, sender="uav1", seq=2, cycle=0, round=0,
                                                                   sent_unix_s=time.time())))
    assert agent.clocks.note() == "" and agent.clocks.reports == 1  # agrees again: reported once
    agent.peers.membership("uav1", True, 0.0)
    t0 = float(plan.t_s[0])
    assert len(agent.peers.plans(t0, 1, None, 1)) == 1
    agent.inbox.handle(keys.status("uav1"), encode(StatusMsg(sender="uav1", seq=3, t_s=1.0, state="released")))
    assert agent.peers.plans(t0, 1, None, 1) == [] and agent.peers.missing(("uav1",), 0, 0) == []
    agent.inbox.handle(keys.status("uav1"), encode(StatusMsg(sender="uav1", seq=4, t_s=2.0, state="planning")))
    assert len(agent.peers.plans(t0, 1, None, 1)) == 1


def test_noisy_dropped_and_lost_fixes_are_filtered_and_a_lost_target_is_held(case4, tmp_path):
    """The simulator as a noisy target source (5 m, 1 in 4 fixes lost, none from 30 to 60 s):
    the agents' filter carries the team through, and each agent reports the target lost
    (no fix for 10 s) and found again."""
    from dataclasses import replace

    from cloverleaf.sim.truth.fixes import FixOptions

    bus = MemoryBus()
    agents = [make_agent(case4, v.id, bus, event_log=str(tmp_path / f"{v.id}.jsonl")) for v in case4.vehicles]
    fixes = FixOptions(noise_m=5.0, dropout=0.25, outages=((30.0, 60.0),))
    sim = SimNode(replace(case4), SimConfig(mission="m", fixes=fixes), MemoryTransport(bus))
    threads = [threading.Thread(target=a.run, kwargs={"max_wall_s": 120}) for a in agents]
    for t in threads:
        t.start()
    rec = sim.run()
    for t in threads:
        t.join(10)
    s = summarize(rec)
    assert rec.extra.target_fixes["dropped"] > 15 and rec.extra.target_fixes["published"] > 20
    assert s["coverage"] >= 0.85 and s["replans"] >= 90, (s["coverage"], s["replans"])
    for a in agents:
        events = [e for e in (tmp_path / f"{a.cfg.vehicle_id}.jsonl").read_text().splitlines() if "target_" in e]
        assert len(events) == 2 and '"target_lost"' in events[0] and '"target_found"' in events[1]
