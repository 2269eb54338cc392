"""`cloverleaf target`'s sources over the in-memory transport: detections relayed (bad ones
counted and dropped), and a track file replayed against the simulator's ticks."""

import json
import threading
import time

import pytest

from cloverleaf.kernel.geodesy import ned_to_geodetic
from cloverleaf.protocol.codec import decode, encode
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.messages import TickMsg
from cloverleaf.protocol.transport import MemoryBus, MemoryTransport
from cloverleaf.target_source import SourceConfig, TargetSource

HOME = (40.7934, -77.86)
START = 1_797_451_200.0


def collect(bus, keys):
    got = []
    MemoryTransport(bus).subscribe(keys.target(), lambda k, p: got.append(decode(p)))
    return got


def test_detections_become_fixes_and_bad_ones_are_dropped():
    bus, keys = MemoryBus(), Keys("m")
    got = collect(bus, keys)
    src = TargetSource(SourceConfig(kind="detections", target="tgt1", mission="m", home_lat_deg=HOME[0],
                                    home_lon_deg=HOME[1], mission_start_unix_s=START), MemoryTransport(bus))
    th = threading.Thread(target=src.run, kwargs={"max_wall_s": 1.0})
    th.start()
    time.sleep(0.1)
    det = MemoryTransport(bus)
    lat, lon = ned_to_geodetic(120.0, -40.0, *HOME)
    det.publish(keys.detection("tgt1"), json.dumps({"t_unix": START + 12.5, "lat_deg": lat, "lon_deg": lon,
                                                    "sigma_m": 8.0}).encode())
    det.publish(keys.detection("tgt1"), b'{"t_unix": "soon"}')
    th.join(5)
    assert len(got) == 1 and src.dropped == 1
    fix = got[0]
    assert fix.target == "tgt1" and fix.t_s == 12.5 and fix.sigma_m == 8.0 and fix.vel_sigma_m_s < 0
    assert fix.pos_ne_m == pytest.approx((120.0, -40.0), abs=1e-3)


def test_a_track_file_is_replayed_against_the_ticks(tmp_path):
    rows = ["t_s,lat_deg,lon_deg"]
    for t in range(0, 11):
        lat, lon = ned_to_geodetic(0.0, 5.0 * t, *HOME)
        rows.append(f"{t},{lat:.9f},{lon:.9f}")
    (tmp_path / "t.csv").write_text("\n".join(rows) + "\n")
    bus, keys = MemoryBus(), Keys("m")
    got = collect(bus, keys)
    src = TargetSource(SourceConfig(kind="file", target="tgt1", mission="m", home_lat_deg=HOME[0],
                                    home_lon_deg=HOME[1], file=str(tmp_path / "t.csv"), sigma_m=1.0),
                       MemoryTransport(bus))
    th = threading.Thread(target=src.run, kwargs={"max_wall_s": 5.0})
    th.start()
    sim = MemoryTransport(bus)
    time.sleep(0.1)
    sim.publish(keys.tick(), encode(TickMsg(sender="sim", seq=1, t_s=4.0, cycle=2)))
    time.sleep(0.2)
    assert [f.t_s for f in got] == [0.0, 1.0, 2.0, 3.0, 4.0]  # nothing from the future
    assert got[-1].pos_ne_m == pytest.approx((0.0, 20.0), abs=1e-3)
    assert got[-1].vel_ne_m_s == pytest.approx((0.0, 5.0), abs=1e-3)
    sim.publish(keys.tick(), encode(TickMsg(sender="sim", seq=2, t_s=4.0, cycle=0, final=True)))
    th.join(5)
    assert not th.is_alive() and len(got) == 5  # the final tick ends the replay


def test_a_mavlink_tracker_streaming_follow_target_is_published_in_mission_time():
    """A tracker (system 20) with its own boot clock: SYSTEM_TIME maps it to UTC, and its
    FOLLOW_TARGET reports (covariance, velocity) become fixes; another system is ignored."""
    import socket

    from pymavlink import mavutil

    from cloverleaf.launch import free_port

    port = free_port(socket.SOCK_DGRAM)
    bus, keys = MemoryBus(), Keys("m")
    got = collect(bus, keys)
    src = TargetSource(SourceConfig(kind="mavlink", target="tgt1", mission="m", home_lat_deg=HOME[0],
                                    home_lon_deg=HOME[1], mission_start_unix_s=START,
                                    connection=f"udpin:127.0.0.1:{port}", sysid=20, message="FOLLOW_TARGET"),
                       MemoryTransport(bus))
    th = threading.Thread(target=src.run, kwargs={"max_wall_s": 4.0})
    th.start()
    time.sleep(0.3)
    tracker = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=20, source_component=1)
    stranger = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=21, source_component=1)
    boot_ms = 500_000  # powered up long before the mission
    lat, lon = ned_to_geodetic(-50.0, 75.0, *HOME)
    for k in range(5):
        tracker.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GROUND_ROVER, mavutil.mavlink.MAV_AUTOPILOT_GENERIC, 0,
                                   0, 0)
        tracker.mav.system_time_send(round((START + 30.0 + k) * 1e6), boot_ms + 1000 * k)
        tracker.mav.follow_target_send(boot_ms + 1000 * k + 200, 0b11, round(lat * 1e7), round(lon * 1e7), 350.0,
                                       [3.0, -1.0, 0.0], [0.0] * 3, [1.0, 0.0, 0.0, 0.0], [0.0] * 3,
                                       [16.0, 16.0, 1.0], 0)
        stranger.mav.follow_target_send(boot_ms, 0b11, 0, 0, 0.0, [0.0] * 3, [0.0] * 3, [1.0, 0, 0, 0], [0.0] * 3,
                                        [0.0] * 3, 0)
        time.sleep(0.1)
    th.join(6)
    assert [f.t_s for f in got][-3:] == [32.2, 33.2, 34.2]
    fix = got[-1]
    assert fix.pos_ne_m == pytest.approx((-50.0, 75.0), abs=0.02) and fix.sigma_m == 4.0
    assert fix.vel_ne_m_s == (3.0, -1.0) and src.dropped >= 5  # the stranger's messages
