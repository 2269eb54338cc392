"""Target sources: the `cloverleaf target` process, publishing `target/<id>` fixes from
outside the simulator, each with its own time stamp and position uncertainty.

- mavlink: a tracker or ground vehicle over MAVLink (selected by system id, component
  checked), streaming GLOBAL_POSITION_INT (position and GPS velocity) or FOLLOW_TARGET
  (its covariance, when given, is the uncertainty). Stamps are that system's boot clock,
  mapped to UTC by its SYSTEM_TIME (or this host's clock), then to mission time; a reboot
  of that system drops the mapping until it is re-paired (`kernel.timebase`), and stamps
  that cannot be mapped are a warning once per interval.
- file: a track file (`kernel.track`: CSV or GeoJSON of time, lat, lon) replayed against
  the mission clock: the simulator's ticks (lockstep) or UTC (a real mission).
- detections: JSON detections on `detection/<id>` (schema in `protocol.detection`) from an
  image detector, relayed as fixes; malformed ones are counted and dropped.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from cloverleaf.kernel.clock import MissionClock
from cloverleaf.kernel.geodesy import geodetic_to_ned, ned_to_geodetic
from cloverleaf.kernel.target_filter import UNKNOWN_VELOCITY
from cloverleaf.kernel.timebase import TimeBase
from cloverleaf.kernel.track import load_track
from cloverleaf.protocol.codec import ProtocolError, encode
from cloverleaf.protocol.detection import decode_detection
from cloverleaf.protocol.inbox import Inbox
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.mavlink.connection import MavConnection
from cloverleaf.protocol.mavlink.units import cm_s_to_m_s
from cloverleaf.protocol.messages import Message, TargetMsg, TickMsg
from cloverleaf.protocol.transport import Transport

log = logging.getLogger(__name__)

KINDS = ("mavlink", "file", "detections")
MESSAGES = ("GLOBAL_POSITION_INT", "FOLLOW_TARGET")


@dataclass(frozen=True, kw_only=True)
class SourceConfig:
    kind: str
    target: str
    mission: str
    home_lat_deg: float
    home_lon_deg: float
    mission_start_unix_s: float | None = None
    connection: str | None = None  # mavlink
    sysid: int = 10  # the tracked system's
    component: int = 1
    own_sysid: int = 200  # what this source announces itself as: never 255 (a GCS's) nor the tracked system's
    signing_key: str | None = None
    message: str = "GLOBAL_POSITION_INT"
    time_source: str = "gps"
    tlog: str | None = None
    file: str | None = None  # file
    follow: str = "ticks"  # file: "ticks" (the simulator's lockstep clock) or "utc"
    sigma_m: float = 5.0  # the source's position uncertainty, when it does not say
    vel_sigma_m_s: float = 1.0


class TargetSource:
    def __init__(self, cfg: SourceConfig, transport: Transport) -> None:
        if cfg.kind not in KINDS:
            raise ValueError(f"target source must be one of {KINDS}, got {cfg.kind!r}")
        if cfg.kind != "file" and cfg.mission_start_unix_s is None:
            raise ValueError("this target source needs the mission's start time (--mission-start or start_utc)")
        self.cfg, self.transport, self.keys = cfg, transport, Keys(cfg.mission)
        self.clock = MissionClock(cfg.mission_start_unix_s or 0.0)
        self.sender = f"source-{cfg.target}"[:64]
        self.seq = 0
        self.published = 0
        self.dropped = 0
        self.stop_event = threading.Event()

    def publish(self, t_s: float, lat_deg: float, lon_deg: float, vel: tuple[float, float] | None,
                sigma_m: float, vel_sigma_m_s: float) -> None:
        n, e = geodetic_to_ned(lat_deg, lon_deg, self.cfg.home_lat_deg, self.cfg.home_lon_deg)
        self.seq += 1
        msg = TargetMsg(sender=self.sender, seq=self.seq, t_s=t_s, target=self.cfg.target, pos_ne_m=(n, e),
                        vel_ne_m_s=vel or (0.0, 0.0), sigma_m=sigma_m,
                        vel_sigma_m_s=vel_sigma_m_s if vel is not None else UNKNOWN_VELOCITY)
        self.transport.publish(self.keys.target(self.cfg.target), encode(msg))
        self.published += 1
        if self.published == 1:
            log.info("%s: first fix of %s at t=%.1f s (%.0f m N, %.0f m E of home)", self.sender, self.cfg.target,
                     t_s, n, e)

    def run(self, max_wall_s: float | None = None) -> None:
        deadline = None if max_wall_s is None else time.monotonic() + max_wall_s
        {"mavlink": self._run_mavlink, "file": self._run_file, "detections": self._run_detections}[self.cfg.kind](
            lambda: self.stop_event.is_set() or (deadline is not None and time.monotonic() > deadline))

    def stop(self) -> None:
        self.stop_event.set()

    # -- sources --------------------------------------------------------------------
    def _run_mavlink(self, done: Callable[[], bool]) -> None:
        cfg = self.cfg
        if cfg.message not in MESSAGES:
            raise ValueError(f"target message must be one of {MESSAGES}, got {cfg.message!r}")
        assert cfg.connection
        mav = MavConnection(cfg.connection, cfg.own_sysid, (cfg.sysid, cfg.component), cfg.tlog, cfg.signing_key)
        boot = TimeBase(cfg.time_source)
        try:
            hb = mav.wait_heartbeat(time.monotonic() + 30.0, other=lambda m: self._on_mavlink(m, boot))
            if hb is None:
                raise TimeoutError(f"no heartbeat from system {cfg.sysid} on {cfg.connection} within 30 s "
                                   f"{mav.signing_problem()}".strip())
            log.info("%s: tracking system %d on %s (%s)", self.sender, cfg.sysid, cfg.connection, cfg.message)
            last_beat = 0.0
            while not done():
                if time.monotonic() - last_beat > 1.0:
                    mav.beat()
                    last_beat = time.monotonic()
                msg = mav.recv(0.1)
                if msg is None or msg.get_type() == "BAD_DATA":
                    continue
                if not mav.ours(msg):
                    mav.foreign += 1
                    continue
                self._on_mavlink(msg, boot)
        finally:
            self.dropped += mav.foreign
            mav.close()

    def _on_mavlink(self, msg: Any, boot: TimeBase) -> None:
        kind = msg.get_type()
        if kind == "SYSTEM_TIME":  # (host time too: its boot stamp shows a reboot)
            boot.system_time(int(msg.time_unix_usec), int(msg.time_boot_ms))
            self._on_time(boot)
            return
        if kind != self.cfg.message:
            return
        stamp = msg.time_boot_ms if kind == "GLOBAL_POSITION_INT" else msg.timestamp
        t = boot.mission_s(int(stamp), self.clock, time.time() if self.cfg.time_source == "host" else None, kind)
        self._on_time(boot)
        if t is None:
            return  # no time base (yet, or since a reboot): counted, and said once per interval
        lat, lon = msg.lat / 1e7, msg.lon / 1e7
        if not (abs(lat) <= 90.0 and abs(lon) <= 180.0) or (msg.lat, msg.lon) == (0, 0):
            # (0, 0): ArduPilot sends GLOBAL_POSITION_INT before it has a position (GCS_Common.cpp
            # send_global_position_int ignores get_location's result); every peer would drop the rest
            self.dropped += 1
            if self.dropped == 1 or self.dropped % 100 == 0:
                log.warning("%s: %s from system %d at no position (%.7f, %.7f): dropped (%d so far)", self.sender,
                            kind, self.cfg.sysid, lat, lon, self.dropped)
            return
        if kind == "GLOBAL_POSITION_INT":
            gps_vel = (cm_s_to_m_s(msg.vx), cm_s_to_m_s(msg.vy))
            self.publish(t, lat, lon, gps_vel, self.cfg.sigma_m, self.cfg.vel_sigma_m_s)
        else:
            cov = [c for c in msg.position_cov[:2] if 0 < c < math.inf]  # (NaN: not said)
            sigma = max(cov) ** 0.5 if cov else self.cfg.sigma_m
            vel = (float(msg.vel[0]), float(msg.vel[1]))
            has_vel = bool(msg.est_capabilities & 0b10) and all(math.isfinite(v) for v in vel)
            self.publish(t, lat, lon, vel if has_vel else None, sigma, self.cfg.vel_sigma_m_s)

    def _on_time(self, boot: TimeBase) -> None:
        """Log what happened to the time base, and the fixes it could not stamp."""
        sysid = self.cfg.sysid
        for ev in boot.take_events():
            if ev.lost:
                log.warning("%s: system %d %s: time base dropped, no fixes until it is re-paired", self.sender, sysid,
                            ev.what)
            elif ev.again:
                log.warning("%s: time base re-paired by %s: fixes resume", self.sender, ev.what)
            else:
                log.info("%s: time base paired by %s", self.sender, ev.what)
        late = boot.overdue(time.monotonic())
        if late is not None:
            hint = "; use --time-source host" if boot.lost_what is None else ""
            log.warning("%s: %s message%s from system %d not stamped: %s%s", self.sender, late.kinds,
                        "" if late.count == 1 else "s", sysid, late.why, hint)

    def _run_file(self, done: Callable[[], bool]) -> None:
        cfg = self.cfg
        assert cfg.file
        clock = MissionClock(cfg.mission_start_unix_s) if cfg.mission_start_unix_s is not None else None
        track = load_track(cfg.file, cfg.home_lat_deg, cfg.home_lon_deg, clock)
        now = {"t": -1.0, "final": False}

        def on_tick(_key: str, msg: Message) -> bool:
            if isinstance(msg, TickMsg):
                now["t"], now["final"] = max(now["t"], msg.t_s), now["final"] or msg.final
            return True

        inbox = Inbox(self.keys, on_tick)
        if cfg.follow == "ticks":
            inbox.listen(self.transport, self.keys.tick())
        elif cfg.mission_start_unix_s is None:
            raise ValueError("replaying against UTC needs the mission's start time (--mission-start)")
        k = 0
        log.info("%s: replaying %d fixes of %s against %s", self.sender, len(track.t_s), cfg.file, cfg.follow)
        while not done() and not now["final"]:
            inbox.drain(0.02)
            t_now = now["t"] if cfg.follow == "ticks" else self.clock.mission_s(time.time())
            while k < len(track.t_s) and track.t_s[k] <= t_now + 1e-9:
                lat, lon = ned_to_geodetic(float(track.north_m[k]), float(track.east_m[k]), cfg.home_lat_deg,
                                           cfg.home_lon_deg)
                vel = track.velocity(float(track.t_s[k]))
                self.publish(float(track.t_s[k]), lat, lon, vel, cfg.sigma_m, cfg.vel_sigma_m_s)
                k += 1

    def _run_detections(self, done: Callable[[], bool]) -> None:
        pending: list[bytes] = []
        lock = threading.Lock()

        def on_raw(_key: str, payload: bytes) -> None:
            with lock:
                if len(pending) < 1000:
                    pending.append(bytes(payload))
                else:
                    self.dropped += 1

        self.transport.subscribe(self.keys.detection(self.cfg.target), on_raw)
        log.info("%s: relaying detections from %s", self.sender, self.keys.detection(self.cfg.target))
        while not done():
            time.sleep(0.02)
            with lock:
                batch, pending[:] = list(pending), []
            for raw in batch:
                try:
                    d = decode_detection(raw)
                except ProtocolError as exc:
                    self.dropped += 1
                    log.warning("%s: dropped a detection: %s", self.sender, exc)
                    continue
                self.publish(self.clock.mission_s(d.t_unix), d.lat_deg, d.lon_deg, d.vel_ne_m_s, d.sigma_m,
                             d.vel_sigma_m_s)
