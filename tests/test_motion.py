"""Targets that move like vehicles (a constant turn, stop-and-go, a road of waypoints),
declared in the scenario, and two of the paper's UAVs on a turning target."""

import math

import numpy as np
import pytest

from cloverleaf.kernel.motion import constant_turn, stop_and_go, waypoints
from cloverleaf.kernel.scenario import load_scenario, parse_scenario
from cloverleaf.kernel.tables import ScenarioError

BASE = {"duration_s": 100.0, "vehicles": [{"id": "uav1", "initial": {"north_m": 0, "east_m": 0, "speed_m_s": 20}}]}


def test_a_constant_turn_is_a_circle_at_the_speed():
    tr = constant_turn(0.0, 0.0, 8.0, 0.0, math.radians(3.0), 120.0)
    r = 8.0 / math.radians(3.0)
    centre = np.array([0.0, r])  # turning clockwise from north: the centre is to the east
    d = np.hypot(tr.north_m - centre[0], tr.east_m - centre[1])
    assert np.allclose(d, r, atol=1e-6)
    assert tr.position(60.0) == pytest.approx((0.0, 2 * r), abs=0.05)  # half a circle in 60 s
    assert math.hypot(*tr.velocity(30.0)) == pytest.approx(8.0, abs=0.01)


def test_stop_and_go_and_waypoints():
    sg = stop_and_go(0.0, 0.0, 0.0, 5.0, go_s=10.0, stop_s=5.0, duration_s=60.0)
    assert sg.position(10.0)[1] == pytest.approx(50.0) and sg.position(14.0)[1] == pytest.approx(50.0)
    assert sg.velocity(12.0) == (0.0, 0.0) and sg.velocity(16.0)[1] == pytest.approx(5.0)
    assert sg.position(30.0)[1] == pytest.approx(100.0)  # 20 s of moving in 30 s
    road = waypoints([(0.0, 0.0), (0.0, 100.0), (100.0, 100.0)], 10.0, 60.0)
    assert road.position(5.0) == pytest.approx((0.0, 50.0)) and road.position(15.0) == pytest.approx((50.0, 100.0))
    assert road.position(50.0) == pytest.approx((100.0, 100.0)) and road.velocity(50.0) == (0.0, 0.0)


def test_scenario_motions_and_their_errors():
    s = parse_scenario({**BASE, "targets": [{"id": "t", "vel_north_m_s": 8.0, "turn_rate_deg_s": 3.0}]})
    assert s.targets[0].track is not None and s.targets[0].track.position(60.0)[1] == pytest.approx(305.6, abs=0.5)
    s = parse_scenario({**BASE, "targets": [{"id": "t", "waypoints": [[0, 0], [0, 300]], "speed_m_s": 6.0}]})
    assert s.targets[0].track.position(25.0) == pytest.approx((0.0, 150.0))
    bad = [({"id": "t", "turn_rate_deg_s": 3.0}, "needs a velocity"),
           ({"id": "t", "vel_north_m_s": 1.0, "turn_rate_deg_s": 3.0, "stop_go": {"go_s": 1, "stop_s": 1}},
            "one motion"),
           ({"id": "t", "waypoints": [[0, 0]], "speed_m_s": 5.0}, "at least two"),
           ({"id": "t", "waypoints": [[0, 0], [1, 1]]}, "positive speed_m_s"),
           ({"id": "t", "stop_go": {"go_s": 1}}, "stop_go.stop_s: is required")]
    for target, why in bad:
        with pytest.raises(ScenarioError, match=why):
            parse_scenario({**BASE, "targets": [target]}, "m.toml")


@pytest.mark.slow
def test_two_paper_uavs_keep_a_turning_target_in_view(scenario_dir):
    from cloverleaf.closed_loop import run_closed_loop
    from cloverleaf.sim.reporting.summary import summarize

    s = summarize(run_closed_loop(load_scenario(scenario_dir / "case4_turning.toml")))
    assert s["coverage"] >= 0.80, s["coverage"]  # the fidelity issue's floor: 3 deg/s at 8 m/s
