"""MAVLink's units and the simulated autopilot's inner loop, without sockets."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cloverleaf.kernel.models import Limits
from cloverleaf.protocol.mavlink import units as mu
from cloverleaf.sim.ardupilot.autopilot import MODES, ROLL_OVERRIDE_S, Autopilot, InnerLoop

LAT0, LON0 = 40.7934, -77.86


# ------------------------------------------------------------------ unit conversions
@settings(max_examples=200, deadline=None)
@given(st.floats(-5000, 5000), st.floats(-5000, 5000), st.floats(-60, 60), st.floats(-179, 179))
def test_ned_global_round_trip_within_2cm(n, e, lat0, lon0):
    lat, lon = mu.ned_to_global_e7(n, e, lat0, lon0)
    n2, e2 = mu.global_e7_to_ned(lat, lon, lat0, lon0)
    assert math.hypot(n - n2, e - e2) < 0.02


@given(st.floats(-1e5, 1e5))
def test_mm_and_cm_s_round_trip(x):
    assert abs(mu.mm_to_m(mu.m_to_mm(x)) - x) <= 0.0005 + 1e-9
    assert abs(mu.cm_s_to_m_s(mu.m_s_to_cm_s(x)) - x) <= 0.005 + 1e-9


@given(st.floats(-50, 50))
def test_heading_cdeg_wraps_and_round_trips(psi):
    c = mu.heading_rad_to_cdeg(psi)
    assert 0 <= c < 36000
    assert abs(mu.wrap_pi(mu.cdeg_to_heading_rad(c) - psi)) < math.radians(0.01)


@given(st.floats(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3))
def test_roll_quaternion_round_trip(roll):
    q = mu.roll_to_quaternion(roll)
    assert sum(v * v for v in q) == pytest.approx(1.0)
    assert mu.quaternion_to_roll(q) == pytest.approx(roll, abs=1e-12)


@given(st.floats(-30, 30), st.floats(-30, 30))
def test_wind_round_trip(wn, we):
    d, s = mu.wind_to_mavlink((wn, we))
    assert mu.wind_from_mavlink(d, s) == pytest.approx((wn, we), abs=1e-9)


def test_west_wind_comes_from_270():
    d, s = mu.wind_to_mavlink((0.0, 7.717))  # air moving east
    assert d % 360 == pytest.approx(270.0) and s == pytest.approx(7.717)


# ----------------------------------------------------------------------- autopilot
def fly(ap, x, t0, seconds, dt=0.05):
    from cloverleaf.kernel.models import rk4_step

    t = t0
    for _ in range(round(seconds / dt)):
        u = ap.step(x, t, dt, np.zeros(2))
        x = rk4_step(x, lambda _t, u=u: u, t, dt, np.zeros(2))
        t += dt
    return x, t


def test_roll_follows_a_first_order_lag():
    ap = Autopilot(Limits(), np.array([0, 0, 20.0, 0]), 91.44, InnerLoop(roll_tau_s=0.5,
                                                                         roll_rate_max_rad_s=10.0))
    ap.set_mode(MODES["GUIDED"], np.zeros(4))
    target = math.radians(20)
    ap.force_roll(target, 0.0)
    _x, _ = fly(ap, np.array([0, 0, 20.0, 0]), 0.0, 0.5, dt=0.005)
    assert ap.bank_rad / target == pytest.approx(1 - math.exp(-1), abs=0.02)


def test_roll_rate_is_limited():
    ap = Autopilot(Limits(), np.array([0, 0, 20.0, 0]), 91.44, InnerLoop(roll_tau_s=0.05,
                                                                         roll_rate_max_rad_s=math.radians(30)))
    ap.set_mode(MODES["GUIDED"], np.zeros(4))
    ap.force_roll(math.radians(30), 0.0)
    fly(ap, np.array([0, 0, 20.0, 0]), 0.0, 0.5)
    assert ap.bank_rad == pytest.approx(math.radians(15), abs=math.radians(1))


def test_airspeed_follows_target_at_the_acceleration_limit():
    ap = Autopilot(Limits(), np.array([0, 0, 12.0, 0]), 91.44)
    assert ap.change_speed(26.0) is None
    x, _ = fly(ap, np.array([0, 0, 12.0, 0]), 0.0, 1.0)
    assert x[2] == pytest.approx(12.0 + 3.048, abs=0.1)
    assert ap.change_speed(40.0) is not None  # outside the envelope: refused


def test_roll_override_times_out_after_3s_and_falls_back_to_loiter():
    x0 = np.array([0.0, 0.0, 15.0, 0.0])
    ap = Autopilot(Limits(), x0, 91.44)
    assert ap.force_roll(0.3, 0.0) is not None  # not in GUIDED: ignored
    ap.set_mode(MODES["GUIDED"], x0)
    ap.reposition(-500.0, 0.0, None, change_mode=False)  # guided point behind us
    assert ap.force_roll(0.0, 0.0) is None
    assert ap.roll_command(x0, ROLL_OVERRIDE_S - 0.01, np.zeros(2)) == 0.0
    assert abs(ap.roll_command(x0, ROLL_OVERRIDE_S + 0.01, np.zeros(2))) > math.radians(10)
    x, _t = fly(ap, x0, ROLL_OVERRIDE_S + 0.01, 120.0)
    assert math.hypot(x[0] + 500.0, x[1]) < ap.loop.loiter_radius_m * 1.6  # it went and circles there


def test_unsupported_mode_is_refused_with_a_reason():
    ap = Autopilot(Limits(), [*np.zeros(4), 0, 0, 15, 0], 91.44)
    why = ap.set_mode(MODES["ACRO"], np.zeros(4))
    assert why and "ACRO" in why and ap.mode == MODES["FBWA"]
    assert ap.set_mode(MODES["QLOITER"], np.zeros(4)) == "Q_ENABLE 0"
    assert ap.set_mode(99, np.zeros(4)) == "No such mode 99"


def test_the_inner_loop_counts_what_it_clips():
    lim = Limits()
    ap = Autopilot(lim, np.array([0.0, 0.0, 20.0, 0.0]), 100.0, InnerLoop(roll_tau_s=0.25))
    ap.set_mode(MODES["GUIDED"], np.zeros(4))
    assert ap.force_roll(math.radians(45), 0.0) is None and ap.bank_clips == 1  # beyond the 30° limit
    assert ap.forced_roll_rad == pytest.approx(lim.bank_max_rad)
    ap.step(np.array([0.0, 0.0, 20.0, 0.0]), 0.0, 0.02, np.zeros(2))  # 30° off at a 0.25 s lag: 120°/s asked
    assert ap.bank_rate_clips == 1
    ap.force_roll(math.radians(10), 0.1)
    assert ap.bank_clips == 1
