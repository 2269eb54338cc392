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


# -- the time base that knows a reboot (kernel.timebase) ------------------------------
START = 1_797_451_200.0


def gps_pair(tb, t_s, boot_s, start=START):
    tb.system_time(round((start + t_s) * 1e6), round(boot_s * 1000))


def test_a_boot_clock_that_steps_back_drops_the_gps_mapping_until_the_next_system_time():
    from cloverleaf.kernel.clock import MissionClock
    from cloverleaf.kernel.timebase import TimeBase

    clock, tb = MissionClock(START), TimeBase("gps")
    assert tb.mission_s(400_000, clock, kind="ATTITUDE") is None and not tb.valid  # no SYSTEM_TIME yet
    gps_pair(tb, 10.0, 410.0)  # powered up 400 s before the mission
    assert [(e.lost, e.what, e.again) for e in tb.take_events()] == [(False, "SYSTEM_TIME", False)]
    assert tb.mission_s(425_000, clock) == 25.0
    assert tb.mission_s(424_990, clock) == 24.99  # a little reordering is not a reboot
    assert tb.valid and tb.take_events() == []
    # it reboots at 30 s: the boot clock restarts near 0
    assert tb.mission_s(2_000, clock, kind="ATTITUDE") is None
    (ev,) = tb.take_events()
    assert ev.lost and ev.restart and ev.what == "rebooted (boot clock stepped back 423.0 s)"
    assert tb.note() == ("time base dropped: it rebooted (boot clock stepped back 423.0 s); "
                         "waiting for SYSTEM_TIME with GPS time")
    tb.system_time(0, 2_500)  # no GPS time yet after the restart: no second event
    assert tb.mission_s(3_000, clock) is None and tb.mission_s(425_000, clock) is None  # nothing through the old one
    assert tb.take_events() == [] and tb.losses == 1
    tb.mission_s(3_100, clock)  # after that late old stamp, a "step back" again: still lost, not twice
    assert tb.take_events() == [] and tb.losses == 1
    gps_pair(tb, 40.0, 12.0)  # GPS time is back
    (ev,) = tb.take_events()
    assert not ev.lost and ev.again and ev.what == "SYSTEM_TIME" and tb.note() == ""
    assert tb.mission_s(13_000, clock) == 41.0


def test_a_lost_gps_time_or_a_pairing_that_disagrees_drops_the_mapping():
    from cloverleaf.kernel.clock import MissionClock
    from cloverleaf.kernel.timebase import TimeBase

    clock, tb = MissionClock(START), TimeBase("gps")
    gps_pair(tb, 5.0, 100.0)
    assert len(tb.take_events()) == 1
    tb.system_time(0, 101_000)  # same boot, but GPS time gone: ArduPilot only does that after a restart
    assert [e.what for e in tb.take_events()] == ["lost its GPS time (SYSTEM_TIME without it)"]
    assert tb.mission_s(101_500, clock) is None
    gps_pair(tb, 7.0, 102.0)
    assert tb.take_events()[0].again and tb.mission_s(103_000, clock) == 8.0
    gps_pair(tb, 8.1, 103.0)  # 0.1 s: within the tolerance, followed
    assert tb.take_events() == [] and tb.mission_s(103_000, clock) == 8.1
    gps_pair(tb, 12.0, 104.0)  # 2.9 s off: replaced at once by the new pairing
    assert [(e.lost, e.what) for e in tb.take_events()] == [
        (True, "changed its clock pairing (SYSTEM_TIME +2.90 s off the held one)"), (False, "SYSTEM_TIME")]
    assert tb.mission_s(105_000, clock) == 13.0


def test_the_host_mapping_restarts_its_smallest_offset_after_a_reboot():
    from cloverleaf.kernel.clock import MissionClock
    from cloverleaf.kernel.timebase import TimeBase

    clock, tb = MissionClock(START), TimeBase("host")
    tb.system_time(0, 1)  # GPS time means nothing to the host mapping
    assert tb.mission_s(500_000, clock, START + 10.05) == 10.05
    assert tb.mission_s(501_000, clock, START + 11.01) == 11.01  # less delayed: kept
    assert tb.mission_s(502_000, clock, START + 12.3) == 12.01  # more delayed: the smallest offset stands
    assert [e.what for e in tb.take_events()] == ["the host clock"]
    # a reboot 492 s into its uptime: without the rule restarted, every later stamp is 492 s early
    assert tb.mission_s(10_000, clock, START + 20.02) == 20.02
    assert tb.mission_s(11_000, clock, START + 21.0) == 21.0  # the smallest offset, of this boot
    assert [(e.lost, e.what, e.again) for e in tb.take_events()] == [
        (True, "rebooted (boot clock stepped back 492.0 s)", False), (False, "the host clock", True)]


def test_stamps_that_cannot_be_mapped_are_reported_once_per_interval():
    from cloverleaf.kernel import timebase
    from cloverleaf.kernel.clock import MissionClock
    from cloverleaf.kernel.timebase import TimeBase

    clock, tb = MissionClock(START), TimeBase("gps")
    for k in range(40):  # a ground station's FOLLOW_TARGET: it sends no SYSTEM_TIME
        tb.mission_s(1000 + 100 * k, clock, kind="FOLLOW_TARGET")
    assert tb.overdue(100.0) is None  # not yet a few seconds
    assert tb.overdue(100.0 + timebase.WARN_AFTER_S - 0.1) is None
    w = tb.overdue(100.0 + timebase.WARN_AFTER_S)
    assert (w.count, w.kinds, w.why) == (40, "40 FOLLOW_TARGET", "no SYSTEM_TIME from that system")
    assert tb.overdue(104.0) is None  # reported: nothing new
    tb.mission_s(9000, clock, kind="FOLLOW_TARGET")
    assert tb.overdue(103.0 + timebase.WARN_EVERY_S - 0.5) is None  # once per interval
    assert tb.overdue(103.0 + timebase.WARN_EVERY_S).count == 1
    tb.system_time(0, 9500)
    tb.mission_s(9600, clock, kind="ATTITUDE")
    assert "carries no GPS time" in tb.overdue(200.0).why
    assert "no time base yet" in tb.note()
