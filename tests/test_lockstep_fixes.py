"""A lockstep agent plans from every fix published before its tick, however the mesh orders them."""

import threading
import time

import pytest
from _agent_nodes import make_agent

from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.protocol.codec import decode, encode
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.messages import StateMsg, TargetMsg, TickMsg
from cloverleaf.protocol.transport import MemoryBus, MemoryTransport


@pytest.fixture(scope="module")
def case4(scenario_dir):
    return load_scenario(scenario_dir / "case4.toml")


def test_a_lockstep_agent_waits_for_the_fixes_its_tick_announces_but_not_forever(case4, caplog):
    """The mesh may deliver a tick before the fixes published ahead of it (seen with camera
    detections: seqs 45 after 47); the tick says how many came since the last one, and the
    agent plans from all of them — or, if they never come, after peer_wait_s, saying so."""
    bus, keys, seen = MemoryBus(), Keys("m"), []
    MemoryTransport(bus).subscribe(keys.plan(), lambda k, p: seen.append(decode(p)))
    agent = make_agent(case4, "uav1", bus, peer_wait_s=0.6)  # first in the order: waits for no plan
    thread = threading.Thread(target=agent.run, kwargs={"max_wall_s": 8.0})
    thread.start()
    sim = MemoryTransport(bus)
    x = case4.vehicles[0].initial_state()

    def state(seq, t):
        sim.publish(keys.state("uav1"), encode(StateMsg(sender="sim", seq=seq, t_s=t, vehicle="uav1", state=x,
                                                        bank_rad=0.0, wind_ne_m_s=(0.0, 0.0))))

    def fix(seq, t, north):
        sim.publish(keys.target("tgt1"), encode(TargetMsg(sender="sim", seq=seq, t_s=t, target="tgt1",
                                                          pos_ne_m=(north, 0.0), vel_ne_m_s=(0.0, 0.0))))

    def plans_within(n, wait_s):
        deadline = time.monotonic() + wait_s
        while len(seen) < n and time.monotonic() < deadline:
            time.sleep(0.01)
        return len(seen)

    try:
        time.sleep(0.2)
        state(1, 0.0)
        fix(2, 0.0, 0.0)
        sim.publish(keys.tick(), encode(TickMsg(sender="sim", seq=3, t_s=0.0, cycle=0, fixes=1)))
        assert plans_within(1, 3.0) == 1
        state(4, 2.0)
        sim.publish(keys.tick(), encode(TickMsg(sender="sim", seq=6, t_s=2.0, cycle=1, fixes=1)))  # before seq 5
        assert plans_within(2, 0.3) == 1  # the fix the tick announced is not in: no plan yet
        fix(5, 2.0, 30.0)
        assert plans_within(2, 3.0) == 2
        assert agent.targets.filters["tgt1"].last_fix_s == 2.0  # planned with it
        state(7, 4.0)
        sim.publish(keys.tick(), encode(TickMsg(sender="sim", seq=9, t_s=4.0, cycle=2, fixes=3)))  # none come
        t0 = time.monotonic()
        assert plans_within(3, 3.0) == 3 and time.monotonic() - t0 >= 0.5  # after peer_wait_s, not at once
        assert "3 of the 3 target fixes published before the tick not in" in caplog.text
        sim.publish(keys.tick(), encode(TickMsg(sender="sim", seq=10, t_s=4.0, cycle=2, final=True)))
    finally:
        thread.join(timeout=8.0)
    assert not thread.is_alive()
