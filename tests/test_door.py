"""Plausibility at the door: a well-formed message that says the impossible for the mission
is refused and counted by reason; what a real mission sends passes."""

import dataclasses

import numpy as np
import pytest
from _messages import samples as _samples

from cloverleaf.coordinator import scheme_names
from cloverleaf.kernel.models import Camera
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.protocol.codec import encode
from cloverleaf.protocol.door import Bounds, Door
from cloverleaf.protocol.inbox import Inbox
from cloverleaf.protocol.keys import Keys


def samples():
    """The messages of `_messages`, the plan with the scenario's exact camera (the door
    compares a plan's camera with the sender's)."""
    s = _samples()
    s["plan"] = dataclasses.replace(s["plan"], camera=Camera().pack())
    return s


@pytest.fixture(scope="module")
def bounds(scenario_dir):
    return Bounds.for_scenario(load_scenario(scenario_dir / "case4.toml", scheme_names()))


def test_the_bounds_follow_the_scenario(bounds):
    assert bounds.team == ("uav1", "uav2") and bounds.targets == ("tgt1",)
    assert 2_000 < bounds.radius_m < 100_000  # 100 s at 27 m/s from a few hundred metres out, and margins
    assert bounds.airspeed_max_m_s == pytest.approx(2 * 26.822)


def test_what_a_mission_sends_passes(bounds):
    door = Door(bounds, lambda: 12.0)
    for name, msg in samples().items():
        if name == "tick":
            msg = dataclasses.replace(msg, t_s=14.0, cycle=7)
        assert door.check(msg) is None, name


def refused(bounds, msg, now=10.0):
    return Door(bounds, lambda: now).check(msg)


def test_time_and_sequence_cannot_be_hijacked(bounds):
    s = samples()
    assert refused(bounds, dataclasses.replace(s["target"], t_s=1e9)) == "time outside the mission"
    assert refused(bounds, dataclasses.replace(s["state"], t_s=1e9)) == "time outside the mission"
    assert refused(bounds, dataclasses.replace(s["state"], t_s=90.0), now=10.0) == "time far ahead of the mission clock"
    assert refused(bounds, dataclasses.replace(s["plan"], t_s=20.0, t_nodes_s=s["plan"].t_nodes_s + 10.0)) == \
        "plan starts after the mission clock"
    assert refused(bounds, dataclasses.replace(s["plan"], seq=2**62 - 1)) == "sequence number beyond any sender's count"
    assert refused(bounds, dataclasses.replace(s["status"], seq=-1)) is not None


def test_a_clock_that_stood_still_follows_a_run_of_messages_ahead(bounds):
    state, now = samples()["state"], {"t": 10.0}
    door = Door(bounds, lambda: now["t"])
    admitted = []
    for i in range(5):
        msg = dataclasses.replace(state, t_s=80.0 + i)
        admitted.append(door.admit(msg))
        if admitted[-1]:
            now["t"] = msg.t_s  # the receiver's clock follows what it accepts
    assert admitted == [False, False, False, True, True]  # a thawed agent catches up after three
    assert door.resyncs == 1
    assert not door.admit(dataclasses.replace(state, t_s=84.0 + 50))  # then one forged message is refused again


def test_finite_nonsense_is_refused(bounds):
    s = samples()
    huge = dataclasses.replace(s["plan"], states=np.full((11, 4), 1e300))
    assert refused(bounds, huge) == "position beyond the mission's reach"
    fast = s["plan"].states.copy()
    fast[3, 2] = 400.0
    assert refused(bounds, dataclasses.replace(s["plan"], states=fast)) == "airspeed beyond the airframes'"
    assert refused(bounds, dataclasses.replace(s["target"], pos_ne_m=(1e300, 0.0))) == \
        "position beyond the mission's reach"
    assert refused(bounds, dataclasses.replace(s["target"], vel_ne_m_s=(1e300, 0.0))) == \
        "target faster than any target"
    assert refused(bounds, dataclasses.replace(s["state"], state=np.array([1e300, 0.0, 20.0, 0.0]))) == \
        "position beyond the mission's reach"
    assert refused(bounds, dataclasses.replace(s["state"], bank_rad=3.0)) == "bank beyond a knife edge"
    assert refused(bounds, dataclasses.replace(s["state"], vehicle="uav9")) == "state of a vehicle not in the team"
    assert refused(bounds, dataclasses.replace(s["plan"], sender="uav9")) == "plan from a vehicle not in the team"


def test_an_estimate_covariance_must_be_one_of_the_missions_targets(bounds):
    plan = samples()["plan"]

    def cov(*entries):
        return refused(bounds, dataclasses.replace(plan, estimate_cov=entries))

    assert cov(("tgt1", (400.0, -30.0, 225.0)), ("tgt1", (0.0, 0.0, 0.0))) is None  # a point estimate is one
    assert cov(("tgt1", (-1.0, 0.0, 4.0))) == "estimate covariance not a covariance"
    assert cov(("tgt1", (1.0, 5.0, 1.0))) == "estimate covariance not a covariance"  # |rho| > 1
    assert cov(("tgt1", (1e300, 0.0, 1.0))) == "uncertainty larger than the mission"
    assert cov(("tgt9", (1.0, 0.0, 1.0))) == "estimate of a target not in the mission"


def test_only_the_simulator_ends_the_mission_and_only_at_its_end(bounds):
    tick = samples()["tick"]
    assert refused(bounds, dataclasses.replace(tick, t_s=0.0, cycle=0, final=True), now=0.0) == \
        "final tick before the mission's end"
    assert refused(bounds, dataclasses.replace(tick, t_s=100.0, cycle=0, final=True), now=98.0) is None
    assert refused(bounds, dataclasses.replace(tick, sender="uav1")) == "tick from someone other than the simulator"


def test_a_tick_cycle_is_the_next_one(bounds):
    tick = samples()["tick"]
    door = Door(bounds, lambda: 14.0)
    assert door.admit(dataclasses.replace(tick, t_s=14.0, cycle=7))
    assert not door.admit(dataclasses.replace(tick, t_s=14.0, cycle=10**9))
    assert door.refused["tick cycle inconsistent with its time"] == 1
    assert not door.admit(dataclasses.replace(tick, t_s=20.0, cycle=10))  # consistent, but skips two
    assert door.refused["tick cycle not the next one"] == 1
    assert door.admit(dataclasses.replace(tick, t_s=16.0, cycle=8))


def test_the_inbox_counts_every_drop_by_reason(bounds):
    keys = Keys("m")
    got = []
    inbox = Inbox(keys, lambda k, m: got.append(m) or True, door=Door(bounds, lambda: 12.0))
    s = samples()
    inbox.handle(keys.state("uav2"), encode(s["state"]))
    inbox.handle(keys.state("uav2"), encode(dataclasses.replace(s["state"], t_s=1e9)))
    inbox.handle(keys.state("uav1"), encode(s["state"]))  # a state of uav2 on uav1's key
    inbox.handle(keys.state("uav2"), b"\x00garbage")
    assert len(got) == 1 and inbox.dropped == 3
    assert inbox.refused == {"implausible: time outside the mission": 1, "on a key not its own": 1, "malformed": 1}


def test_a_flood_on_one_key_is_cut_before_the_queue(bounds):
    keys = Keys("m")
    inbox = Inbox(keys, lambda k, m: True)
    payload = encode(samples()["plan"])
    for _ in range(5000):
        inbox.put(keys.plan("uav1"), payload)
    inbox.put(keys.tick(), encode(samples()["tick"]))  # another key is not crowded out
    assert inbox.refused["rate limit"] > 4000 and inbox.refused["queue full"] == 0
    assert inbox._queue.qsize() < 1000


def test_a_status_counting_more_commands_than_a_link_can_send_is_refused(bounds):
    from cloverleaf.protocol.codec import decode, encode

    st = dataclasses.replace(samples()["status"], commands=(("sent", 120), ("acked", 110), ("refused", 2),
                                                            ("unanswered", 8)))
    assert decode(encode(st)).commands == st.commands  # round trip, as `refused` was added
    assert refused(bounds, st) is None
    assert refused(bounds, dataclasses.replace(st, commands=(("sent", 10**12),))) == \
        "status counts more commands than a link can send"
    assert refused(bounds, dataclasses.replace(st, commands=(("sent", -1),))) == \
        "status counts more commands than a link can send"


def test_a_gimbal_aim_beyond_the_mission_is_refused(scenario_dir):
    from cloverleaf.kernel.gimbal import Gimbal

    bounds = Bounds.for_scenario(load_scenario(scenario_dir / "case4_gimbal.toml", scheme_names()))
    plan = dataclasses.replace(samples()["plan"], gimbal=Gimbal().pack())

    def aim(*a):
        return refused(bounds, dataclasses.replace(plan, aim=a))

    assert aim() is None and aim(100.0, -50.0, 3.0, 0.0) is None
    assert aim(1e7, 0.0, 0.0, 0.0) == "gimbal aim beyond the mission's reach"
    assert aim(0.0, 0.0, 1e4, 0.0) == "gimbal aim beyond the mission's reach"
