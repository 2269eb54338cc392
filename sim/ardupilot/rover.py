"""A simulated ground vehicle carrying the target: a MAVLink rover streaming its GPS fix.

It binds its own UDP port and, to whoever has sent it a datagram, streams what a rover's
autopilot or a tracker would: HEARTBEAT (MAV_TYPE_GROUND_ROVER) and SYSTEM_TIME at 1 Hz
and GLOBAL_POSITION_INT at `rate_hz`, position with `noise_m` of Gaussian error and
velocity with `vel_noise_m_s`, each message stamped when it goes out by its own boot
clock. It answers nothing: a target source only listens (`cloverleaf target --mavlink`).
`reboot` restarts it as an autopilot restarts: the boot clock from 0, and no GPS time in
SYSTEM_TIME (time_unix_usec 0) until its receiver has time again.
With a signing key it signs what it sends and counts only signed heartbeats, as an
ArduPilot rover would (`sim.ardupilot.signing`).
"""

from __future__ import annotations

import logging
import math
import socket
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from cloverleaf.protocol.mavlink.units import m_s_to_cm_s, m_to_mm, ned_to_global_e7
from cloverleaf.sim.ardupilot.signing import VehicleKey, VehicleSigning
from cloverleaf.sim.ardupilot.telemetry import heartbeat_key

log = logging.getLogger(__name__)

M = mavlink2


@dataclass(frozen=True, kw_only=True)
class RoverOptions:
    sysid: int = 10
    host: str = "127.0.0.1"
    port: int = 0
    rate_hz: float = 1.0
    noise_m: float = 5.0
    vel_noise_m_s: float = 0.3
    boot_s: float = 300.0  # its uptime at mission start
    start_unix_s: float = 0.0  # GPS time at mission start
    seed: int = 7
    signing_key: VehicleKey | None = None


class MavlinkRover:
    def __init__(self, options: RoverOptions, home: tuple[float, float, float]) -> None:
        self.o, self.home = options, home
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((options.host, options.port))
        except OSError as exc:
            self.sock.close()
            raise OSError(f"rover: cannot bind MAVLink UDP {options.host}:{options.port}: {exc.strerror}") from None
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.mav = M.MAVLink(None, srcSystem=options.sysid, srcComponent=1)
        self.mav.robust_parsing = True
        self.signing = VehicleSigning("rover", self.mav, options.signing_key)
        self.rng = np.random.default_rng(options.seed)
        self.peers: set[tuple[str, int]] = set()
        self.heartbeats: Counter[str] = Counter()
        self.next_fix_s = 0.0
        self.next_beat_s = 0.0
        self.fixes_sent = 0
        self.boot_zero_s = -options.boot_s  # mission time at which the boot clock read 0
        self.gps_back_s = -math.inf  # SYSTEM_TIME has GPS time from this mission time on
        self.reboots: list[float] = []

    @property
    def connection_string(self) -> str:
        return f"udpout:{self.o.host}:{self.port}"

    def _send(self, msg: object) -> None:
        buf = msg.pack(self.mav)  # type: ignore[attr-defined]
        self.mav.seq = (self.mav.seq + 1) % 256
        for addr in list(self.peers):
            try:
                self.sock.sendto(buf, addr)
            except OSError as exc:
                log.debug("rover: send to %s failed: %s", addr, exc)

    def reboot(self, t_s: float, gps_gone_s: float = 8.0) -> None:
        """Restart at mission time t_s: the boot clock from 0, no GPS time for gps_gone_s."""
        self.boot_zero_s, self.gps_back_s = t_s, t_s + max(0.0, gps_gone_s)
        self.reboots.append(t_s)
        log.warning("rover system %d: rebooted at t=%.1f s (no GPS time for %.1f s)", self.o.sysid, t_s, gps_gone_s)

    def beat(self) -> None:
        self._send(self.mav.heartbeat_encode(M.MAV_TYPE_GROUND_ROVER, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                             M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, M.MAV_STATE_ACTIVE))

    def poll(self) -> None:
        while True:
            try:
                data, addr = self.sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError, OSError):
                return
            self.peers.add(addr)
            try:
                for msg in self.mav.parse_buffer(data) or []:
                    if msg.get_type() == "HEARTBEAT" and self.signing.admit(msg):
                        self.heartbeats[heartbeat_key(msg)] += 1
            except Exception:  # garbage: ignored, the rover only streams
                continue

    def update(self, t_s: float, pos_ne_m: np.ndarray, vel_ne_m_s: np.ndarray) -> None:
        """The truth at mission time t_s: send what is due."""
        self.poll()
        if not self.peers:
            return
        self.signing.keep_up()
        jitter = float(self.rng.uniform(0.0, 0.01))
        boot_ms = round((t_s + jitter - self.boot_zero_s) * 1000) & 0xFFFFFFFF
        if t_s + 1e-9 >= self.next_beat_s:
            self.next_beat_s = t_s + 1.0
            self.beat()
            has_gps = self.o.start_unix_s > 0 and t_s >= self.gps_back_s
            unix_us = round((self.o.start_unix_s + t_s + jitter) * 1e6) if has_gps else 0
            self._send(self.mav.system_time_encode(unix_us, boot_ms))
        if self.o.rate_hz > 0 and t_s + 1e-9 >= self.next_fix_s:
            self.next_fix_s = t_s + 1.0 / self.o.rate_hz
            n, e = np.asarray(pos_ne_m, float) + self.rng.normal(0.0, self.o.noise_m, 2)
            vn, ve = np.asarray(vel_ne_m_s, float) + self.rng.normal(0.0, self.o.vel_noise_m_s, 2)
            lat, lon = ned_to_global_e7(float(n), float(e), self.home[0], self.home[1])
            self._send(self.mav.global_position_int_encode(boot_ms, lat, lon, m_to_mm(self.home[2]), 0,
                                                           m_s_to_cm_s(float(vn)), m_s_to_cm_s(float(ve)), 0, 0))
            self.fixes_sent += 1

    def close(self) -> None:
        self.sock.close()


def wall_beat(rover: MavlinkRover, last: float) -> float:
    """Keep the rover's heartbeat going while the mission clock stands; returns the time."""
    now = time.monotonic()
    if now - last >= 1.0 and rover.peers:
        rover.beat()
        return now
    return last
