"""Issue 19: a live view of the team, recordings that open in Foxglove, results on a map.

The live test starts `cloverleaf launch scenarios/case4.toml --view` (separate processes,
real Zenoh, the viewer a read-only participant serving the Foxglove SDK's WebSocket
server) and connects with a Foxglove WebSocket protocol client written here against the
published protocol (https://github.com/foxglove/ws-protocol) on the `websockets` library,
independent of the server's implementation. The map exports are checked with the
`geojson` package (RFC 7946 objects) and pymap3d's ellipsoid geodesics.
"""

import asyncio
import contextlib
import dataclasses
import json
import math
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pymap3d.vincenty
import pytest

from cloverleaf.kernel.geodesy import ned_to_geodetic_arrays
from cloverleaf.protocol.zenoh_transport import mission_acl

HOME = (40.7934, -77.86)
# the SDK's server speaks the protocol as "foxglove.sdk.v1" (the same framing as v1)
PROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


# -- a Foxglove WebSocket client (the protocol, not our code) ----------------------------
async def _watch(port: int, seconds: float) -> tuple[dict[int, str], dict[str, int]]:
    import websockets

    deadline = asyncio.get_running_loop().time() + 60.0
    while True:  # the viewer starts with the mission's launch: retry until it listens
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=PROTOCOLS)
            break
        except OSError:
            if asyncio.get_running_loop().time() > deadline:
                raise
            await asyncio.sleep(0.2)
    channels: dict[int, str] = {}
    by_sub: dict[int, str] = {}
    counts: dict[str, int] = {}
    async with ws:
        async def receive() -> None:
            async for frame in ws:
                if isinstance(frame, str):
                    op = json.loads(frame)
                    if op["op"] == "advertise":
                        subs = []
                        for ch in op["channels"]:
                            channels[ch["id"]] = ch["topic"]
                            by_sub[ch["id"]] = ch["topic"]  # subscription id = channel id
                            subs.append({"id": ch["id"], "channelId": ch["id"]})
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif frame[0] == 0x01:  # Message Data: opcode, u32 subscription id, u64 log time, payload
                    (sub_id,) = struct.unpack_from("<I", frame, 1)
                    counts[by_sub[sub_id]] = counts.get(by_sub[sub_id], 0) + 1

        with contextlib.suppress(TimeoutError, websockets.ConnectionClosed):  # the viewer closes at the end
            await asyncio.wait_for(receive(), seconds)
    return channels, counts


def _coverage(path):
    s = json.loads(path.read_text())
    return s["coverage"], s["overlap"]


@pytest.mark.slow
def test_launch_view_serves_foxglove_and_records_mcap(scenario_dir, tmp_path):
    from mcap.reader import make_reader

    port = 18765 + (hash(str(tmp_path)) % 1000)
    mcap_file, out = tmp_path / "run.mcap", tmp_path / "view.json"
    cmd = [sys.executable, "-m", "cloverleaf.cli", "launch", str(scenario_dir / "case4.toml"), "--quiet",
           "--view", "--view-port", str(port), "--view-wait", "60", "--record-mcap", str(mcap_file),
           "--json", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        channels, counts = asyncio.run(_watch(port, 240.0))
        assert proc.wait(timeout=300) == 0, proc.stderr.read() if proc.stderr else ""
    finally:
        if proc.poll() is None:
            proc.kill()
    topics = set(channels.values())
    for vid in ("uav1", "uav2"):
        assert {f"/{vid}/pose", f"/{vid}/location", f"/{vid}/plan", f"/{vid}/footprint"} <= topics
        assert counts.get(f"/{vid}/pose", 0) >= 40 and counts.get(f"/{vid}/location", 0) >= 40
        assert counts.get(f"/{vid}/plan", 0) >= 40, counts  # one plan per replan, 50 in 100 s
        assert counts.get(f"/{vid}/footprint", 0) >= 40
    assert counts.get("/tgt1/fix", 0) > 0 and counts.get("/view/in_view", 0) > 0
    assert counts.get("/tgt1/estimate/uav1", 0) >= 40 and counts.get("/tgt1/estimate/uav2", 0) >= 40
    assert counts.get("/tgt1/ellipse/uav1", 0) >= 40 and counts.get("/tgt1/ellipse/uav2", 0) >= 40

    # the mission is the same with the viewer as without (lockstep: identical)
    plain = tmp_path / "plain.json"
    subprocess.run([sys.executable, "-m", "cloverleaf.cli", "launch", str(scenario_dir / "case4.toml"), "--quiet",
                    "--json", str(plain)], check=True, capture_output=True, timeout=300)
    assert _coverage(out) == _coverage(plain)

    # the recording, read back with the mcap reader
    per_topic: dict[str, int] = {}
    first = last = None
    with open(mcap_file, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            per_topic[channel.topic] = per_topic.get(channel.topic, 0) + 1
            first = message.log_time if first is None else min(first, message.log_time)
            last = message.log_time if last is None else max(last, message.log_time)
    assert per_topic.get("/uav1/plan", 0) >= 40 and per_topic.get("/uav2/pose", 0) >= 40
    assert topics <= set(per_topic) | {"/uav1/status", "/uav2/status", "/view/membership"}
    assert (last - first) / 1e9 >= 95.0  # mission time: 0 .. 98 s of a 100 s mission


# -- results on a map ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def report_dir(scenario_dir, tmp_path_factory):
    from cloverleaf.closed_loop import run_closed_loop
    from cloverleaf.kernel.scenario import load_scenario
    from cloverleaf.sim.reporting.report import write_report

    rec = run_closed_loop(load_scenario(scenario_dir / "case4.toml"))
    out = tmp_path_factory.mktemp("report")
    write_report(rec, out)
    return out


@pytest.mark.slow
def test_geojson_is_rfc7946_and_on_the_ellipsoid(report_dir):
    import geojson

    fc = geojson.loads((report_dir / "tracks.geojson").read_text())
    assert isinstance(fc, geojson.FeatureCollection) and fc.is_valid, fc.errors()
    kinds = {f["properties"]["kind"] for f in fc["features"]}
    assert kinds == {"path", "first_plan", "footprint", "target"}
    pts = [c for f in fc["features"] for c in (f["geometry"]["coordinates"][0] if f["geometry"]["type"] == "Polygon"
                                                else f["geometry"]["coordinates"])]
    lon, lat = np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
    dist, _az = pymap3d.vincenty.vdist(HOME[0], HOME[1], lat, lon)
    assert np.max(dist) < 2000.0
    paths = [f for f in fc["features"] if f["properties"]["kind"] == "path"]
    assert {f["properties"]["vehicle"] for f in paths} == {"uav1", "uav2"}
    assert all(len(f["properties"]["t_s"]) == len(f["geometry"]["coordinates"]) for f in paths)


def test_500_m_north_in_ned_is_500_m_north_on_the_ellipsoid():
    lat, lon = ned_to_geodetic_arrays(np.array([500.0]), np.array([0.0]), *HOME, 350.0)
    dist, az = pymap3d.vincenty.vdist(HOME[0], HOME[1], lat[0], lon[0])
    assert dist == pytest.approx(500.0, abs=0.5) and min(az, 360.0 - az) < 0.01


@pytest.mark.slow
def test_kml_tracks_are_time_stamped_and_the_html_page_stands_alone(report_dir):
    root = ET.parse(report_dir / "tracks.kml").getroot()
    ns = {"k": "http://www.opengis.net/kml/2.2", "gx": "http://www.google.com/kml/ext/2.2"}
    tracks = root.findall(".//gx:Track", ns)
    assert len(tracks) == 3  # two aircraft and the target
    for trk in tracks:
        assert len(trk.findall("k:when", ns)) == len(trk.findall("gx:coord", ns)) > 900
    page = (report_dir / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 3 and ".png\"" not in page
    assert "<table>" in page and "coverage after first sight" in page


# -- read-only ----------------------------------------------------------------------------
def test_the_viewer_certificate_may_only_read():
    acl = mission_acl(["uav1", "viewer"])
    policy = next(p for p in acl["policies"] if p["id"] == "viewer")
    assert policy["rules"] == ["read", "deliver"]
    rules = {r["id"]: r for r in acl["rules"]}
    assert all("put" not in rules[r]["messages"] or rules[r]["flows"] == ["egress"] for r in policy["rules"])


def test_a_malformed_mesh_message_is_counted_and_dropped(scenario_dir):
    from cloverleaf.kernel.scenario import load_scenario
    from cloverleaf.live_view import LiveView, ViewConfig
    from cloverleaf.protocol.transport import MemoryBus, MemoryTransport

    view = LiveView(load_scenario(scenario_dir / "case4.toml"), ViewConfig(mission="m", port=None),
                    MemoryTransport(MemoryBus()))
    try:
        assert view.handle("msg", b"\x00garbage") is True
        assert view.malformed == 1 and sum(view.counts.values()) == 0
    finally:
        view.close()


def test_the_view_draws_each_agents_two_sigma_ellipse(scenario_dir, tmp_path):
    from _messages import samples
    from mcap.reader import make_reader

    from cloverleaf.kernel.ellipse import sigma_ellipse
    from cloverleaf.kernel.scenario import load_scenario
    from cloverleaf.live_view import LiveView, ViewConfig
    from cloverleaf.protocol.codec import encode
    from cloverleaf.protocol.transport import MemoryBus, MemoryTransport

    P = (400.0, 120.0, 100.0)
    pts = np.array(sigma_ellipse((10.0, -5.0), P)) - (10.0, -5.0)
    m = np.einsum("ij,jk,ik->i", pts, np.linalg.inv([[P[0], P[1]], [P[1], P[2]]]), pts)
    assert np.allclose(m, 4.0)  # every point 2 sigma out
    assert len(sigma_ellipse((0.0, 0.0), (1.0, 2.0, 1.0))) == 36  # not a covariance: drawn, clipped, no crash
    plan = samples()["plan"]
    view = LiveView(load_scenario(scenario_dir / "case4.toml"),
                    ViewConfig(mission="m", port=None, record_mcap=str(tmp_path / "e.mcap")),
                    MemoryTransport(MemoryBus()))
    try:
        with_cov = dataclasses.replace(plan, estimates=(("tgt1", (10.0, -5.0, 0.0, 0.0)),), estimate_cov=(("tgt1", P),))
        assert view.handle("msg", encode(with_cov)) is True
        assert view.handle("msg", encode(dataclasses.replace(with_cov, estimate_cov=()))) is True  # an older agent
    finally:
        view.close()
    assert view.counts.get("/tgt1/ellipse/uav1") == 1 and view.counts.get("/tgt1/estimate/uav1") == 2
    with open(tmp_path / "e.mcap", "rb") as f:
        topics = [c.topic for _s, c, _m in make_reader(f).iter_messages()]
    assert topics.count("/tgt1/ellipse/uav1") == 1


def test_the_view_points_a_gimbals_footprint_at_its_plans_aim(scenario_dir):
    from _messages import samples

    from cloverleaf.kernel.gimbal import Gimbal
    from cloverleaf.kernel.scenario import load_scenario
    from cloverleaf.live_view import LiveView, ViewConfig
    from cloverleaf.protocol.codec import encode
    from cloverleaf.protocol.messages import StateMsg, TargetMsg
    from cloverleaf.protocol.transport import MemoryBus, MemoryTransport

    view = LiveView(load_scenario(scenario_dir / "case2_gimbal.toml"), ViewConfig(mission="m", port=None),
                    MemoryTransport(MemoryBus()))
    tgt = TargetMsg(sender="sim", seq=1, t_s=0.0, target="tgt1", pos_ne_m=(0.0, 120.0), vel_ne_m_s=(0.0, 0.0))
    plan = dataclasses.replace(samples()["plan"], gimbal=Gimbal().pack(), aim=(0.0, 120.0, 0.0, 0.0))
    state = StateMsg(sender="sim", seq=2, t_s=plan.t_s, vehicle="uav1", state=np.array([0.0, 0.0, 20.0, 0.0]),
                     bank_rad=0.0, wind_ne_m_s=(0.0, 0.0))
    try:
        for msg in (tgt, plan, state):
            assert view.handle("msg", encode(msg)) is True
        tilt, pan = view.pointing["uav1"]
        assert tilt == pytest.approx(math.atan2(120.0, 91.44)) and pan == pytest.approx(math.pi / 2)
        assert view._cost("uav1", view.states["uav1"], tgt) < 1.0  # 120 m to the right: seen through the gimbal
    finally:
        view.close()
