"""A simulated vehicle's MAVLink endpoint serviced on a thread, and the agent's bridge to
it: shared by the MAVLink tests."""

import threading
import time

import numpy as np
from pymavlink import mavutil

from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.sim.ardupilot.autopilot import Autopilot
from cloverleaf.sim.ardupilot.endpoint import Home, MavlinkEndpoint
from cloverleaf.sim.ardupilot.telemetry import Stamping

START_UNIX = 1_797_000_000.0  # the mission's start (UTC) in these tests


def wait(cond, timeout=15.0):
    """True as soon as cond() is (polled every 20 ms), else cond() at the deadline: generous,
    so a slow machine only takes longer."""
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.02)
    return cond()


class Vehicle:
    """One simulated vehicle endpoint serviced on a thread, flying a kinematic model."""

    def __init__(self, scenario_dir, stamping="lockstep", boot_s=0.0, signing_key=None, gimbal=None):
        self.scenario = load_scenario(scenario_dir / "case2.toml")
        v = self.scenario.vehicles[0]
        self.ap = Autopilot(v.limits, v.initial_state(), v.alt_m)
        home = Home(self.scenario.home_lat_deg, self.scenario.home_lon_deg, self.scenario.home_alt_m)
        self.ep = MavlinkEndpoint(v.id, 1, self.ap, home,
                                  stamping=Stamping(kind=stamping, boot_s=boot_s, start_unix_s=START_UNIX),
                                  signing_key=signing_key, gimbal=gimbal)
        self.x = v.initial_state()
        self.t = 0.0
        self.paused = threading.Event()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.loop, daemon=True)
        self.thread.start()

    def loop(self):
        from cloverleaf.kernel.models import rk4_step

        while not self.stop.is_set():
            self.ep.poll(0.01)
            if self.paused.is_set():
                continue
            u = self.ap.step(self.x, self.t, 0.02, np.zeros(2))
            self.x = rk4_step(self.x, lambda _t, u=u: u, self.t, 0.02, np.zeros(2))
            self.t += 0.02
            self.ep.update(self.x, self.t, np.zeros(2))
            time.sleep(0.005)

    def close(self):
        self.stop.set()
        self.thread.join(2)
        self.ep.close()


def make_bridge(vehicle, **kw):
    from cloverleaf.agents.mavlink_bridge import BridgeConfig, MavlinkBridge

    s = vehicle.scenario
    kw = {"engage": True, **kw}
    return MavlinkBridge(BridgeConfig(connection=f"udpout:127.0.0.1:{vehicle.ep.port}", vehicle_id="uav1",
                                      home_lat_deg=s.home_lat_deg, home_lon_deg=s.home_lon_deg, alt_m=91.44,
                                      mission_start_unix_s=START_UNIX, **kw))




# --------------------------------------------------------------------------- a pymavlink ground station
def gcs(vehicle, sysid=250):
    """A ground station linked to the vehicle (it has heard a heartbeat)."""
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{vehicle.ep.port}", source_system=sysid)
    m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    assert m.recv_match(type="HEARTBEAT", blocking=True, timeout=5) is not None
    return m


def recv(m, kind, timeout=3.0, cond=lambda msg: True):
    """The next `kind` message for which cond holds, or None after timeout s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = m.recv_match(type=kind, blocking=True, timeout=0.5)
        if msg is not None and cond(msg):
            return msg
    return None


def ack(m, command, timeout=3.0):
    return recv(m, "COMMAND_ACK", timeout, lambda a: a.command == command)


def command(m, cmd, *p):
    """COMMAND_LONG cmd with params p (the rest 0); its COMMAND_ACK."""
    m.mav.command_long_send(1, 1, cmd, 0, *(list(p) + [0] * (7 - len(p))))
    return ack(m, cmd)
