"""The simulated ArduPlane's stored mission and how AUTO flies it, as ArduPlane's
AP_Mission does: item 0 is home, the current item starts at 1, a NAV item is flown until
it is done, DO items in between take effect as they are passed, and when the last item
is done the mission is complete (ArduPlane then switches to RTL:
Plane::exit_mission_callback). No I/O here: the endpoint turns MISSION_ITEM(_INT) into
`Item`s with their point already in the mission's north/east frame.

What each NAV item means to the simulator (MAV_CMD numbers):
- 16 WAYPOINT, 21 LAND (it does not land): fly to the point; done within WP_RADIUS or
  past the line through it square to the leg (Location::past_interval_finish_line).
- 17 LOITER_UNLIM: loiter there for ever; 18 LOITER_TURNS (param1 turns), 19 LOITER_TIME
  (param1 s), 31 LOITER_TO_ALT: loiter there until done (radius param3, or WP_LOITER_RAD;
  negative: counter-clockwise; LOITER_TO_ALT uses param2).
- 20 RETURN_TO_LAUNCH: fly home at RTL_ALTITUDE, done when within WP_RADIUS.
- 22 TAKEOFF: already flying: climb to its altitude where it is, done when reached.
DO_CHANGE_SPEED (178) changes the airspeed target; other DO and condition items pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

WAYPOINT, LOITER_UNLIM, LOITER_TURNS, LOITER_TIME, RTL, LAND, TAKEOFF = 16, 17, 18, 19, 20, 21, 22
LOITER_TO_ALT, DO_CHANGE_SPEED = 31, 178
NAV_MAX = 95  # MAV_CMD numbers below this are NAV commands (AP_Mission::is_nav_cmd: < MAV_CMD_NAV_LAST)
LOITERS = (LOITER_UNLIM, LOITER_TURNS, LOITER_TIME, LOITER_TO_ALT)


@dataclass(frozen=True)
class Item:
    """A stored mission item: what was uploaded (for download) and its point."""

    seq: int
    frame: int
    command: int
    params: tuple[float, float, float, float]
    x: int  # latitude e7 (or the raw x of a non-position item)
    y: int
    z: float
    autocontinue: int = 1
    ne_m: tuple[float, float] = (0.0, 0.0)  # the point, north/east of home
    alt_m: float | None = None  # above home (None: keep the altitude)


@dataclass
class Leg:
    """What AUTO is flying now: the current NAV item and its progress."""

    item: Item
    start_ne_m: tuple[float, float]
    loiter_s: float = 0.0  # how long it has been loitering at the point


@dataclass
class Mission:
    items: list[Item] = field(default_factory=list)  # [0] is home
    current: int = 1
    leg: Leg | None = None

    @property
    def count(self) -> int:
        """MISSION_COUNT: home and the items (ArduPilot's count always includes home)."""
        return max(1, len(self.items))

    def replace(self, items: list[Item]) -> None:
        self.items, self.leg = items, None
        if self.current >= len(items):
            self.current = 1

    def set_current(self, seq: int) -> bool:
        """AP_Mission::set_current_cmd: any stored item but home."""
        if not 0 < seq < len(self.items):
            return False
        self.current, self.leg = seq, None
        return True


def loiter_radius(item: Item, default_m: float) -> tuple[float, int]:
    """(radius, direction: 1 clockwise, -1 counter-clockwise) of a loiter item."""
    r = item.params[1] if item.command == LOITER_TO_ALT else item.params[2]
    if r == 0 or not math.isfinite(r):
        r = default_m
    return max(abs(r), 1.0), (-1 if r < 0 else 1)


def past_finish_line(pos: tuple[float, float], start: tuple[float, float], end: tuple[float, float]) -> bool:
    """Past the line through `end` square to start -> end."""
    leg = (end[0] - start[0], end[1] - start[1])
    if leg == (0.0, 0.0):
        return True
    return (pos[0] - end[0]) * leg[0] + (pos[1] - end[1]) * leg[1] > 0


def leg_done(leg: Leg, pos: tuple[float, float], alt_m: float, speed_m_s: float, wp_radius_m: float,
             loiter_default_m: float) -> bool:
    """Whether the current NAV item is done (ArduPlane's verify_command for it)."""
    item = leg.item
    d = math.hypot(pos[0] - item.ne_m[0], pos[1] - item.ne_m[1])
    if item.command == TAKEOFF:
        return item.alt_m is None or alt_m >= item.alt_m - 1.0
    if item.command in LOITERS:
        r, _ = loiter_radius(item, loiter_default_m)
        if d > r + wp_radius_m and leg.loiter_s == 0.0:
            return False  # not there yet
        if item.command == LOITER_UNLIM:
            return False
        if item.command == LOITER_TIME:
            return leg.loiter_s >= max(item.params[0], 0.0)
        if item.command == LOITER_TO_ALT:
            return item.alt_m is None or abs(alt_m - item.alt_m) < 5.0
        turns_s = max(item.params[0], 0.0) * 2 * math.pi * r / max(speed_m_s, 1.0)
        return leg.loiter_s >= turns_s
    if item.command == LAND:
        return False  # flown to its point and circled there: the simulator does not land
    return d <= wp_radius_m or past_finish_line(pos, leg.start_ne_m, item.ne_m)
