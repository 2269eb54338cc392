"""The clock policies: one name per policy on each side, and the one mission stepping
that `cloverleaf run` and the simulator process share (`sim.mission`, `sim.clock`)."""

from dataclasses import replace

import pytest

from cloverleaf.agents import clock as agent_clock
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.sim import clock as sim_clock
from cloverleaf.sim.fleet import DirectFleet, FleetOptions
from cloverleaf.sim.mission import Mission


def test_each_side_maps_the_config_name_to_a_policy():
    assert isinstance(sim_clock.make_clock("lockstep"), sim_clock.Lockstep)
    rt = sim_clock.make_clock("realtime", speed=4.0)
    assert isinstance(rt, sim_clock.Realtime) and rt.speed == 4.0 and rt.adopts_on_arrival
    assert isinstance(agent_clock.make_clock("lockstep"), agent_clock.Lockstep)
    assert agent_clock.make_clock("realtime").shares_mission_time
    for make in (sim_clock.make_clock, agent_clock.make_clock):
        with pytest.raises(ValueError, match="unknown clock"):
            make("sundial")


class CountingDriver:
    def __init__(self, mission, stop_after=None):
        self.mission, self.stop_after, self.cycles, self.served, self.published = mission, stop_after, [], 0, 0

    def stopped(self):
        return self.stop_after is not None and len(self.cycles) >= self.stop_after

    def begin_cycle(self, cycle):
        self.cycles.append((cycle, self.mission.world.t_s))

    def serve(self, timeout_s):
        self.served += 1

    def publish(self):
        self.published += 1


@pytest.fixture
def short(scenario_dir):
    s = load_scenario(scenario_dir / "case2.toml")
    return replace(s, duration_s=5.0)


def test_lockstep_flies_whole_cycles_and_stops_when_told(short):
    mission = Mission(short, DirectFleet(short, FleetOptions()))
    mission.start()
    driver = CountingDriver(mission)
    seen = []
    sim_clock.Lockstep().fly(mission, driver, seen.append)
    per = mission.steps_per_cycle
    n_cycles = -(-mission.n_steps // per)
    assert [c for c, _ in driver.cycles] == list(range(n_cycles))
    assert [t for _, t in driver.cycles] == pytest.approx([c * per * short.step_s for c in range(n_cycles)])
    assert len(mission.recorder.t) == mission.n_steps + 1 and seen[-1] == pytest.approx(short.duration_s)
    assert driver.served == driver.published == 0  # lockstep neither serves nor publishes per step

    mission = Mission(short, DirectFleet(short, FleetOptions()))
    mission.start()
    sim_clock.Lockstep().fly(mission, CountingDriver(mission, stop_after=1))
    assert len(mission.recorder.t) == per + 1


def test_realtime_publishes_every_step(short):
    mission = Mission(replace(short, duration_s=1.0), DirectFleet(short, FleetOptions()))
    mission.start()
    driver = CountingDriver(mission)
    sim_clock.Realtime(speed=50.0).fly(mission, driver)
    assert driver.published == mission.n_steps + 1 and driver.served >= mission.n_steps
    assert driver.cycles == []
