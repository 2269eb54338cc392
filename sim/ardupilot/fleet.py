"""The `mavlink` fleet: every vehicle behind a simulated ArduPlane and its UDP endpoint.

Each step the autopilot's inner loop gives the vehicle's control; after the step the
endpoints send the telemetry that is due, and in lockstep the simulator waits (at most
`wait_s`) for each engaged bridge's roll command for the new time, so MAVLink runs stay
reproducible. Outside the mission clock the endpoints keep heartbeats going (1 Hz wall).
A vehicle whose camera is a gimbal has a mount (`sim.ardupilot.mount`) that only its MAVLink
commands point: after each step the world's gimbal angles are the device's, the attitude its
GIMBAL_DEVICE_ATTITUDE_STATUS reports, so coverage is counted from where the mount looks, not
from what the plans aim at.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from cloverleaf.kernel.plan import Plan
from cloverleaf.kernel.scenario import Scenario
from cloverleaf.sim.ardupilot.autopilot import Autopilot, InnerLoop
from cloverleaf.sim.ardupilot.endpoint import Home, MavlinkEndpoint
from cloverleaf.sim.ardupilot.telemetry import Stamping
from cloverleaf.sim.fleet import FleetOptions
from cloverleaf.sim.truth.inner_loop import Setpoints
from cloverleaf.sim.truth.world import ControlFn, World


def _held(u: np.ndarray) -> ControlFn:
    return lambda t: u


class MavlinkFleet:
    owns_gimbals = True  # the mounts, commanded over MAVLink, point the cameras (sim.mission)

    def __init__(self, scenario: Scenario, options: FleetOptions) -> None:
        if options.ports and len(options.ports) != len(scenario.vehicles):
            raise ValueError(f"{len(options.ports)} MAVLink ports for {len(scenario.vehicles)} vehicles")
        self.step_s, self.wait_s = scenario.step_s, options.wait_s
        loop = InnerLoop(roll_tau_s=options.roll_tau_s)
        if options.boot_s and len(options.boot_s) != len(scenario.vehicles):
            raise ValueError(f"{len(options.boot_s)} boot times for {len(scenario.vehicles)} vehicles")
        home = Home(scenario.home_lat_deg, scenario.home_lon_deg, scenario.home_alt_m)
        self.autopilots = {v.id: Autopilot(v.limits, v.initial_state(), v.alt_m, loop) for v in scenario.vehicles}
        self.endpoints: dict[str, MavlinkEndpoint] = {}
        try:
            for i, v in enumerate(scenario.vehicles):
                port = options.ports[i] if options.ports else 0
                # system id = vehicle number, as ArduPilot's SYSID_THISMAV of each aircraft
                stamping = Stamping(kind=options.stamping, boot_s=options.boot_s[i] if options.boot_s else 0.0,
                                    start_unix_s=options.start_unix_s)
                self.endpoints[v.id] = MavlinkEndpoint(v.id, i + 1, self.autopilots[v.id], home, options.host, port,
                                                       stamping, loop_s=scenario.step_s,
                                                       signing_key=options.signing_key, gimbal=v.gimbal)
        except OSError:
            self.close()
            raise
        self._last_beat = 0.0
        self._reboots = sorted(options.reboots, key=lambda r: r[1])  # (vehicle, at s, GPS gone s), yet to happen

    def announce(self) -> list[str]:
        return [f"mavlink {vid} {ep.connection_string} system {ep.sysid}" for vid, ep in self.endpoints.items()]

    def fly(self, plans: Mapping[str, Plan]) -> None:
        pass  # the plans reach the vehicles only as MAVLink commands from the bridges

    def controls(self, world: World) -> dict[str, ControlFn]:
        out: dict[str, ControlFn] = {}
        models = world.flight_models()
        for vid, ap in self.autopilots.items():  # the autopilot's inner loop, held for one step
            if vid not in models:
                out[vid] = _held(ap.step(world.vehicles[vid].x, world.t_s, self.step_s, world.wind_ne))
        return out

    def setpoints(self, world: World) -> dict[str, Setpoints]:
        """A flight model has its own inner loop: the autopilot gives only its navigation
        (roll command, airspeed target, guided altitude)."""
        return {vid: Setpoints(self.autopilots[vid].roll_command(world.vehicles[vid].x, world.t_s, world.wind_ne,
                                                                 self.step_s),
                               self.autopilots[vid].target_speed_m_s, self.autopilots[vid].guided_alt_m)
                for vid in world.flight_models()}

    def _sense(self, world: World) -> None:
        """The autopilot reports a flight model's own attitude and height."""
        for vid in world.flight_models():
            veh, ap = world.vehicles[vid], self.autopilots[vid]
            ap.sense(veh.bank_rad, veh.pitch_rad, veh.yaw_rad, veh.alt_m, veh.airframe.climb_m_s)

    def start(self, world: World) -> None:
        self._sense(world)
        for vid, ep in self.endpoints.items():
            ep.next_due_s = {mid: 0.0 for mid in ep.next_due_s}
            ep.update(world.vehicles[vid].x, world.t_s, world.wind_ne)
        self._gimbals(world)

    def _reboot_due(self, t_s: float) -> None:
        while self._reboots and self._reboots[0][1] <= t_s + 1e-9:
            vid, _, gone_s = self._reboots.pop(0)
            if vid in self.endpoints:
                self.endpoints[vid].reboot(gone_s)

    def after_step(self, world: World, lockstep: bool) -> None:
        # wait only for bridges that answered the previous report: one that missed it is
        # not waited for again until it catches up (a dead agent costs one timeout).
        # Stamps are each autopilot's own boot time: compare with what it sent.
        slack_ms = round(2.5 * self.step_s * 1000)
        self._sense(world)
        self._reboot_due(world.t_s)
        waiting = []
        for vid, ep in self.endpoints.items():
            before = ep.last_attitude_ms
            sent = ep.update(world.vehicles[vid].x, world.t_s, world.wind_ne)
            answered = (ep.last_attitude_target_ms or -10**9) >= (before or 0) - slack_ms
            if sent and lockstep and before is not None and answered:
                waiting.append(ep)
        self._reboot_due(world.t_s)  # after this step's report: the next one is the new boot's
        self._gimbals(world)
        deadline = time.monotonic() + self.wait_s
        while waiting and time.monotonic() < deadline:
            for ep in waiting:
                ep.poll(0.002)
            waiting = [ep for ep in waiting if (ep.last_attitude_target_ms or 0) < (ep.last_attitude_ms or 0)]
        self.service()

    def _gimbals(self, world: World) -> None:
        """The camera looks where the mount is (the world's own pointing is the direct fleet's);
        a gimbal the autopilot does not drive (MNT1_TYPE 0) hangs straight down."""
        for vid, ep in self.endpoints.items():
            if ep.gimbal is not None:
                veh = world.vehicles[vid]
                veh.tilt_rad, veh.pan_rad = (ep.mount.tilt_rad, ep.mount.pan_rad) if ep.mount else (0.0, 0.0)

    def service(self) -> None:
        for ep in self.endpoints.values():
            ep.poll(0.0)
        if time.monotonic() - self._last_beat > 1.0:
            self._last_beat = time.monotonic()
            for ep in self.endpoints.values():
                ep.beat()

    def counters(self) -> dict[str, dict[str, int]]:
        return {vid: {**{k: n for k, n in vars(ep.counters).items() if ep.gimbal is not None or k != "mount_refused"},
                      **vars(ep.signing.counters), "bank_clips": ep.autopilot.bank_clips,
                      "bank_rate_clips": ep.autopilot.bank_rate_clips, "speed_refused": ep.autopilot.speed_refused,
                      **({"mount_nan_angles": ep.mount.nan_angles} if ep.mount is not None else {})}
                for vid, ep in self.endpoints.items()}

    def events(self) -> dict[str, Any]:
        return {vid: {"modes": ep.events.modes, "commands": ep.events.commands,
                      "heartbeats": dict(ep.events.heartbeats), "reboots": ep.events.reboots,
                      "links": ep.events.links} for vid, ep in self.endpoints.items()}

    def close(self) -> None:
        for ep in self.endpoints.values():
            ep.close()
