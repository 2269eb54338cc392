"""The MAVLink mission protocol of a simulated ArduPlane, as ArduPilot's
MissionItemProtocol.cpp and GCS_Common.cpp answer it, for the mission (flown in AUTO:
`sim.ardupilot.waypoints`), fence and rally types (stored and given back, not enforced).

- Upload: MISSION_COUNT n -> MISSION_REQUEST_INT 0 .. n-1, one at a time, each re-sent
  after 1 s without an answer; the transfer is cancelled (MISSION_ACK
  OPERATION_CANCELLED) after 8 s of silence; the mission is replaced when the last item
  arrives (MISSION_ACK ACCEPTED). An item out of order: INVALID_SEQUENCE; from another
  system while one uploads: DENIED; count 0: cleared at once.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT (a mission's count includes item 0,
  which is always home); MISSION_REQUEST_INT / MISSION_REQUEST s -> MISSION_ITEM_INT /
  MISSION_ITEM s (an _INT frame comes back as its plain one: AP_Mission stores the
  location); one beyond the count: MISSION_COUNT again, then INVALID_SEQUENCE; while an
  upload is under way: DENIED.
- MISSION_CLEAR_ALL: ACCEPTED, or ERROR while uploading or flying the mission in AUTO
  (AP_Mission::clear). MISSION_SET_CURRENT: MISSION_CURRENT if the item exists (no ACK: it
  is a message, not a command). MISSION_ITEM(_INT) outside an upload (and not a guided
  point, current 2/3): ERROR.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from cloverleaf.protocol.mavlink.modes import MODES
from cloverleaf.protocol.mavlink.units import global_e7_to_ned, ned_to_global_e7
from cloverleaf.sim.ardupilot.waypoints import Item

M = mavlink2
MAX_ITEMS = 700  # more than ArduPilot's storage holds on most boards: MISSION_ACK NO_SPACE beyond
RESEND_S, CANCEL_S = 1.0, 8.0
POSITION_FRAMES = {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_INT,
                   M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                   M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
ABSOLUTE = {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT}
# AP_Mission stores a location, not its frame's spelling: an _INT frame comes back without it
STORED_FRAME = {M.MAV_FRAME_GLOBAL_INT: M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT:
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: M.MAV_FRAME_GLOBAL_TERRAIN_ALT}


@dataclass
class Upload:
    mission_type: int
    count: int
    peer: tuple[int, int]  # system, component
    addr: tuple[str, int]
    items: list[Item] = field(default_factory=list)
    asked_wall: float = 0.0
    heard_wall: float = 0.0


class MissionHandling:
    autopilot: Any
    home: Any
    mav: Any
    fence_items: list[Item]
    rally_items: list[Item]
    upload: Upload | None

    def _send(self, msg: Any, to: tuple[str, int] | None = None) -> None:
        raise NotImplementedError

    def _emit(self, mid: int, to: tuple[str, int] | None = None) -> bool:
        raise NotImplementedError

    def _stored(self, mission_type: int) -> list[Item]:
        if mission_type == M.MAV_MISSION_TYPE_FENCE:
            return self.fence_items
        if mission_type == M.MAV_MISSION_TYPE_RALLY:
            return self.rally_items
        items: list[Item] = self.autopilot.mission.items
        return items

    def _count(self, mission_type: int) -> int:
        items = self._stored(mission_type)
        return max(1, len(items)) if mission_type == M.MAV_MISSION_TYPE_MISSION else len(items)

    def _mission_ack(self, src: Any, result: int, mission_type: int, addr: tuple[str, int]) -> None:
        self._send(self.mav.mission_ack_encode(src.get_srcSystem(), src.get_srcComponent(), result, mission_type), addr)

    def _request_next(self, up: Upload) -> None:
        up.asked_wall = time.monotonic()
        self._send(self.mav.mission_request_int_encode(up.peer[0], up.peer[1], len(up.items), up.mission_type), up.addr)

    def _home_item(self) -> Item:
        lat, lon = ned_to_global_e7(0.0, 0.0, self.home.lat_deg, self.home.lon_deg)
        return Item(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, (0.0, 0.0, 0.0, 0.0), lat, lon,
                    float(self.home.alt_m), 1, (0.0, 0.0), 0.0)

    def _item_of(self, msg: Any, integer: bool) -> Item | int:
        """The stored form of an uploaded item, or the MAV_MISSION_RESULT refusing it."""
        x, y = (int(msg.x), int(msg.y)) if integer else (round(msg.x * 1e7), round(msg.y * 1e7))
        params = (float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4))
        ne, alt = (0.0, 0.0), None
        if msg.frame in POSITION_FRAMES and (x or y):
            if abs(x) > 900_000_000:
                return int(M.MAV_MISSION_INVALID_PARAM5_X)
            if abs(y) > 1_800_000_000:
                return int(M.MAV_MISSION_INVALID_PARAM6_Y)
            ne = global_e7_to_ned(x, y, self.home.lat_deg, self.home.lon_deg)
        if msg.frame in POSITION_FRAMES and math.isfinite(msg.z):
            alt = float(msg.z) - (float(self.home.alt_m) if msg.frame in ABSOLUTE else 0.0)
        return Item(int(msg.seq), int(msg.frame), int(msg.command), params, x, y, float(msg.z),
                    int(msg.autocontinue), ne, alt)

    def _finish(self, up: Upload, src: Any) -> None:
        self.upload = None
        if up.mission_type == M.MAV_MISSION_TYPE_MISSION:
            self.autopilot.mission.replace(up.items)
        else:
            self._stored(up.mission_type)[:] = up.items
        self._mission_ack(src, M.MAV_MISSION_ACCEPTED, up.mission_type, up.addr)

    def _send_item(self, items: list[Item], seq: int, mission_type: int, src: Any, addr: tuple[str, int],
                   integer: bool) -> None:
        it = self._home_item() if seq == 0 and mission_type == M.MAV_MISSION_TYPE_MISSION else items[seq]
        current = int(seq == self.autopilot.mission.current and mission_type == M.MAV_MISSION_TYPE_MISSION)
        args = (src.get_srcSystem(), src.get_srcComponent(), seq, STORED_FRAME.get(it.frame, it.frame), it.command,
                current, it.autocontinue, *it.params)
        if integer:
            msg = self.mav.mission_item_int_encode(*args, it.x, it.y, it.z, mission_type)
        else:
            msg = self.mav.mission_item_encode(*args, it.x / 1e7, it.y / 1e7, it.z, mission_type)
        self._send(msg, addr)

    def mission_tick(self) -> None:
        """Re-ask for a missing item, or give the upload up (MissionItemProtocol::update)."""
        now = time.monotonic()
        up = self.upload
        if up is None:
            return
        if now - up.heard_wall > CANCEL_S:
            self.upload = None
            self._send(self.mav.mission_ack_encode(up.peer[0], up.peer[1], M.MAV_MISSION_OPERATION_CANCELLED,
                                                   up.mission_type), up.addr)
        elif now - up.asked_wall > RESEND_S:
            self._request_next(up)

    def mission_message(self, kind: str, msg: Any, addr: tuple[str, int]) -> bool:
        """Handle a mission-protocol message; False if it is none."""
        mtype = getattr(msg, "mission_type", M.MAV_MISSION_TYPE_MISSION)
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if mtype not in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY):
            if kind.startswith("MISSION"):
                self._mission_ack(msg, M.MAV_MISSION_UNSUPPORTED, mtype, addr)
            return kind.startswith("MISSION")
        if kind == "MISSION_COUNT":
            if self.upload is not None and self.upload.peer != peer:
                self._mission_ack(msg, M.MAV_MISSION_DENIED, mtype, addr)
            elif msg.count > MAX_ITEMS:
                self._mission_ack(msg, M.MAV_MISSION_NO_SPACE, mtype, addr)
            else:
                new = Upload(mtype, int(msg.count), peer, addr, heard_wall=time.monotonic())
                if new.count == 0:
                    self._finish(new, msg)
                else:
                    self.upload = new
                    self._request_next(new)
        elif kind in ("MISSION_ITEM", "MISSION_ITEM_INT"):
            up = self.upload
            if up is None or up.mission_type != mtype:
                self._mission_ack(msg, M.MAV_MISSION_ERROR, mtype, addr)
            elif msg.seq != len(up.items):
                self._mission_ack(msg, M.MAV_MISSION_INVALID_SEQUENCE, mtype, addr)
            elif peer != up.peer:
                self._mission_ack(msg, M.MAV_MISSION_DENIED, mtype, addr)
            else:
                item = self._item_of(msg, kind == "MISSION_ITEM_INT")
                if isinstance(item, int):
                    self.upload = None
                    self._mission_ack(msg, item, mtype, addr)
                    return True
                up.items.append(item)
                up.heard_wall = time.monotonic()
                if len(up.items) == up.count:
                    self._finish(up, msg)
                else:
                    self._request_next(up)
        elif kind == "MISSION_REQUEST_LIST":
            self._send(self.mav.mission_count_encode(peer[0], peer[1], self._count(mtype), mtype), addr)
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if self.upload is not None:
                self._mission_ack(msg, M.MAV_MISSION_DENIED, mtype, addr)  # no download while one uploads
            elif msg.seq >= self._count(mtype):
                self._send(self.mav.mission_count_encode(peer[0], peer[1], self._count(mtype), mtype), addr)
                self._mission_ack(msg, M.MAV_MISSION_INVALID_SEQUENCE, mtype, addr)
            else:
                self._send_item(self._stored(mtype), int(msg.seq), mtype, msg, addr, kind == "MISSION_REQUEST_INT")
        elif kind == "MISSION_ACK":
            pass  # the end of a download: nothing to do
        elif kind == "MISSION_CLEAR_ALL":
            flying = mtype == M.MAV_MISSION_TYPE_MISSION and self.autopilot.mode == MODES["AUTO"]
            if self.upload is not None or flying:
                self._mission_ack(msg, M.MAV_MISSION_ERROR, mtype, addr)
            else:
                if mtype == M.MAV_MISSION_TYPE_MISSION:
                    self.autopilot.mission.replace([])
                else:
                    self._stored(mtype).clear()
                self._mission_ack(msg, M.MAV_MISSION_ACCEPTED, mtype, addr)
        elif kind == "MISSION_SET_CURRENT":
            if self.autopilot.mission.set_current(int(msg.seq)):
                self._emit(M.MAVLINK_MSG_ID_MISSION_CURRENT)
        elif kind == "MISSION_WRITE_PARTIAL_LIST":
            self._mission_ack(msg, M.MAV_MISSION_UNSUPPORTED, mtype, addr)  # the simulator's one gap
        else:
            return False
        return True
