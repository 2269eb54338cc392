"""The agent's MAVLink bridge: the agent's only pymavlink module.

Connects to an autopilot (any pymavlink connection string: udpin:, udpout:, tcp:,
/dev/ttyUSB0,57600 …), waits for its heartbeat, asks for the streams it needs, turns
telemetry into the planner's NED state, and flies plans the way ArduPlane accepts in
GUIDED: hold altitude with DO_REPOSITION, stream the plan's bank with SET_ATTITUDE_TARGET
(roll only, type_mask 0xC6) — one command for every ATTITUDE report, i.e. at the
telemetry rate (10 Hz) — and its airspeed with DO_CHANGE_SPEED. A silent link (no
heartbeat for 3 s) and every rejected command are reported in `health` and the log.
It implements `agents.link.VehicleLink`: `loiter` and `release` stop the roll stream,
so GUIDED circles the guided point (over the target) on its own.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink import mavutil

from agents.link import LinkContext, LinkHealth
from kernel.models import BANK, V
from kernel.plan import Plan, VehicleState
from kernel.units import cm_s_to_m_s, global_e7_to_ned, ned_to_global_e7, roll_to_quaternion, wind_from_mavlink

log = logging.getLogger(__name__)

M = mavutil.mavlink
GUIDED = 15
ROLL_ONLY_MASK = 0xC6
LINK_TIMEOUT_S = 3.0
HOLD_MOVE_M = 100.0  # re-send the guided point only when the hold point moved this far


@dataclass(frozen=True, kw_only=True)
class BridgeConfig:
    connection: str
    vehicle_id: str
    home_lat_deg: float
    home_lon_deg: float
    alt_m: float  # altitude above home to hold
    telemetry_hz: float = 10.0
    roll_lead_s: float = 0.5  # command the plan's bank this far ahead: the roll loop lags
    speed_lead_s: float = 1.0
    heartbeat_timeout_s: float = 30.0
    speed_min_m_s: float = 11.176  # the plan's cubic may overshoot its node bounds a little
    speed_max_m_s: float = 26.822


class MavlinkBridge:
    def __init__(self, cfg: BridgeConfig) -> None:
        self.cfg = cfg
        self.conn = mavutil.mavlink_connection(cfg.connection, source_system=255, source_component=191,
                                               dialect="ardupilotmega", autoreconnect=True)
        self.target_system = 1
        self._lock = threading.Lock()
        self._plan: Plan | None = None
        self._gpi = None
        self._att = None
        self._hud = None
        self._wind = (0.0, 0.0)
        self._state: VehicleState | None = None
        self._held_at: tuple[float, float] | None = None
        self._last_heartbeat = 0.0
        self._last_speed_cmd: tuple[float, float] | None = None  # (t_s, m/s)
        self.mode: int | None = None
        self.link_lost = False
        self.rejected: list[str] = []
        self.commands_sent = 0
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None

    # -- set-up ---------------------------------------------------------------------
    def _send(self, fn: str, *args: object) -> None:
        with self._lock:
            getattr(self.conn.mav, fn)(*args)

    def start(self) -> None:
        """Wait for the vehicle, request streams, enter GUIDED and hold altitude."""
        deadline = time.monotonic() + self.cfg.heartbeat_timeout_s
        hb = None
        while hb is None:
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"no heartbeat from {self.cfg.connection} within {self.cfg.heartbeat_timeout_s:.0f} s")
            self._send("heartbeat_send", M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            hb = self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        self.target_system = hb.get_srcSystem()
        self.mode = hb.custom_mode
        self._last_heartbeat = time.monotonic()
        log.info("%s: autopilot system %d on %s (mode %d)", self.cfg.vehicle_id, self.target_system,
                 self.cfg.connection, hb.custom_mode)
        interval_us = 1e6 / self.cfg.telemetry_hz
        for mid in (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_VFR_HUD):
            self._command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, mid, interval_us)
        self._command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_WIND, 1e6)
        self._command_long(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
        self._reader = threading.Thread(target=self._read_loop, daemon=True, name=f"mavlink-{self.cfg.vehicle_id}")
        self._reader.start()

    def _command_long(self, cmd: int, p1: float = 0, p2: float = 0, p3: float = 0) -> None:
        self.commands_sent += 1
        self._send("command_long_send", self.target_system, 1, cmd, 0, p1, p2, p3, 0, 0, 0, 0)

    def hold_position(self, north_m: float, east_m: float) -> None:
        """DO_REPOSITION to a point at the configured altitude (what GUIDED loiters at
        whenever the roll stream stops)."""
        lat, lon = ned_to_global_e7(north_m, east_m, self.cfg.home_lat_deg, self.cfg.home_lon_deg)
        self.commands_sent += 1
        self._send("command_int_send", self.target_system, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                   M.MAV_CMD_DO_REPOSITION, 0, 0, -1, M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, 0, lat, lon,
                   self.cfg.alt_m)

    # -- telemetry ------------------------------------------------------------------
    def _read_loop(self) -> None:
        last_beat = 0.0
        while not self._stop.is_set():
            if time.monotonic() - last_beat >= 1.0:  # a companion computer announces itself at 1 Hz
                last_beat = time.monotonic()
                self._send("heartbeat_send", M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.1)
            except Exception as exc:  # a broken serial line or socket: keep trying
                log.debug("%s: mavlink read failed: %s", self.cfg.vehicle_id, exc)
                time.sleep(0.1)
                msg = None
            now = time.monotonic()
            if msg is None:
                if self._last_heartbeat and now - self._last_heartbeat > LINK_TIMEOUT_S and not self.link_lost:
                    self.link_lost = True
                    log.warning("%s: MAVLink link lost (no heartbeat for %.0f s)", self.cfg.vehicle_id, LINK_TIMEOUT_S)
                continue
            if msg.get_srcSystem() != self.target_system:
                continue
            self._on_message(msg, now)

    def _on_message(self, msg: Any, now: float) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self._last_heartbeat = now
            if self.link_lost:
                log.warning("%s: MAVLink link back", self.cfg.vehicle_id)
            self.link_lost = False
            self.mode = msg.custom_mode
        elif kind == "GLOBAL_POSITION_INT":
            self._gpi = msg
            self._compose()
        elif kind == "ATTITUDE":
            self._att = msg
            self._compose()
            self._command_for(msg.time_boot_ms / 1000.0, msg.time_boot_ms)
        elif kind == "VFR_HUD":
            self._hud = msg
        elif kind == "WIND":
            self._wind = wind_from_mavlink(msg.direction, msg.speed)
        elif kind == "COMMAND_ACK" and msg.result != M.MAV_RESULT_ACCEPTED:
            why = f"command {msg.command} rejected (result {msg.result})"
            self.rejected.append(why)
            log.warning("%s: %s", self.cfg.vehicle_id, why)
        elif kind == "STATUSTEXT":
            log.warning("%s autopilot: %s", self.cfg.vehicle_id, msg.text)

    def _compose(self) -> None:
        gpi, att = self._gpi, self._att
        if gpi is None or att is None or gpi.time_boot_ms != att.time_boot_ms:
            return
        north, east = global_e7_to_ned(gpi.lat, gpi.lon, self.cfg.home_lat_deg, self.cfg.home_lon_deg)
        wn, we = self._wind
        if self._hud is not None:
            airspeed = float(self._hud.airspeed)
        else:
            airspeed = math.hypot(cm_s_to_m_s(gpi.vx) - wn, cm_s_to_m_s(gpi.vy) - we)
        self._state = VehicleState(gpi.time_boot_ms / 1000.0, np.array([north, east, airspeed, att.yaw]),
                                   float(att.roll), (wn, we))

    # -- the vehicle link (agents.link.VehicleLink) ---------------------------------
    def state(self) -> VehicleState | None:
        return self._state

    def health(self) -> LinkHealth:
        return LinkHealth(engaged=self.mode == GUIDED and not self.link_lost, note=self.status_note())

    def fly(self, plan: Plan, hold_ne_m: tuple[float, float] | None) -> None:
        self._plan = plan
        att = self._att
        if att is not None:
            self._command_for(att.time_boot_ms / 1000.0, att.time_boot_ms)
        self._hold_over(hold_ne_m)

    def loiter(self, plan: Plan, hold_ne_m: tuple[float, float] | None) -> None:
        """Stop the roll stream: 3 s after the last SET_ATTITUDE_TARGET, GUIDED circles the
        guided point, which is kept over `hold_ne_m`."""
        if self._plan is not None:
            log.warning("%s: safe loiter: roll stream stopped, the autopilot circles its guided point",
                        self.cfg.vehicle_id)
        self._plan = None
        self._hold_over(hold_ne_m)

    def release(self) -> None:
        self._plan = None

    def _hold_over(self, hold_ne_m: tuple[float, float] | None) -> None:
        """Keep the autopilot's guided point over `hold_ne_m`: where it loiters whenever
        the roll stream stops."""
        if hold_ne_m is None:
            return
        if self._held_at is None or math.dist(self._held_at, hold_ne_m) > HOLD_MOVE_M:
            self.hold_position(*hold_ne_m)
            self._held_at = hold_ne_m

    # -- commands from the plan -----------------------------------------------------

    def _command_for(self, t_s: float, time_boot_ms: int) -> None:
        plan = self._plan
        if plan is None or self.mode != GUIDED:
            return
        _x, u = plan.sample(np.array([t_s + self.cfg.roll_lead_s]))
        roll = float(u[BANK, 0])
        self._send("set_attitude_target_send", int(time_boot_ms) & 0xFFFFFFFF, self.target_system, 1, ROLL_ONLY_MASK,
                   list(roll_to_quaternion(roll)), 0.0, 0.0, 0.0, 0.0)
        xs, _ = plan.sample(np.array([t_s + self.cfg.speed_lead_s]))
        speed = float(np.clip(xs[V, 0], self.cfg.speed_min_m_s, self.cfg.speed_max_m_s))
        last = self._last_speed_cmd
        if last is None or (abs(speed - last[1]) > 0.2 and t_s - last[0] >= 0.5) or t_s < last[0]:
            self._last_speed_cmd = (t_s, speed)
            self._command_long(M.MAV_CMD_DO_CHANGE_SPEED, 0, speed, -1)

    def status_note(self) -> str:
        parts = []
        if self.link_lost:
            parts.append("mavlink link lost")
        if self.mode is not None and self.mode != GUIDED:
            parts.append(f"autopilot not in GUIDED (mode {self.mode})")
        if self.rejected:
            parts.append(f"{len(self.rejected)} command(s) rejected, last: {self.rejected[-1]}")
        return "; ".join(parts)

    def close(self) -> None:
        self.release()
        self._stop.set()
        if self._reader:
            self._reader.join(timeout=2)
        with contextlib.suppress(Exception):
            self.conn.close()


def open_link(ctx: LinkContext) -> MavlinkBridge:
    """The bridge for `ctx.address` (a pymavlink connection string), started: it has seen
    the autopilot's heartbeat and asked for its streams."""
    if not ctx.address:
        raise ValueError("the mavlink link needs a connection string (e.g. udpout:127.0.0.1:14561)")
    bridge = MavlinkBridge(BridgeConfig(connection=ctx.address, vehicle_id=ctx.vehicle_id,
                                        home_lat_deg=ctx.home_lat_deg, home_lon_deg=ctx.home_lon_deg,
                                        alt_m=ctx.alt_m, speed_min_m_s=ctx.limits.speed_min_m_s,
                                        speed_max_m_s=ctx.limits.speed_max_m_s))
    try:
        bridge.start()
    except BaseException:
        bridge.close()
        raise
    return bridge
