"""A simulated vehicle's MAVLink endpoint: its UDP socket, streams and message dispatch.

Each vehicle binds its own UDP port and talks like an ArduPlane: whoever sends it a
datagram (a ground station, the agent's bridge, MAVSDK) gets its telemetry streams.
Incoming bytes are parsed robustly: garbage and valid-but-unexpected messages are
counted and change nothing. Everything runs on the simulator's thread (the socket is
polled), so commands never race the loop. What it streams and how it stamps it is
`sim.ardupilot.telemetry` (its rates `sim.ardupilot.streams`); what each command does is
`sim.ardupilot.commands`; parameters and time sync `sim.ardupilot.services`; the mission
protocol `sim.ardupilot.mission_protocol`. For the record (`sim.ardupilot.records`) it
keeps every mode change (when, to what, at whose request), the commands it was sent, who
announced itself with a heartbeat, its reboots (`reboot`) and clients going silent and
coming back.
"""

from __future__ import annotations

import logging
import math
import select
import socket
import struct
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from cloverleaf.kernel.gimbal import Gimbal
from cloverleaf.sim.ardupilot.autopilot import Autopilot
from cloverleaf.sim.ardupilot.commands import CommandHandling
from cloverleaf.sim.ardupilot.mission_protocol import MissionHandling, Upload
from cloverleaf.sim.ardupilot.mount import MountDevice
from cloverleaf.sim.ardupilot.mount_commands import GIMBAL_INTERVALS_S, MountHandling
from cloverleaf.sim.ardupilot.records import EndpointCounters, EndpointLog, Home
from cloverleaf.sim.ardupilot.services import ServiceHandling
from cloverleaf.sim.ardupilot.signing import VehicleKey, VehicleSigning
from cloverleaf.sim.ardupilot.streams import StreamHandling
from cloverleaf.sim.ardupilot.telemetry import DEFAULT_INTERVALS_S, Stamping, TelemetryBuilding, heartbeat_key
from cloverleaf.sim.ardupilot.waypoints import Item

log = logging.getLogger(__name__)

__all__ = ["PEER_TIMEOUT_S", "EndpointCounters", "EndpointLog", "Home", "MavlinkEndpoint"]
M = mavlink2
PEER_TIMEOUT_S = 10.0  # stop streaming to a peer we have not heard from for this long (wall)


@dataclass
class MavlinkEndpoint(CommandHandling, MissionHandling, MountHandling, ServiceHandling, StreamHandling,
                      TelemetryBuilding):
    vehicle_id: str
    sysid: int
    autopilot: Autopilot
    home: Home
    host: str = "127.0.0.1"
    port: int = 0
    stamping: Stamping = field(default_factory=Stamping)
    loop_s: float = 0.02  # the simulator's step: no stream goes faster
    counters: EndpointCounters = field(default_factory=EndpointCounters)
    events: EndpointLog = field(default_factory=EndpointLog)
    signing_key: VehicleKey | None = None  # MAVLink 2 signing enforced, as ArduPilot does (sim.ardupilot.signing)
    gimbal: Gimbal | None = None  # the camera's gimbal: a mount (MNT1_*, sim.ardupilot.mount); None: no mount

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
        self.signing = VehicleSigning(self.vehicle_id, self.mav, self.signing_key)
        self.rng = np.random.default_rng(self.sysid)
        self.peers: dict[tuple[str, int], float] = {}
        # what it can stream and the default rates: a mount adds its messages
        self.defaults_s = {**DEFAULT_INTERVALS_S, **(GIMBAL_INTERVALS_S if self.gimbal is not None else {})}
        self.intervals_s = dict(self.defaults_s)
        self.next_due_s: dict[int, float] = {mid: 0.0 for mid in self.intervals_s}
        self.asked: set[int] = set()  # streams whose rate a client set (kept on an even schedule)
        self.upload: Upload | None = None
        self.fence_items: list[Item] = []
        self.rally_items: list[Item] = []
        self._text_id = 0
        _ = self.params  # the parameter table, and the limits it sets on the autopilot, from the start
        self.mount: MountDevice | None = None
        self._boot_mount()
        self.last_attitude_target_ms: int | None = None
        self.last_attitude_ms: int | None = None  # the stamp of the newest ATTITUDE sent
        self._last_beat_wall = self._last_update_wall = 0.0
        self.boot_zero_s = -self.stamping.boot_s  # the boot clock reads boot_s at mission start
        self.gps_back_s = -math.inf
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

    def _statustext(self, text: str, to: tuple[str, int] | None, severity: int = M.MAV_SEVERITY_WARNING) -> None:
        """A STATUSTEXT (None: to every link); one longer than the 50-byte field goes in
        chunks with an id and chunk_seq, as ArduPilot sends it (GCS::send_textv)."""
        raw = text.encode()
        if len(raw) <= 50:
            self._send(self.mav.statustext_encode(severity, raw), to)
            return
        self._text_id = self._text_id % 65535 + 1
        for seq, i in enumerate(range(0, len(raw), 50)):
            self._send(self.mav.statustext_encode(severity, raw[i:i + 50], self._text_id, seq), to)

    def _ack(self, command: int, result: int, src: Any, addr: tuple[str, int],
             why: str | None = None) -> None:
        if why:
            self._statustext(why, addr)
            self.counters.denied += 1
        ack = self.mav.command_ack_encode(command, result, 0, 0, src.get_srcSystem(), src.get_srcComponent())
        self._send(ack, addr)

    def _emit(self, mid: int, to: tuple[str, int] | None = None) -> bool:
        msg, stamp = self.build(mid)
        if msg is None or not (self.peers or to):
            return False
        self._send(msg, to)
        if mid == M.MAVLINK_MSG_ID_ATTITUDE:
            self.last_attitude_ms = stamp
        if mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            self._last_beat_wall = time.monotonic()
        return True

    def beat(self) -> None:
        """A heartbeat each wall second while the mission clock stands (no step for a
        second: streams in mission time are silent); while it runs, the 1 Hz stream alone."""
        now = time.monotonic()
        self.mission_tick()  # an upload goes on while the mission clock stands
        if self.peers and now - self._last_update_wall >= 1.0 and now - self._last_beat_wall >= 1.0:
            self._emit(M.MAVLINK_MSG_ID_HEARTBEAT)

    def reboot(self, gps_gone_s: float = 8.0) -> None:
        """Reboot the autopilot now, as an in-flight watchdog reset does: the boot clock
        restarts from 0, SYSTEM_TIME has no GPS time (time_unix_usec 0) for `gps_gone_s`
        mission seconds, stream rates fall back to their defaults (a reboot forgets
        SET_MESSAGE_INTERVAL / REQUEST_DATA_STREAM), parameters, mission and home are kept.
        The autopilot comes back armed in INITIAL_MODE (see `Autopilot.reboot`)."""
        t = self._t_s
        self.boot_zero_s, self.gps_back_s = t, t + max(0.0, float(gps_gone_s))
        self.intervals_s = dict(self.defaults_s)
        self.next_due_s = {mid: t for mid in self.intervals_s}
        self.asked.clear()
        self.upload = None
        # SYSID_THISMAV takes effect at boot, into mavlink_system.sysid, a uint8_t: an INT16 of 300 is 44
        self.sysid = self.mav.srcSystem = int(self.params["SYSID_THISMAV"]) % 256
        self.last_attitude_target_ms = self.last_attitude_ms = None  # stamps of the old boot
        self._boot_mount()  # AP_Mount::init again: MNT1_TYPE as set now, the default mode, no ROI
        mode = self.mode_name
        self.autopilot.reboot(int(self.params["INITIAL_MODE"]), self._x, float(self.params["AIRSPEED_CRUISE"]))
        self.events.reboots.append((round(t, 3), float(gps_gone_s)))
        self.events.modes.append((round(t, 3), self.mode_name, "reboot"))
        log.warning("%s: autopilot rebooted at t=%.1f s (was %s, now %s; GPS time gone for %.1f s)",
                    self.vehicle_id, t, mode, self.mode_name, gps_gone_s)

    def _boot_mount(self) -> None:
        """The mount as AP_Mount::init makes it at boot: a backend only if MNT1_TYPE is not 0
        (a reboot-required parameter: a change takes effect here)."""
        has = self.gimbal is not None and self.params["MNT1_TYPE"] != 0
        self.mount = MountDevice(self.gimbal, self.params) if has and self.gimbal is not None else None

    def mode_changed(self, by: Any) -> None:
        """Record a mode change and announce it at once, as ArduPilot does."""
        self.events.modes.append((round(self._t_s, 3), self.mode_name, f"{by.get_srcSystem()}/{by.get_srcComponent()}"))
        self._emit(M.MAVLINK_MSG_ID_HEARTBEAT)

    def update(self, x: np.ndarray, t_s: float, wind_ne: np.ndarray) -> bool:
        """Record the truth and send every stream that is due; True if ATTITUDE went out."""
        self._x, self._t_s, self._wind = np.asarray(x, dtype=float), t_s, np.asarray(wind_ne, dtype=float)
        if self.mount is not None:  # the gimbal moves with the step, before it reports
            ap = self.autopilot
            self.mount.step(self._x[:2], float(ap.alt_m), float(self._x[3] if ap.yaw_rad is None else ap.yaw_rad), t_s)
        now = self._last_update_wall = time.monotonic()
        for addr in [a for a, seen in self.peers.items() if now - seen > PEER_TIMEOUT_S]:
            del self.peers[addr]
            self._link_event("lost", addr)
        self._tell()
        self.mission_tick()
        sent_attitude = False
        for mid, interval in self.intervals_s.items():
            due = self.next_due_s.get(mid, 0.0)
            if interval <= 0 or t_s + 1e-9 < due:
                continue
            if mid in self.asked:  # the asked rate on average, not rounded up to whole steps
                self.next_due_s[mid] = due + interval if due + interval > t_s + 1e-9 else t_s + interval
            else:
                self.next_due_s[mid] = t_s + interval - 1e-9
            sent = self._emit(mid)
            sent_attitude |= sent and mid == M.MAVLINK_MSG_ID_ATTITUDE
        return sent_attitude

    def _tell(self) -> None:
        """Say what the autopilot did on its own: mission progress, a mode it chose."""
        for what, value in self.autopilot.notes:
            if what == "current":
                self._emit(M.MAVLINK_MSG_ID_MISSION_CURRENT)
            elif what == "reached":
                self._send(self.mav.mission_item_reached_encode(int(value)))
            elif what == "text":
                self._statustext(str(value), None, M.MAV_SEVERITY_INFO)
            elif what == "mode":
                self.events.modes.append((round(self._t_s, 3), self.mode_name, "autopilot"))
                self._emit(M.MAVLINK_MSG_ID_HEARTBEAT)
        self.autopilot.notes.clear()

    def _link_event(self, what: str, addr: tuple[str, int]) -> None:
        """A peer appearing, going silent for PEER_TIMEOUT_S or coming back: into the record."""
        peer = f"{addr[0]}:{addr[1]}"
        self.events.links.append((round(self._t_s, 3), what, peer))
        level = logging.INFO if what == "new" else logging.WARNING
        log.log(level, "%s: link %s %s at t=%.1f s", self.vehicle_id, what, peer, self._t_s)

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
            if addr not in self.peers:
                self._link_event("back" if any(p == f"{addr[0]}:{addr[1]}" for _, _, p in self.events.links)
                                 else "new", addr)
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
        # the simulated autopilot is armed throughout unless it models disarming
        if self.signing.intercept(msg, getattr(self.autopilot, "armed", True), lambda t: self._statustext(t, addr)):
            return
        if kind == "HEARTBEAT":
            self.events.heartbeats[heartbeat_key(msg)] += 1
            return
        if not self._for_us(msg):
            self.counters.unexpected += 1
            return
        try:
            if kind == "REQUEST_DATA_STREAM":
                self.request_data_stream(msg)
            elif not (self._dispatch(kind, msg, addr) or self.mission_message(kind, msg, addr)
                      or self.service(kind, msg, addr) or self.mount_message(kind, msg)):
                self.counters.unexpected += 1
        except (ValueError, TypeError, OverflowError, struct.error) as exc:  # absurd field values
            self.counters.unexpected += 1
            log.debug("%s: ignored %s: %s", self.vehicle_id, kind, exc)
