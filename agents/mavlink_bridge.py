"""The agent's MAVLink bridge: a companion computer's link to its autopilot.

Connects to one autopilot (any pymavlink connection string) and behaves as an onboard computer:
- It speaks with the vehicle's own system id (`protocol.mavlink.connection`; never 255, the
  ground station's: that would mask a GCS-loss failsafe) and listens only to the configured
  vehicle (system and component checked; other traffic is counted).
- It selects GUIDED only with `engage` (at start, and once after a reboot) and commands only
  in GUIDED; when the pilot or ground station selects another mode (heartbeats come at the
  telemetry rate) it stops, reports itself released, and resumes when GUIDED is selected
  again. DO_REPOSITION never carries the change-mode flag.
- It refuses to command a point (or fly a plan) beyond the mission's geofence.
- Time: every stamp is the autopilot's boot clock, mapped to UTC by SYSTEM_TIME (GPS)
  or by the host's clock, then to mission time (`kernel.clock`); no state before that,
  and no command while that mapping is lost to a reboot (`agents.bridge_time`).
  Messages stamped at different instants are paired as `agents.telemetry` says.
- In GUIDED it holds altitude with DO_REPOSITION, streams the plan's bank (SET_ATTITUDE_TARGET,
  roll only, type_mask 0xC6) per ATTITUDE report and its airspeed (DO_CHANGE_SPEED), clamped to
  the autopilot's limits (`agents.mavlink_params`); `loiter`/`release` stop the roll stream.
- It points the camera's mount at the target estimate (DO_SET_ROI_LOCATION) and reads back
  the attitude the mount reports (`agents.mavlink_gimbal`, `agents.bridge_pointing`).
- Every command with an ACK is confirmed (`agents.mavlink_commands`); while an autopilot answers
  none, the agent reports itself released.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Any

import numpy as np

from cloverleaf.agents.bridge_pointing import Pointing
from cloverleaf.agents.bridge_time import TimeHandling
from cloverleaf.agents.config import MISSION_START_NEEDED, BridgeConfig
from cloverleaf.agents.link import LinkContext, LinkHealth
from cloverleaf.agents.mavlink_commands import ConfirmedCommands
from cloverleaf.agents.mavlink_params import ParamLimits
from cloverleaf.agents.telemetry import Attitude, Position, compose
from cloverleaf.kernel.clock import TIME_SOURCES, MissionClock
from cloverleaf.kernel.models import BANK, V
from cloverleaf.kernel.plan import Plan, VehicleState
from cloverleaf.protocol.mavlink.connection import LinkError, M, MavConnection
from cloverleaf.protocol.mavlink.modes import GUIDED, mode_name
from cloverleaf.protocol.mavlink.units import (
    cm_s_to_m_s,
    global_e7_to_ned,
    roll_to_quaternion,
    wind_from_mavlink,
)

log = logging.getLogger(__name__)

ROLL_ONLY_MASK = 0xC6
LINK_TIMEOUT_S = 3.0


class MavlinkBridge(TimeHandling, Pointing):
    def __init__(self, cfg: BridgeConfig) -> None:
        if cfg.time_source not in TIME_SOURCES:
            raise ValueError(f"time source must be one of {TIME_SOURCES}, got {cfg.time_source!r}")
        self.cfg = cfg
        self.mav = MavConnection(cfg.connection, cfg.sysid, (cfg.sysid, cfg.autopilot_component), cfg.tlog,
                                 cfg.signing_key)
        self.clock = MissionClock(cfg.mission_start_unix_s)
        self._init_time()
        self._plan: Plan | None = None
        self._pos: Position | None = None
        self._att: tuple[Attitude, int] | None = None  # with its raw time_boot_ms
        self._airspeed: float | None = None
        self._wind = (0.0, 0.0)
        self._state: VehicleState | None = None
        self._held_at: tuple[float, float] | None = None
        self._last_heartbeat = 0.0
        self._last_speed_cmd: tuple[float, float] | None = None  # (t_s, m/s)
        self.mode: int | None = None
        self.link_lost = False
        self.fence_refusals = 0
        self.commands = ConfirmedCommands(self.mav, cfg.vehicle_id, cfg.ack_timeout_s, cfg.deaf_after_s)
        self.params = ParamLimits(cfg.vehicle_id, cfg.param_refresh_s)
        self._init_pointing()  # the camera's mount (agents.bridge_pointing)
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None

    # -- set-up ---------------------------------------------------------------------
    def start(self) -> None:
        """Wait for the vehicle's heartbeat, ask for the streams (and GUIDED, if engaging)."""
        cfg = self.cfg
        breach = cfg.fence.breach(0.0, 0.0, cfg.alt_m)
        if breach:
            raise LinkError(f"{cfg.vehicle_id}: the mission altitude is outside the fence: {breach}")
        hb = self.mav.wait_heartbeat(time.monotonic() + cfg.heartbeat_timeout_s)
        if hb is None:
            raise TimeoutError(f"no heartbeat from system {cfg.sysid} component {cfg.autopilot_component} on "
                               f"{cfg.connection} within {cfg.heartbeat_timeout_s:.0f} s {self.mav.signing_problem()}")
        self.mode = hb.custom_mode
        self._last_heartbeat = time.monotonic()
        log.info("%s: autopilot system %d on %s, in %s", cfg.vehicle_id, cfg.sysid, cfg.connection,
                 mode_name(hb.custom_mode))
        self._request_streams()  # (agents.bridge_time: again after a reboot)
        self.params.ask(self.mav, time.monotonic())  # answers come to the reader: start never waits for them
        if cfg.engage and self.mode != GUIDED:
            log.info("%s: engaging: asking for GUIDED (was %s)", cfg.vehicle_id, mode_name(self.mode))
            self._command_long(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
            if self.mav.wait_heartbeat(time.monotonic() + 5.0, GUIDED, lambda m: self._on_message(m, 0.0)):
                self.mode = GUIDED
            else:
                log.warning("%s: the autopilot did not enter GUIDED within 5 s", cfg.vehicle_id)
        self._reader = threading.Thread(target=self._read_loop, daemon=True, name=f"mavlink-{cfg.vehicle_id}")
        self._reader.start()

    def _command_long(self, cmd: int, p1: float = 0, p2: float = 0, p3: float = 0) -> None:
        self.commands.command_long(cmd, p1, p2, p3)

    def _confirm(self, now: float) -> None:
        """Expire unanswered commands, follow whether the autopilot hears us, keep asking it."""
        if self.commands.check(now):
            self._plan = None  # gone deaf: a stale plan must not resume by itself, the agent replans first
        if self._commanding():  # the speed again, within the limits as they are now
            last, lo, hi = self._last_speed_cmd, self.cfg.speed_min_m_s, self.cfg.speed_max_m_s
            self.commands.probe(now, None if last is None else self.params.clamp_speed(last[1], lo, hi))
        self.params.ask(self.mav, now)
        self.gimbal.ask(self.mav, now)
        self._point_camera(now)
        self._watch_streams(now)

    # -- telemetry ------------------------------------------------------------------
    def _read_loop(self) -> None:
        last_beat = 0.0
        while not self._stop.is_set():
            if time.monotonic() - last_beat >= 1.0:  # a companion computer announces itself at 1 Hz
                last_beat = time.monotonic()
                self.mav.beat()
            try:
                msg = self.mav.recv(0.1)
            except Exception as exc:  # a broken serial line or socket: keep trying
                log.debug("%s: mavlink read failed: %s", self.cfg.vehicle_id, exc)
                time.sleep(0.1)
                msg = None
            now = time.monotonic()
            self._confirm(now)
            if msg is None:
                if self._last_heartbeat and now - self._last_heartbeat > LINK_TIMEOUT_S and not self.link_lost:
                    self.link_lost = True
                    log.warning("%s: MAVLink link lost (no heartbeat for %.0f s)", self.cfg.vehicle_id, LINK_TIMEOUT_S)
                continue
            if msg.get_type() == "BAD_DATA":
                continue
            if not self.mav.ours(msg):
                self.mav.foreign += 1
                continue
            self._on_message(msg, now)

    def _on_message(self, msg: Any, now: float) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self._last_heartbeat = now
            if self.link_lost:
                log.warning("%s: MAVLink link back", self.cfg.vehicle_id)
            self.link_lost = False
            self._on_mode(msg.custom_mode)
        elif kind == "SYSTEM_TIME":  # (host time too: its boot stamp shows a reboot)
            self._on_system_time(msg)
        elif kind == "GLOBAL_POSITION_INT":
            t = self._mission_s(msg.time_boot_ms, kind)
            if t is not None:
                north, east = global_e7_to_ned(msg.lat, msg.lon, self.cfg.home_lat_deg, self.cfg.home_lon_deg)
                self._pos = Position(t, north, east, cm_s_to_m_s(msg.vx), cm_s_to_m_s(msg.vy))
        elif kind == "ATTITUDE" and math.isfinite(msg.roll) and math.isfinite(msg.yaw):  # (NaN: dropped)
            t = self._mission_s(msg.time_boot_ms, kind)
            if t is not None:
                self._att = (Attitude(t, float(msg.roll), float(msg.yaw)), int(msg.time_boot_ms))
                if self._pos is not None:
                    self._state = compose(self._pos, self._att[0], self._airspeed, self._wind) or self._state
                self._command_for(*self._att)
        elif kind == "VFR_HUD" and math.isfinite(msg.airspeed):
            self._airspeed = float(msg.airspeed)
        elif kind == "WIND" and math.isfinite(msg.direction) and math.isfinite(msg.speed):
            self._wind = wind_from_mavlink(msg.direction, msg.speed)
        elif kind == "COMMAND_ACK":
            self.commands.on_ack(msg, self.cfg.sysid)
        elif kind == "PARAM_VALUE":
            _ = self.params.on_value(str(msg.param_id), float(msg.param_value)) or \
                self.gimbal.on_param(str(msg.param_id), float(msg.param_value))
        elif kind == "GIMBAL_DEVICE_ATTITUDE_STATUS":
            self.gimbal.on_status(msg, now, self._att[0].yaw_rad if self._att is not None else None)
        elif kind == "GIMBAL_MANAGER_STATUS":
            self.gimbal.on_manager_status(msg)
        elif kind == "STATUSTEXT":
            log.warning("%s autopilot: %s", self.cfg.vehicle_id, msg.text)

    def _on_mode(self, mode: int) -> None:
        if mode == self.mode:
            return
        before, self.mode = self.mode, mode
        self._on_mode_changed(before, mode)
        if mode == GUIDED:
            log.warning("%s: %s selected: engaged, commanding resumes", self.cfg.vehicle_id, mode_name(mode))
        else:
            self._held_at = None  # GUIDED again re-centres on the aircraft: send the hold point anew
            log.warning("%s: %s selected (was %s): released, no commands until GUIDED", self.cfg.vehicle_id,
                        mode_name(mode), mode_name(before))

    # -- the vehicle link (agents.link.VehicleLink) ---------------------------------
    def state(self) -> VehicleState | None:
        return self._state

    def _commanding(self) -> bool:  # an autopilot that ignores us (signing) is not commanded either
        return self.mode == GUIDED and not self.link_lost and not self.mav.signing_problem()

    def health(self) -> LinkHealth:
        deaf, live = self.commands.deaf, self.time_valid and not self.streams_quiet  # (quiet: not released)
        return LinkHealth(engaged=self._commanding() and self._state is not None and not deaf and live,
                          note=self.status_note(), dropped=self.mav.foreign,
                          released=self.mode not in (None, GUIDED) or deaf or self.time_lost,
                          limits=self.params.limits(),
                          commands=self.commands.counts.as_pairs() + self.gimbal.counts())

    def fly(self, plan: Plan, hold_ne_m: tuple[float, float] | None) -> None:
        far = self.cfg.fence.first_breach(plan.states[:, :2], self.cfg.alt_m)
        if far:
            self.fence_refusals += 1
            log.error("%s: refusing a plan that leaves the geofence (%s); loitering instead", self.cfg.vehicle_id, far)
            self.loiter(plan, hold_ne_m)
            return
        self._plan = plan
        att = self._att  # (the reader thread drops it when the time base is lost)
        if att is not None:
            self._command_for(*att)
        self._hold_over(hold_ne_m, plan)

    def loiter(self, plan: Plan, hold_ne_m: tuple[float, float] | None) -> None:
        """Stop the roll stream: 3 s after the last SET_ATTITUDE_TARGET, GUIDED circles the
        guided point, which is kept over `hold_ne_m`."""
        if self._plan is not None:
            log.warning("%s: safe loiter: roll stream stopped, the autopilot circles its guided point",
                        self.cfg.vehicle_id)
        self._plan = None
        self._hold_over(hold_ne_m, plan)

    def release(self) -> None:
        self._plan = None

    def _command_for(self, att: Attitude, time_boot_ms: int) -> None:
        plan = self._plan
        if plan is None or not self._commanding() or self.commands.deaf or not self.time_valid:  # (stale time)
            return
        t_s = att.t_s
        _x, u = plan.sample(np.array([t_s + self.cfg.roll_lead_s]))
        roll = self.params.clamp_roll(float(u[BANK, 0]))
        self.mav.send("set_attitude_target_send", int(time_boot_ms) & 0xFFFFFFFF, self.cfg.sysid,
                   self.cfg.autopilot_component, ROLL_ONLY_MASK, list(roll_to_quaternion(roll)), 0.0, 0.0, 0.0, 0.0)
        xs, _ = plan.sample(np.array([t_s + self.cfg.speed_lead_s]))
        speed = self.params.clamp_speed(float(xs[V, 0]), self.cfg.speed_min_m_s, self.cfg.speed_max_m_s)
        last = self._last_speed_cmd
        if last is None or (abs(speed - last[1]) > 0.2 and t_s - last[0] >= 0.5) or t_s < last[0]:
            self._last_speed_cmd = (t_s, speed)
            self._command_long(M.MAV_CMD_DO_CHANGE_SPEED, 0, speed, -1)

    def status_note(self) -> str:
        rejected, refused = self.commands.rejected, self.commands.counts.refused
        parts = [(self.mav.signing_problem(), bool(self.mav.signing_problem())),
                 ("mavlink link lost", self.link_lost),
                 (f"released: autopilot in {mode_name(self.mode)}, not GUIDED", self.mode not in (None, GUIDED)),
                 (self.commands.note(), self.commands.deaf), (self._time_note(), bool(self._time_note())),
                 (f"{self.fence_refusals} command(s) refused at the geofence", self.fence_refusals > 0),
                 (self.gimbal.note(time.monotonic()), bool(self.gimbal.note(time.monotonic()))),
                 (f"{refused} command(s) rejected, last: {rejected[-1] if rejected else ''}", bool(rejected))]
        return "; ".join(text for text, on in parts if on)

    def close(self) -> None:
        self.release()
        self._stop.set()
        if self._reader:
            self._reader.join(timeout=2)
        self.mav.close()


def open_link(ctx: LinkContext) -> MavlinkBridge:
    """The bridge for `ctx.address` (a pymavlink connection string), started: it has seen
    the autopilot's heartbeat and asked for its streams."""
    if not ctx.address:
        raise ValueError("the mavlink link needs a connection string (e.g. udpout:127.0.0.1:14561)")
    if ctx.mission_start_unix_s is None:
        raise ValueError(MISSION_START_NEEDED)
    bridge = MavlinkBridge(BridgeConfig.for_link(ctx, ctx.address, ctx.mission_start_unix_s))
    try:
        bridge.start()
    except BaseException:
        bridge.close()
        raise
    return bridge
