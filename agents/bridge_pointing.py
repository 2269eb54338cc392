"""Where the bridge points the aircraft and its camera: a mixin of `MavlinkBridge`.

The guided point (DO_REPOSITION) is kept over the target, so GUIDED circles it whenever the
roll stream stops; the camera's mount, if the autopilot has one, is pointed at the target
estimate (`agents.mavlink_gimbal`). Both are sent only while commanding, and the guided
point only inside the geofence.
"""

from __future__ import annotations

import logging
import math
from typing import Any

from cloverleaf.agents.config import BridgeConfig
from cloverleaf.agents.mavlink_gimbal import GimbalPointer
from cloverleaf.protocol.mavlink.connection import ONBOARD_COMPONENT, M
from cloverleaf.protocol.mavlink.units import ned_to_global_e7

log = logging.getLogger(__name__)

HOLD_MOVE_M = 100.0  # re-send the guided point only when the hold point moved this far


class Pointing:
    cfg: BridgeConfig
    commands: Any  # agents.mavlink_commands.ConfirmedCommands
    fence_refusals: int
    _held_at: tuple[float, float] | None
    _att: Any

    def _commanding(self) -> bool:
        raise NotImplementedError

    def _init_pointing(self) -> None:
        cfg = self.cfg
        self.gimbal = GimbalPointer(cfg.vehicle_id, self.commands, cfg.home_lat_deg, cfg.home_lon_deg, cfg.fence,
                                    cfg.telemetry_hz, cfg.param_refresh_s, (cfg.sysid, ONBOARD_COMPONENT))

    def _point_camera(self, now: float) -> None:
        """The mount at the estimate, if due (the reader loop calls this, and each plan)."""
        t_s = self._att[0].t_s if self._att is not None else None
        self.gimbal.point(t_s, now, self._commanding() and not self.commands.deaf)

    def _hold_over(self, hold_ne_m: tuple[float, float] | None, plan: Any = None) -> None:
        """Keep the autopilot's guided point over `hold_ne_m` (inside the fence), where it
        loiters whenever the roll stream stops; the camera follows the plan's aim (or the hold)."""
        if plan is not None:
            self.gimbal.estimate(float(plan.start_s), hold_ne_m, getattr(plan, "aim", None))
        if hold_ne_m is None or not self._commanding():
            return
        if self._held_at is not None and math.dist(self._held_at, hold_ne_m) <= HOLD_MOVE_M:
            return
        breach = self.cfg.fence.breach(hold_ne_m[0], hold_ne_m[1], self.cfg.alt_m)
        if breach:
            self.fence_refusals += 1
            log.error("%s: not repositioning: %s", self.cfg.vehicle_id, breach)
            return
        lat, lon = ned_to_global_e7(hold_ne_m[0], hold_ne_m[1], self.cfg.home_lat_deg, self.cfg.home_lon_deg)
        self.commands.command_int(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, -1, 0, 0, 0, lat, lon,
                                  self.cfg.alt_m)
        self._held_at = hold_ne_m
