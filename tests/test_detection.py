"""Camera detections (issue 28): the simulated detector, the cue, the gate, the search aims."""

import math

import numpy as np
import pytest

from cloverleaf.agents.targets import TargetBook
from cloverleaf.kernel.detection_model import DetectionSettings, geolocate, geolocation_sigma_m, ground_point, pixel_of
from cloverleaf.kernel.eventlog import EventLog
from cloverleaf.kernel.models import Camera
from cloverleaf.kernel.scenario import ScenarioError, parse_scenario
from cloverleaf.kernel.search import SearchSettings, TargetStart, camera_filter, search_aim, searching
from cloverleaf.kernel.target_filter import UNKNOWN_VELOCITY, FilterSettings, Fix, TargetFilter
from cloverleaf.sim.reporting.estimation import target_estimation
from cloverleaf.sim.truth.cameras import Cameras
from cloverleaf.sim.truth.world import World

CAM = Camera()


def _scenario(extra: str = "", target: str = "") -> dict:
    import tomllib

    text = f"""
name = "t"
duration_s = 20.0
{extra}
[[vehicles]]
id = "uav1"
alt_m = 91.44
initial = {{ north_m = 0.0, east_m = 0.0, speed_m_s = 20.0, heading_deg = 0.0 }}

[[targets]]
id = "tgt1"
{target}
"""
    return tomllib.loads(text)


def _det(t, n, e, sigma=3.0):
    return Fix(t_s=t, pos_ne_m=(n, e), sigma_m=sigma, vel_sigma_m_s=UNKNOWN_VELOCITY)


def test_a_noiseless_pixel_geolocates_to_the_target_through_any_attitude():
    pos, tgt = np.array([10.0, 20.0]), np.array([40.0, 60.0])
    for att in ((0.0, 0.0, 0.0), (0.3, 0.05, 1.0), (-0.4, -0.1, -2.5)):
        px = pixel_of(pos, 91.44, att, tgt, CAM)
        assert px is not None
        assert np.allclose(ground_point(px, pos, 91.44, att, CAM), tgt, atol=1e-6)


def test_the_reported_sigma_matches_the_geolocation_error_and_grows_off_axis():
    s = DetectionSettings()
    rng = np.random.default_rng(3)
    pos, att, tgt = np.array([0.0, 0.0]), (0.4, 0.0, 0.0), np.array([0.0, 40.0])
    px = pixel_of(pos, 91.44, att, tgt, CAM)
    z2 = []
    for _ in range(3000):
        got = geolocate(px, pos, 91.44, att, CAM, s, rng)
        assert got is not None
        point, sigma = got
        z2.append(float(np.sum((point - tgt) ** 2)) / sigma ** 2)
    assert 0.5 < np.mean(z2) / 2.0 < 1.2  # per-axis normalised error about 1: not overconfident
    near = geolocation_sigma_m(pos, 91.44, np.array([0.0, 5.0]), CAM, s)
    far = geolocation_sigma_m(pos, 91.44, np.array([0.0, 150.0]), CAM, s)
    assert far > 1.5 * near


def test_an_aircraft_detects_only_what_is_in_its_own_image():
    sc = parse_scenario(_scenario(target="north_m = 0.0\neast_m = 0.0"))  # right below: in view
    w = World(sc)
    cams = Cameras(sc)
    cams.look(w)
    assert cams.take() and cams.made == 1
    sc_far = parse_scenario(_scenario(target="north_m = 0.0\neast_m = 400.0"))
    cams_far = Cameras(sc_far)
    cams_far.look(World(sc_far))
    assert cams_far.take() == [] and cams_far.made == 0


def test_detections_follow_the_frame_rate_and_the_probability():
    sc = parse_scenario(_scenario(extra="[detection]\nframe_hz = 2.0\np_detect = 0.5\nseed = 4\n"))
    w, cams = World(sc), Cameras(sc)
    frames = 0
    for k in range(200):  # 20 s at 0.1 s, the target below the aircraft (held there)
        w.t_s = 0.1 * k
        before = cams.next_s
        cams.look(w)
        frames += cams.next_s != before
    assert frames == 40
    assert 10 <= cams.made <= 30


def test_a_cue_starts_the_filter_with_its_circle_as_two_sigma():
    f = TargetFilter(camera_filter(FilterSettings()))
    f.start_from(100.0, -50.0, 300.0, 8.0, 0.0)
    mean, P = f.position_cov(0.0)
    assert tuple(mean) == (100.0, -50.0)
    assert math.isclose(2.0 * math.sqrt(P[0, 0]), 300.0)
    assert searching(f, 0.0, SearchSettings())


def test_bad_detections_are_counted_and_dropped_never_fused():
    book = TargetBook("uav1", ["tgt1"], camera_filter(FilterSettings()), EventLog(None, "t"),
                      [TargetStart(id="tgt1", north_m=0.0, east_m=0.0, radius_m=200.0, vel_bound_m_s=5.0)],
                      SearchSettings())
    f = book.filters["tgt1"]
    x0 = f.x.copy()
    book.add("tgt1", _det(1.0, float("nan"), 0.0), now_s=1.0)  # not a number
    book.add("tgt1", _det(1.0, 5000.0, 0.0), now_s=1.0)  # far outside the cue's reachable region
    book.add("tgt1", _det(50.0, 10.0, 0.0), now_s=1.0)  # stamped in the future
    book.settle()
    assert np.array_equal(f.x, x0) and f.fixes == 0
    for k in reversed(range(10)):  # out of order on the mesh: fused in time order at the next plan
        book.add("tgt1", _det(2.0 + 0.2 * k, 30.0, 40.0), now_s=4.0)
    book.settle()
    book.add("tgt1", _det(3.0, 30.0, 40.0), now_s=4.0)  # older than the estimate: late
    book.add("tgt1", _det(4.2, 130.0, 40.0), now_s=4.2)  # a false alarm 100 m off a fresh track: gated
    book.settle()
    assert np.allclose(f.x[:2], (30.0, 40.0), atol=2.0)
    assert book.dropped() == {"late": 1, "invalid": 1, "gated": 2, "future": 1}
    assert f.fixes == 10


def test_a_stale_estimate_restarts_from_a_detection_in_the_reachable_region():
    f = TargetFilter(camera_filter(FilterSettings()))
    f.update(_det(0.0, 0.0, 0.0))
    for k in range(1, 10):
        f.update(_det(0.2 * k, 1.6 * k, 0.0))  # driving north at 8 m/s
    assert f.update(_det(12.0, 30.0, 60.0))  # turned out of view: far off the prediction, but it is stale
    assert np.allclose(f.x[:2], (30.0, 60.0), atol=3.0)
    assert f.update(_det(12.2, 31.0, 61.0))
    assert not f.update(_det(12.4, 130.0, 61.0)) and f.gated == 1  # fresh again: a detection 100 m off is gated


def test_the_team_searches_when_the_estimate_is_wide_and_tracks_again_at_the_first_detection():
    book = TargetBook("uav1", ["tgt1"], camera_filter(FilterSettings()), EventLog(None, "t"),
                      [TargetStart(id="tgt1", north_m=0.0, east_m=0.0, radius_m=300.0)], SearchSettings())
    aims = [book.plan_tracks(10.0, i, 2)[0].pos_ne_m for i in range(2)]
    assert "tgt1" in book.searching and aims[0] != aims[1]  # two aircraft, two parts of the region
    book.add("tgt1", _det(10.5, 120.0, -40.0), now_s=10.5)
    tr = book.plan_tracks(10.6, 0, 2)[0]
    assert "tgt1" not in book.searching
    assert np.allclose(tr.position_at(10.6), (120.0, -40.0), atol=1.0)


def test_a_search_aim_stays_in_the_region_the_target_can_have_reached():
    f = TargetFilter(camera_filter(FilterSettings()))
    f.update(Fix(t_s=0.0, pos_ne_m=(0.0, 0.0), vel_ne_m_s=(8.0, 0.0), sigma_m=3.0, vel_sigma_m_s=0.5))
    for t in (5.0, 10.0, 20.0, 40.0):
        for i in range(3):
            aim = search_aim(f, t, i, 3, SearchSettings())
            assert math.hypot(*aim.pos_ne_m) <= 9.5 * t + 1.0


def test_the_figures_from_an_estimate_history():
    t = np.arange(0.0, 30.0, 0.1)
    truth = np.stack([np.zeros_like(t), np.zeros_like(t)])
    dets = [float(x) for x in t if x < 10.0 or x > 18.0]  # one loss of 8 s
    est = {"detections": dets, "estimate": [[float(x), 1.0, 0.0, 4.0, 0.0, 4.0] for x in t]}
    figs = target_estimation(t, truth, est, 29.9)
    assert figs["first_detection_s"] == 0.0
    assert figs["reacquire_s"]["n"] == 1 and 8.0 < figs["reacquire_s"]["median"] < 8.3
    assert math.isclose(figs["estimate_err_m"]["p95"], 1.0)
    assert figs["consistency"] == 1.0  # 1 m off with sigma 2 m: inside the 2-sigma ellipse


def test_the_scenario_reads_detection_and_cue_and_refuses_nonsense():
    sc = parse_scenario(_scenario(extra="[detection]\np_detect = 0.7\nblind = [[5.0, 8.0]]\n",
                                  target="cue = { north_m = 50.0, east_m = 0.0, radius_m = 250.0, "
                                         "vel_bound_m_s = 6.0 }"))
    assert sc.detection.p_detect == 0.7 and sc.detection.blind == ((5.0, 8.0),)
    assert sc.targets[0].cue is not None and sc.targets[0].cue.radius_m == 250.0
    for bad in ("[detection]\np_detect = 1.5\n", "[detection]\nblind = [[8.0, 5.0]]\n", "[detection]\nfps = 3\n"):
        with pytest.raises(ScenarioError):
            parse_scenario(_scenario(extra=bad))
    with pytest.raises(ScenarioError, match="radius_m"):
        parse_scenario(_scenario(target="cue = { north_m = 0.0, east_m = 0.0 }"))


def test_the_expanding_square_grows_its_legs_one_spacing_every_two():
    from cloverleaf.kernel.search import expanding_square_point

    s = SearchSettings(spacing_m=70.0, square_speed_m_s=10.0)
    corners = [expanding_square_point(t, 0, 1, s) for t in (7.0, 14.0, 28.0, 42.0)]
    assert np.allclose(corners, [(70.0, 0.0), (70.0, 70.0), (-70.0, 70.0), (-70.0, -70.0)])
    turned = expanding_square_point(7.0, 1, 2, s)  # the second aircraft's square, turned 180 deg
    assert np.allclose(turned, (-70.0, 0.0), atol=1e-9)
