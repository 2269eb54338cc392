"""One well-formed lie on the mesh, one test each (real processes, real Zenoh, no TLS): the
mission's figures stay within 0.02 of the undisturbed run, the lie is refused and counted
with its reason, and every process exits 0."""

import time

import numpy as np
import pytest
from _attack import UNDISTURBED, fly

from cloverleaf.protocol.codec import encode

pytestmark = pytest.mark.slow


def assert_undisturbed(out):
    assert out["exit_codes"] == {"sim": 0, "uav1": 0, "uav2": 0}
    assert out["coverage"] == pytest.approx(UNDISTURBED[0], abs=0.02)
    assert out["overlap"] == pytest.approx(UNDISTURBED[1], abs=0.02)


def refused(out, who, reason):
    return out["refused"][who].get(f"implausible: {reason}", 0)


@pytest.fixture
def case4(scenario_dir):
    return scenario_dir / "case4.toml"


def test_a_forged_final_tick_ends_nothing(tmp_path, case4):
    def attack(f):
        f.wait_cycle(1)
        f.send(f.keys.tick(), f.final_tick())

    out = fly(tmp_path, case4, attack)
    assert_undisturbed(out)
    assert refused(out, "uav1", "final tick before the mission's end") == 1
    assert refused(out, "uav2", "final tick before the mission's end") == 1


def test_a_fix_from_the_year_2001_moves_nothing(tmp_path, case4):
    def attack(f):
        f.wait_cycle(2)
        f.send(f.keys.target("tgt1"), f.fix(t_s=1e9))
        f.send(f.keys.target("tgt1"), f.fix(t_s=4.0, pos_ne_m=(1e300, 0.0)))

    out = fly(tmp_path, case4, attack)
    assert_undisturbed(out)
    for vid in ("uav1", "uav2"):
        assert refused(out, vid, "time outside the mission") == 1
        assert refused(out, vid, "position beyond the mission's reach") == 1


def test_a_state_from_the_future_does_not_hold_an_agent(tmp_path, case4):
    def attack(f):
        f.wait_cycle(2)
        f.send(f.keys.state("uav1"), f.state(t_s=1e9))
        f.send(f.keys.state("uav1"), f.state(t_s=4.0, state=np.array([1e300, 0.0, 20.0, 0.0])))

    out = fly(tmp_path, case4, attack)
    assert_undisturbed(out)
    assert refused(out, "uav1", "time outside the mission") == 1
    assert refused(out, "uav1", "position beyond the mission's reach") == 1


def test_a_plan_of_huge_finite_numbers_on_its_own_key_is_not_fused(tmp_path, case4):
    # as a valid uav1 certificate could under TLS: its own key, its own name
    def attack(f):
        f.wait_cycle(3)
        huge = f.plan_like("uav1", states=np.full_like(f.plans["uav1"].states, 1e300), seq=10**6)
        f.send(f.keys.plan("uav1"), huge)

    out = fly(tmp_path, case4, attack)
    assert_undisturbed(out)
    assert out["failed_solves"] == 0
    assert refused(out, "sim", "position beyond the mission's reach") == 1
    assert refused(out, "uav2", "position beyond the mission's reach") == 1


def test_ticks_from_a_billion_cycles_on(tmp_path, case4):
    def attack(f):
        f.wait_cycle(2)
        last = f.ticks[-1]
        for k in range(5):
            f.send(f.keys.tick(), type(last)(sender="sim", seq=10 + k, t_s=last.t_s, cycle=10**9, final=False))

    out = fly(tmp_path, case4, attack)
    assert_undisturbed(out)
    assert out["wall_total_s"] < 120
    for vid in ("uav1", "uav2"):
        assert refused(out, vid, "tick cycle inconsistent with its time") == 5


def test_a_forged_release_is_disproved_by_the_next_plan(tmp_path, case4):
    def attack(f):
        f.wait_cycle(5)
        f.send(f.keys.status("uav2"), f.status("uav2", "released"))

    out = fly(tmp_path, case4, attack)
    assert_undisturbed(out)  # the forged release changed nothing
    # What undoes it is uav2's next word: its next plan (counted as a contradiction) or, on a
    # busy machine, its own next status arriving first (as a pilot's re-engage: not counted).
    # The counted path is unit-tested in tests/test_peer_trust.py.
    for who in ("sim", "uav1"):
        assert out["refused"][who].get("release contradicted by a later plan", 0) <= 1


def test_a_huge_sequence_number_wins_nothing_in_realtime(tmp_path, case4):
    def attack(f):
        forged = f.plan_like("uav1", seq=2**62 - 1)
        f.send(f.keys.plan("uav1"), forged)

    out = fly(tmp_path, case4, attack, clock="realtime", extra=("--speed", "5"))
    assert out["exit_codes"] == {"sim": 0, "uav1": 0, "uav2": 0}
    assert refused(out, "sim", "sequence number beyond any sender's count") == 1
    assert out["coverage"] > 0.8  # realtime on a shared machine: not the lockstep figure, but no hijack (0.49)


def test_a_flood_of_valid_looking_plans_costs_bounded_work(tmp_path, case4):
    """10^4 plans a second for 20 s from a participant that is not in the team."""
    def attack(f):
        payload = encode(f.plan_like("uav1", sender="uav9"))
        key, end = f.keys.plan("uav9"), time.monotonic() + 20.0
        while time.monotonic() < end:
            t0 = time.monotonic()
            for _ in range(100):
                f.mesh.publish(key, payload)
            time.sleep(max(0.0, 0.01 - (time.monotonic() - t0)))  # 100 per 10 ms: 10^4 a second

    start = time.monotonic()
    out = fly(tmp_path, case4, attack)
    assert_undisturbed(out)
    assert all(n < 1_000_000 for n in out["logs_bytes"].values())
    for who in ("sim", "uav1", "uav2"):
        assert sum(out["refused"][who].values()) > 0
    assert time.monotonic() - start < 120
