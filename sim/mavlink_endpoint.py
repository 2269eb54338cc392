"""A simulated vehicle's MAVLink endpoint: the simulator's only pymavlink module.

Each vehicle binds its own UDP port and talks like an ArduPlane: whoever sends it a
datagram (a ground station, the agent's bridge) gets its telemetry streams. Time in
every message (`time_boot_ms`) is mission time. Incoming bytes are parsed robustly:
garbage and valid-but-unexpected messages are counted and change nothing. Everything
runs on the simulator's thread (the socket is polled), so commands never race the loop.
What each command does is `sim.mavlink_commands`; this module owns the socket and the
telemetry streams. Together they are the simulator's only pymavlink modules.
"""

from __future__ import annotations

import logging
import math
import select
import socket
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from kernel.models import GRAVITY_M_S2, PSI, V
from kernel.units import heading_rad_to_cdeg, m_s_to_cm_s, m_to_mm, ned_to_global_e7, wind_to_mavlink, wrap_pi
from sim.autopilot import MODES, Autopilot
from sim.mavlink_commands import DEFAULT_INTERVALS_S, CommandHandling

log = logging.getLogger(__name__)

M = mavlink2
PEER_TIMEOUT_S = 10.0  # stop streaming to a peer we have not heard from for this long (wall)


@dataclass
class EndpointCounters:
    datagrams: int = 0
    bad_data: int = 0
    unexpected: int = 0
    commands: int = 0
    denied: int = 0
    attitude_targets: int = 0


@dataclass
class Home:
    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass
class MavlinkEndpoint(CommandHandling):
    vehicle_id: str
    sysid: int
    autopilot: Autopilot
    home: Home
    host: str = "127.0.0.1"
    port: int = 0
    counters: EndpointCounters = field(default_factory=EndpointCounters)

    def __post_init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((self.host, self.port))
        except OSError as exc:
            self.sock.close()
            raise OSError(
                f"{self.vehicle_id}: cannot bind MAVLink UDP {self.host}:{self.port}: {exc.strerror}") from None
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.mav = M.MAVLink(None, srcSystem=self.sysid, srcComponent=1)
        self.mav.robust_parsing = True
        self.peers: dict[tuple[str, int], float] = {}
        self.intervals_s = dict(DEFAULT_INTERVALS_S)
        self.next_due_s: dict[int, float] = {mid: 0.0 for mid in self.intervals_s}
        self.last_attitude_target_ms: int | None = None
        self._x = np.zeros(4)
        self._t_s = 0.0
        self._wind = np.zeros(2)

    @property
    def connection_string(self) -> str:
        return f"udpout:{self.host}:{self.port}"

    def close(self) -> None:
        self.sock.close()

    # -- sending --------------------------------------------------------------------
    def _send(self, msg: Any, to: tuple[str, int] | None = None) -> None:
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        targets = [to] if to else list(self.peers)
        for addr in targets:
            try:
                self.sock.sendto(buf, addr)
            except OSError as exc:  # a peer that went away must not stop the vehicle
                log.debug("%s: send to %s failed: %s", self.vehicle_id, addr, exc)

    def _statustext(self, text: str, to: tuple[str, int]) -> None:
        self._send(self.mav.statustext_encode(M.MAV_SEVERITY_WARNING, text[:50].encode()), to)

    def _ack(self, command: int, result: int, src: Any, addr: tuple[str, int],
             why: str | None = None) -> None:
        if why:
            self._statustext(why, addr)
            self.counters.denied += 1
        ack = self.mav.command_ack_encode(command, result, 0, 0, src.get_srcSystem(), src.get_srcComponent())
        self._send(ack, addr)

    def _build(self, mid: int) -> Any | None:
        x, t, ap = self._x, self._t_s, self.autopilot
        t_ms = round(t * 1000) & 0xFFFFFFFF
        vn = x[V] * math.cos(x[PSI]) + self._wind[0]
        ve = x[V] * math.sin(x[PSI]) + self._wind[1]
        if mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            base = (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_SAFETY_ARMED
                    | M.MAV_MODE_FLAG_STABILIZE_ENABLED)
            if ap.mode in (MODES["GUIDED"], MODES["LOITER"]):
                base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
            return self.mav.heartbeat_encode(M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, ap.mode,
                                             M.MAV_STATE_ACTIVE)
        if mid == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            lat, lon = ned_to_global_e7(x[0], x[1], self.home.lat_deg, self.home.lon_deg)
            return self.mav.global_position_int_encode(t_ms, lat, lon, m_to_mm(self.home.alt_m + ap.alt_m),
                                                       m_to_mm(ap.alt_m), m_s_to_cm_s(vn), m_s_to_cm_s(ve), 0,
                                                       heading_rad_to_cdeg(x[PSI]))
        if mid == M.MAVLINK_MSG_ID_ATTITUDE:
            yaw_rate = GRAVITY_M_S2 * math.tan(ap.bank_rad) / x[V]
            return self.mav.attitude_encode(t_ms, ap.bank_rad, 0.0, wrap_pi(x[PSI]), 0.0, 0.0, yaw_rate)
        if mid == M.MAVLINK_MSG_ID_VFR_HUD:
            heading_deg = round(math.degrees(x[PSI])) % 360
            return self.mav.vfr_hud_encode(float(x[V]), math.hypot(vn, ve), heading_deg, 50,
                                           self.home.alt_m + ap.alt_m, 0.0)
        if mid == M.MAVLINK_MSG_ID_SYS_STATUS:
            sensors = 0x20 | 0x8 | 0x1  # gps, diff pressure, gyro
            return self.mav.sys_status_encode(sensors, sensors, sensors, 200, 12600, 1500, 80, 0, 0, 0, 0, 0, 0)
        if mid == M.MAVLINK_MSG_ID_WIND:
            direction, speed = wind_to_mavlink((float(self._wind[0]), float(self._wind[1])))
            return self.mav.wind_encode(direction, speed, 0.0)
        return None

    def beat(self) -> None:
        """A heartbeat now, whatever the schedule (used while the mission clock stands)."""
        if self.peers:
            self._send(self._build(M.MAVLINK_MSG_ID_HEARTBEAT))

    def update(self, x: np.ndarray, t_s: float, wind_ne: np.ndarray) -> bool:
        """Record the truth and send every stream that is due; True if ATTITUDE went out."""
        self._x, self._t_s, self._wind = np.asarray(x, dtype=float), t_s, np.asarray(wind_ne, dtype=float)
        now = time.monotonic()
        for addr in [a for a, seen in self.peers.items() if now - seen > PEER_TIMEOUT_S]:
            del self.peers[addr]
        sent_attitude = False
        for mid, interval in self.intervals_s.items():
            if interval <= 0 or t_s + 1e-9 < self.next_due_s.get(mid, 0.0):
                continue
            self.next_due_s[mid] = t_s + interval - 1e-9 if interval > 0 else math.inf
            msg = self._build(mid)
            if msg is not None and self.peers:
                self._send(msg)
                sent_attitude |= mid == M.MAVLINK_MSG_ID_ATTITUDE
        return sent_attitude

    # -- receiving ------------------------------------------------------------------
    def poll(self, timeout_s: float = 0.0) -> int:
        """Handle every datagram waiting (waiting up to timeout_s for the first)."""
        handled = 0
        if timeout_s > 0:
            select.select([self.sock], [], [], timeout_s)
        while True:
            try:
                data, addr = self.sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                return handled
            except OSError:
                return handled
            handled += 1
            self.counters.datagrams += 1
            self.peers[addr] = time.monotonic()
            try:
                msgs = self.mav.parse_buffer(data) or []
            except Exception:  # pymavlink raises on some malformed input even when robust
                self.counters.bad_data += 1
                continue
            for msg in msgs:
                self._handle(msg, addr)

    def _for_us(self, msg: Any) -> bool:
        target = getattr(msg, "target_system", 0)
        return target in (0, self.sysid)

    def _handle(self, msg: Any, addr: tuple[str, int]) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.counters.bad_data += 1
            return
        if not self._for_us(msg):
            self.counters.unexpected += 1
            return
        try:
            if kind == "COMMAND_LONG":
                self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                                            msg.param7], None, msg, addr)
            elif kind == "COMMAND_INT":
                self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z],
                              msg.frame, msg, addr)
            elif kind == "SET_MODE":
                why = self.autopilot.set_mode(int(msg.custom_mode), self._x)
                self._ack(M.MAV_CMD_DO_SET_MODE, M.MAV_RESULT_DENIED if why else M.MAV_RESULT_ACCEPTED, msg, addr, why)
            elif kind == "SET_ATTITUDE_TARGET":
                self._attitude_target(msg)
            elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
                self._guided_item(msg, addr, integer=kind == "MISSION_ITEM_INT")
            elif kind == "HEARTBEAT":
                pass
            else:
                self.counters.unexpected += 1
        except (ValueError, TypeError, OverflowError) as exc:  # absurd field values
            self.counters.unexpected += 1
            log.debug("%s: ignored %s: %s", self.vehicle_id, kind, exc)
