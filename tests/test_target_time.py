"""`cloverleaf target --mavlink` and its time base, over UDP: a tracker (the simulated
rover) that reboots mid-mission still gives fixes with the right mission times, with
either time source; a ground station's FOLLOW_TARGET that cannot be stamped is a warning."""

import logging
import socket
import threading
import time

import numpy as np
import pytest

from cloverleaf.protocol.codec import decode
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.transport import MemoryBus, MemoryTransport
from cloverleaf.sim.ardupilot.rover import MavlinkRover, RoverOptions
from cloverleaf.target_source import SourceConfig, TargetSource

HOME = (40.7934, -77.86, 350.0)
SPEED = 10.0  # the target drives north at this speed: a fix's position tells its true time
REBOOT_AT_S, GPS_GONE_S = 3.0, 3.0


def collect(bus, keys):
    got = []
    MemoryTransport(bus).subscribe(keys.target(), lambda k, p: got.append(decode(p)))
    return got


def source(bus, start, connection, sysid, **kw):
    return TargetSource(SourceConfig(kind="mavlink", target="tgt1", mission="m", home_lat_deg=HOME[0],
                                     home_lon_deg=HOME[1], mission_start_unix_s=start, connection=connection,
                                     sysid=sysid, **kw), MemoryTransport(bus))


@pytest.mark.parametrize("time_source", ["gps", "host"])
def test_fixes_after_a_tracker_reboot_have_the_right_mission_times(caplog, time_source):
    caplog.set_level(logging.INFO, logger="cloverleaf")
    start = time.time()  # mission time is the wall clock here: the host mapping reads it
    rover = MavlinkRover(RoverOptions(rate_hz=5.0, noise_m=0.0, vel_noise_m_s=0.0, boot_s=492.0,
                                      start_unix_s=start), HOME)
    bus, keys = MemoryBus(), Keys("m")
    got = collect(bus, keys)
    src = source(bus, start, rover.connection_string, 10, time_source=time_source)
    stop = threading.Event()

    def drive():
        rebooted = False
        while not stop.is_set():
            t = time.time() - start
            if t >= REBOOT_AT_S and not rebooted:
                rover.reboot(t, GPS_GONE_S)
                rebooted = True
            rover.update(t, np.array([SPEED * t, 0.0]), np.array([SPEED, 0.0]))
            time.sleep(0.01)

    driver = threading.Thread(target=drive, daemon=True)
    driver.start()
    try:
        src.run(max_wall_s=REBOOT_AT_S + GPS_GONE_S + 3.0)
    finally:
        stop.set()
        driver.join(2)
        rover.close()
    true_t = [f.pos_ne_m[0] / SPEED for f in got]
    errors = [abs(f.t_s - t) for f, t in zip(got, true_t, strict=True)]
    assert max(errors) < 0.05, f"fixes off their true time by up to {max(errors):.3f} s"
    after = [f.t_s for f in got if f.t_s > REBOOT_AT_S]
    assert len(after) >= 10  # and they keep coming after the reboot
    assert "tgt1: system 10 rebooted (boot clock stepped back 49" in caplog.text
    if time_source == "gps":  # no GPS time: held, none stamped through the old boot
        assert not [t for t in after if t < REBOOT_AT_S + GPS_GONE_S - 0.05]
        assert "time base re-paired by SYSTEM_TIME: fixes resume" in caplog.text
    else:  # the host clock re-pairs at once
        assert [t for t in after if t < REBOOT_AT_S + 1.0]
        assert "time base re-paired by the host clock: fixes resume" in caplog.text


def test_follow_target_from_a_ground_station_that_sends_no_system_time_is_a_warning(caplog):
    """A GCS (system 255) streaming FOLLOW_TARGET, as QGroundControl's follow-me does, sends
    no SYSTEM_TIME: with the gps time source nothing can be stamped, and it says so."""
    from pymavlink import mavutil

    from cloverleaf.kernel import timebase
    from cloverleaf.launch import free_port

    port = free_port(socket.SOCK_DGRAM)
    bus, keys = MemoryBus(), Keys("m")
    got = collect(bus, keys)
    src = source(bus, time.time(), f"udpin:127.0.0.1:{port}", 255, component=190, message="FOLLOW_TARGET")
    th = threading.Thread(target=src.run, kwargs={"max_wall_s": timebase.WARN_AFTER_S + 2.5})
    th.start()
    time.sleep(0.3)
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    end = time.monotonic() + timebase.WARN_AFTER_S + 1.5
    k = 0
    while time.monotonic() < end:
        if k % 10 == 0:
            gcs.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        gcs.mav.follow_target_send(60_000 + 100 * k, 0b1, 407934000, -778600000, 350.0, [0.0] * 3, [0.0] * 3,
                                   [1.0, 0, 0, 0], [0.0] * 3, [0.0] * 3, 0)
        k += 1
        time.sleep(0.1)
    th.join(10)
    gcs.close()
    assert got == []
    warned = [r.getMessage() for r in caplog.records if "not stamped" in r.getMessage()]
    assert len(warned) == 1, warned  # once per interval, not per message
    assert warned[0].startswith("source-tgt1: ") and warned[0].endswith(
        " FOLLOW_TARGET messages from system 255 not stamped: no SYSTEM_TIME from that system; "
        "use --time-source host")
    assert int(warned[0].split()[1]) >= 20
