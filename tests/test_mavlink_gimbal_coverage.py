"""Through `--link mavlink` a gimballed camera looks where the simulated mount is — the
attitude it reports — not where a plan or a command says: coverage is counted from the
device's angles, and a target beyond the resolution limit is not seen (the MAVLink fleet and
the mission, stepped here; a pymavlink ground station commands the mount over real UDP)."""

import math
import time
import tomllib

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as M

from cloverleaf.kernel.scenario import parse_scenario
from cloverleaf.protocol.mavlink import units as mu
from cloverleaf.sim.ardupilot.fleet import MavlinkFleet
from cloverleaf.sim.fleet import FleetOptions
from cloverleaf.sim.mission import Mission
from cloverleaf.sim.reporting.summary import view_matrix

SCENARIO = """
name = "gimbal_mavlink"
duration_s = 30.0
[[vehicles]]
id = "uav1"
alt_m = 100.0
initial = {{ north_m = -100.0, east_m = -60.0, speed_m_s = 20.0, heading_deg = 90.0 }}
camera = {{ mount = "gimbal", tilt_max_deg = 60.0, rate_max_deg_s = 30.0{extra} }}
[[targets]]
id = "tgt1"
"""


def ground_station(ep):
    """A pymavlink client of the endpoint (the fleet is serviced by the test, not a thread)."""
    return mavutil.mavlink_connection(f"udpout:127.0.0.1:{ep.port}", source_system=250)


def fly(mission, steps, serve):
    for _ in range(steps):
        mission.step(lockstep=False)
        serve()


@pytest.fixture
def flown(tmp_path):
    made = []

    def make(extra=""):
        scenario = parse_scenario(tomllib.loads(SCENARIO.format(extra=extra)), "gimbal_mavlink.toml")
        fleet = MavlinkFleet(scenario, FleetOptions(start_unix_s=1_797_000_000.0))
        mission = Mission(scenario, fleet)
        made.append(fleet)
        mission.start()
        return scenario, fleet, mission

    yield make
    for f in made:
        f.close()


def test_the_camera_looks_where_the_mount_is_not_where_the_plan_or_command_says(flown):
    scenario, fleet, mission = flown()
    ep = fleet.endpoints["uav1"]
    veh = mission.world.vehicles["uav1"]
    fly(mission, 20, fleet.service)
    # nobody has pointed the mount: it looks straight down (MNT1_NEUTRAL), whatever the world would aim at
    assert veh.tilt_rad == pytest.approx(0.0, abs=1e-9) == ep.mount.tilt_rad
    m = ground_station(ep)
    lat, lon = mu.ned_to_global_e7(0.0, 0.0, scenario.home_lat_deg, scenario.home_lon_deg)
    m.mav.command_int_send(1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0, 0,
                           0, lat, lon, 0.0)
    deadline = time.monotonic() + 5
    while ep.mount.roi is None and time.monotonic() < deadline:
        fleet.service()
        time.sleep(0.01)
    assert ep.mount.roi is not None
    fly(mission, 1, fleet.service)
    # one step later the mount has moved at most its rate: so has the camera the coverage counts
    assert 0 < veh.tilt_rad <= math.radians(30.0) * scenario.step_s + 1e-9
    assert (veh.tilt_rad, veh.pan_rad) == (ep.mount.tilt_rad, ep.mount.pan_rad)
    fly(mission, 39, fleet.service)
    rec = mission.finish({}, 0.0)
    views = view_matrix(rec)[0]
    tilts = rec.tracks["uav1"].gimbal_rad[0]
    assert not views[:20].any()  # straight down from 100+ m off: not seen
    assert views[-10:].all()  # pointed by the ROI (slewed at 30°/s): seen from 100+ m off
    assert np.all(np.abs(np.diff(tilts)) <= math.radians(30.0) * scenario.step_s + 1e-9)
    m.close()


def test_through_the_mount_a_target_beyond_the_resolution_limit_is_not_seen(flown):
    # 0.06 m per pixel at most (a resolution range of 124 m, beyond the 100 m altitude: a scenario
    # whose camera could never see is refused): the mount points right at it (as above, where it is
    # seen), but 140+ m slant range is too far to count
    scenario, fleet, mission = flown(extra=", gsd_max_m = 0.06")
    g = scenario.vehicles[0].gimbal
    assert g.range_max_m(scenario.vehicles[0].camera) < 140.0
    ep = fleet.endpoints["uav1"]
    m = ground_station(ep)
    lat, lon = mu.ned_to_global_e7(0.0, 0.0, scenario.home_lat_deg, scenario.home_lon_deg)
    m.mav.command_int_send(1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0, 0,
                           0, lat, lon, 0.0)
    fly(mission, 60, fleet.service)
    rec = mission.finish({}, 0.0)
    assert ep.mount.roi is not None
    views = view_matrix(rec)[0]
    tr = rec.tracks["uav1"]
    target = rec.target_ne[0]
    slant = np.hypot(np.hypot(tr.states[0] - target[0], tr.states[1] - target[1]), scenario.vehicles[0].alt_m)
    assert (slant > g.range_max_m(scenario.vehicles[0].camera)).all() and not views.any()
    m.close()
