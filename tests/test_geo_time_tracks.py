"""The field side's pure parts: WGS-84, the UTC time base, the target filter, track files,
the detection schema, telemetry pairing and the geofence (no sockets, no processes)."""

import json
import math

import numpy as np
import pymap3d.vincenty
import pytest

from cloverleaf.agents.telemetry import Attitude, Position, compose
from cloverleaf.kernel.clock import BootClock, MissionClock, format_utc, parse_utc
from cloverleaf.kernel.config import Fence
from cloverleaf.kernel.geodesy import geodetic_to_ned, ned_to_geodetic
from cloverleaf.kernel.plan import VehicleState
from cloverleaf.kernel.tables import ScenarioError
from cloverleaf.kernel.target_filter import UNKNOWN_VELOCITY, FilterSettings, Fix, TargetFilter
from cloverleaf.kernel.track import load_track
from cloverleaf.protocol.codec import ProtocolError
from cloverleaf.protocol.detection import decode_detection

HOME = (40.7934, -77.8600)


def test_wgs84_points_land_where_the_ellipsoid_says():
    for n, e in [(500.0, 0.0), (0.0, 5000.0), (-3000.0, 4000.0)]:
        lat, lon = ned_to_geodetic(n, e, *HOME)
        # an independent measure: the geodesic distance on WGS-84 (Vincenty)
        dist, _az = pymap3d.vincenty.vdist(HOME[0], HOME[1], lat, lon)
        assert float(dist) == pytest.approx(math.hypot(n, e), abs=0.5)
        back = geodetic_to_ned(lat, lon, *HOME)
        assert back == pytest.approx((n, e), abs=1e-3)
    lat, _ = ned_to_geodetic(500.0, 0.0, *HOME)
    assert lat > HOME[0]  # north is north


def test_mission_clock_from_utc_and_boot_clocks():
    assert parse_utc("2026-12-16T20:00:00Z") == pytest.approx(1797451200.0)
    assert parse_utc("1797451200.5") == 1797451200.5
    with pytest.raises(ValueError, match="time zone"):
        parse_utc("2026-12-16T20:00:00")
    with pytest.raises(ValueError, match="not a UTC time"):
        parse_utc("noon")
    assert format_utc(1797451200.0) == "2026-12-16T20:00:00.000Z"
    clock = MissionClock(1797451200.0)
    # two autopilots powered up 40 s apart agree on mission time through their GPS time
    a, b = BootClock(), BootClock()
    a.gps(round((1797451200.0 + 10.0) * 1e6), 100_000 + 10_000)
    b.gps(round((1797451200.0 + 10.0) * 1e6), 60_000 + 10_000)
    assert clock.mission_s(a.unix_s(100_000 + 25_000)) == clock.mission_s(b.unix_s(60_000 + 25_000)) == 25.0
    assert a.disagreement_s(round((1797451200.0 + 30.0) * 1e6), 130_000) == pytest.approx(0.0, abs=1e-6)
    no_gps = BootClock()
    no_gps.gps(0, 1000)
    assert no_gps.unix_s(1000) is None
    host = BootClock()  # the host clock at receipt: the least delayed message wins
    host.host(1000, 500.3)
    host.host(2000, 501.1)
    assert host.unix_s(3000) == pytest.approx(502.1)


def test_filter_estimates_a_noisy_moving_target_and_counts_late_fixes():
    rng = np.random.default_rng(3)
    f = TargetFilter()
    for k in range(60):
        t = float(k)
        f.update(Fix(t_s=t, pos_ne_m=(8 * t + rng.normal(0, 5), rng.normal(0, 5)), sigma_m=5.0,
                     vel_sigma_m_s=UNKNOWN_VELOCITY))
    tr = f.track(62.0)
    assert tr.pos_ne_m == pytest.approx((8 * 62.0, 0.0), abs=6.0)
    assert tr.vel_ne_m_s == pytest.approx((8.0, 0.0), abs=1.0)
    assert f.position_sigma_m() < 4.0
    assert not f.update(Fix(t_s=10.0, pos_ne_m=(0.0, 0.0), sigma_m=5.0)) and f.late == 1


def test_a_perfect_fix_is_the_truth_and_a_lost_target_is_held():
    f = TargetFilter(FilterSettings(lost_after_s=5.0))
    f.update(Fix(t_s=2.0, pos_ne_m=(10.0, 20.0), vel_ne_m_s=(1.0, -1.0)))
    assert f.track(2.0).pos_ne_m == (10.0, 20.0) and f.track(2.0).vel_ne_m_s == (1.0, -1.0)
    assert not f.lost(7.0) and f.lost(7.5)
    held = f.track(30.0)  # held where the estimate was when it was lost, standing still
    assert held.pos_ne_m == pytest.approx((15.0, 15.0)) and held.vel_ne_m_s == (0.0, 0.0)


def test_track_files_csv_and_geojson(tmp_path):
    pts = [(0.0, 0.0, 0.0), (10.0, 0.0, 100.0), (20.0, 100.0, 100.0)]
    lines = ["t_s,lat_deg,lon_deg"] + [f"{t},{lat:.9f},{lon:.9f}" for t, lat, lon in
                                       ((t, *ned_to_geodetic(n, e, *HOME)) for t, n, e in pts)]
    (tmp_path / "a.csv").write_text("\n".join(lines) + "\n")
    tr = load_track(tmp_path / "a.csv", *HOME)
    assert tr.position(5.0) == pytest.approx((0.0, 50.0), abs=0.01)
    assert tr.velocity(15.0) == pytest.approx((10.0, 0.0), abs=0.01)
    assert tr.velocity(25.0) == (0.0, 0.0)
    coords = [[lon, lat] for _, lat, lon in ((t, *ned_to_geodetic(n, e, *HOME)) for t, n, e in pts)]
    doc = {"type": "Feature", "geometry": {"type": "LineString", "coordinates": coords},
           "properties": {"utc": ["2026-12-16T20:00:00Z", "2026-12-16T20:00:10Z", "2026-12-16T20:00:20Z"]}}
    (tmp_path / "b.geojson").write_text(json.dumps(doc))
    tr2 = load_track(tmp_path / "b.geojson", *HOME, MissionClock(parse_utc("2026-12-16T20:00:00Z")))
    assert tr2.position(15.0) == pytest.approx((50.0, 100.0), abs=0.01)
    with pytest.raises(ScenarioError, match="start time"):
        load_track(tmp_path / "b.geojson", *HOME)
    (tmp_path / "bad.csv").write_text("time,lat,lon\n0,1,2\n")
    with pytest.raises(ScenarioError, match=r"bad\.csv: the CSV header must name"):
        load_track(tmp_path / "bad.csv", *HOME)
    (tmp_path / "back.csv").write_text("t_s,lat_deg,lon_deg\n5,40.79,-77.86\n1,40.79,-77.86\n")
    with pytest.raises(ScenarioError, match="increase"):
        load_track(tmp_path / "back.csv", *HOME)


def test_detection_schema():
    d = decode_detection(b'{"t_unix": 1797000012.25, "lat_deg": 40.79, "lon_deg": -77.86, "sigma_m": 8}')
    assert (d.t_unix, d.sigma_m, d.vel_ne_m_s) == (1797000012.25, 8.0, None)
    d = decode_detection(json.dumps({"t_unix": 1, "lat_deg": 0, "lon_deg": 0, "vel_north_m_s": 1,
                                     "vel_east_m_s": 2}).encode())
    assert d.vel_ne_m_s == (1.0, 2.0)
    for bad, why in [(b"\xff", "UTF-8"), (b"[1]", "object"), (b'{"lat_deg": 0, "lon_deg": 0}', "t_unix"),
                     (b'{"t_unix": 1, "lat_deg": 95, "lon_deg": 0}', "latitude"),
                     (b'{"t_unix": 1, "lat_deg": 0, "lon_deg": 0, "vel_north_m_s": 1}', "both"),
                     (b'{"t_unix": 1, "lat_deg": 0, "lon_deg": 0, "color": 1}', "unknown"),
                     (b'{"t_unix": NaN, "lat_deg": 0, "lon_deg": 0}', "finite")]:
        with pytest.raises(ProtocolError, match=why):
            decode_detection(bad)


def test_telemetry_stamped_apart_is_paired_at_the_attitude_instant():
    pos = Position(10.000, 100.0, 200.0, 20.0, 0.0)
    st = compose(pos, Attitude(10.040, 0.1, 0.0), 20.0, (0.0, 0.0))
    assert st.t_s == 10.040 and st.x[0] == pytest.approx(100.8) and st.bank_rad == 0.1
    assert compose(pos, Attitude(11.0, 0.0, 0.0), 20.0, (0.0, 0.0)) is None  # too far apart


def test_a_state_carried_a_fraction_of_a_second():
    st = VehicleState(0.0, np.array([0.0, 0.0, 20.0, 0.0]), math.radians(30), (0.0, 2.0))
    ahead = st.at(0.1)
    rate = 9.80665 * math.tan(math.radians(30)) / 20
    assert ahead.t_s == 0.1 and ahead.x[0] == pytest.approx(2.0, abs=0.01)
    assert ahead.x[1] == pytest.approx(0.2 + 20 * math.sin(0.05 * rate) * 0.1, abs=1e-6)  # wind + the turn
    assert ahead.x[3] == pytest.approx(rate * 0.1)
    assert st.at(0.0) is st


def test_fence():
    f = Fence(radius_m=1000, alt_min_m=50, alt_max_m=150)
    assert f.breach(600, 600, 100) is None
    assert "fence radius" in f.breach(800, 800, 100)
    assert "band" in f.breach(0, 0, 200)
    assert f.first_breach(np.array([[0, 0], [2000, 0]]), 100).startswith("2000 m")
