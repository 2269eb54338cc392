"""An independent MAVLink client against the simulated autopilot: MAVSDK (the native
binding, `mavsdk` >= 4) connects to `cloverleaf sim --link mavlink` as a ground station would,
and reads home, position, attitude, flight mode and parameters (a float and the integers
ArduPlane types as integers); its `goto_location` (which always sends DO_REPOSITION with
NaN yaw, "keep heading") flies the vehicle there, `hold` and `return_to_launch` switch it."""

import math
import socket
import subprocess
import sys
import time

import pytest

from cloverleaf.kernel.geodesy import geodetic_to_ned, ned_to_geodetic
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.launch import free_port

mavsdk = pytest.importorskip("mavsdk")
pytestmark = pytest.mark.slow


def test_mavsdk_reads_the_vehicle_and_flies_it_to_a_point(scenario_dir):
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.param import Param
    from mavsdk.plugins.telemetry import FlightMode, Telemetry

    s = load_scenario(scenario_dir / "case2.toml")
    port = free_port(socket.SOCK_DGRAM)
    sim = subprocess.Popen([sys.executable, "-m", "cloverleaf.cli", "--log-level", "warning", "sim",
                            str(scenario_dir / "case2.toml"), "--mavlink-ports", str(port), "--no-agents",
                            "--clock", "realtime", "--speed", "5", "--stamping", "ardupilot", "--boot-s", "123",
                            "--listen", f"tcp/127.0.0.1:{free_port()}"], stdout=subprocess.PIPE, text=True)
    m = None
    try:
        while "ready" not in (sim.stdout.readline() or "ready"):
            pass
        m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        m.add_any_connection(f"udpout://127.0.0.1:{port}")
        system = m.first_autopilot(10.0)
        assert system is not None, "MAVSDK found no autopilot"
        tel, act, par = Telemetry(system), Action(system), Param(system)
        deadline = time.monotonic() + 10
        while tel.home().latitude_deg != pytest.approx(s.home_lat_deg, abs=1e-6) and time.monotonic() < deadline:
            time.sleep(0.2)
        home = tel.home()
        assert (home.latitude_deg, home.longitude_deg) == pytest.approx((s.home_lat_deg, s.home_lon_deg), abs=1e-6)
        assert home.absolute_altitude_m == pytest.approx(s.home_alt_m, abs=0.01)
        v = s.vehicles[0]
        pos = tel.position()
        n, e = geodetic_to_ned(pos.latitude_deg, pos.longitude_deg, s.home_lat_deg, s.home_lon_deg)
        assert math.hypot(n - v.north_m, e - v.east_m) < 200  # near its start, a few seconds in
        assert pos.relative_altitude_m == pytest.approx(v.alt_m, abs=1.0)
        assert abs(tel.attitude_euler().yaw_deg) <= 180
        assert par.get_param_float("ROLL_LIMIT_DEG") == pytest.approx(math.degrees(v.limits.bank_max_rad), abs=1e-3)
        assert par.get_param_int("SYSID_THISMAV") == 1  # an INT16, as ArduPlane types it
        assert par.get_param_int("THR_MAX") == 100
        lat, lon = ned_to_geodetic(v.north_m + 900.0, v.east_m + 300.0, s.home_lat_deg, s.home_lon_deg)
        act.goto_location(lat, lon, s.home_alt_m + 100.0, float("nan"))  # raises unless ACCEPTED

        def dist() -> float:
            p = tel.position()
            return math.hypot(*geodetic_to_ned(p.latitude_deg, p.longitude_deg, lat, lon))

        d0, deadline = dist(), time.monotonic() + 20
        while dist() > 150 and time.monotonic() < deadline:
            time.sleep(0.5)
        assert d0 > 600 and dist() < 150, f"the vehicle did not reach the point: {d0:.0f} m -> {dist():.0f} m"
        assert tel.position().relative_altitude_m == pytest.approx(100.0, abs=1.0)
        act.hold()  # ArduPlane's LOITER, which MAVSDK calls HOLD
        deadline = time.monotonic() + 5
        while tel.flight_mode() != FlightMode.HOLD and time.monotonic() < deadline:
            time.sleep(0.2)
        assert tel.flight_mode() == FlightMode.HOLD
        act.return_to_launch()  # NAV_RETURN_TO_LAUNCH: raises unless ACCEPTED
        deadline = time.monotonic() + 5
        while tel.flight_mode() != FlightMode.RETURN_TO_LAUNCH and time.monotonic() < deadline:
            time.sleep(0.2)
        assert tel.flight_mode() == FlightMode.RETURN_TO_LAUNCH
    finally:
        if m is not None:
            m.destroy()
        sim.terminate()
        sim.wait(10)
