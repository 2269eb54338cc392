"""`cloverleaf view`: a read-only participant of the mission mesh, served to Foxglove.

It subscribes to what the mission already says on the mesh (vehicle states, plans, target
fixes, agents' status, liveliness, ticks), publishes nothing, and turns it into Foxglove
channels through the `foxglove-sdk` package: its WebSocket server (live, Foxglove's
"Foxglove WebSocket" connection) and/or its MCAP writer (`--record-mcap`), the same channels in
both. Zenoh callbacks only queue the raw bytes (a bounded queue; when full the sample is
counted and dropped), so a slow or absent viewer never holds up the mission.

Channels (frame `home`: x east, y north, z up, metres from the scenario's home):
  /<vehicle>/pose        foxglove.PoseInFrame     the vehicle's position and attitude
  /<vehicle>/location    foxglove.LocationFix     latitude, longitude, altitude (map panel)
  /<vehicle>/plan        foxglove.SceneUpdate     its current plan as a line (metadata: start_s)
  /<vehicle>/footprint   foxglove.SceneUpdate     the camera footprint on the ground (a gimbal's
                                                  on its plan's aim: the mesh carries no angles)
  /<vehicle>/map         foxglove.GeoJson         plan and footprint for the map panel
  /<vehicle>/status      JSON                     replans, failed solves, solve times, notes
  /<target>/fix          foxglove.LocationFix     the target fixes on the mesh (the simulator's truth
                                                  unless noise is configured)
  /<target>/pose         foxglove.PoseInFrame     the same, in the 3-D scene
  /<target>/estimate/<vehicle>  foxglove.LocationFix  each agent's estimate its plan was made on
  /<target>/ellipse/<vehicle>   foxglove.SceneUpdate  ... and its 2-sigma ellipse on the ground
  /view/in_view          JSON                     who sees each target now (exact J_tiv < 1)
  /view/membership       JSON                     agents joining and leaving
"""

from __future__ import annotations

import json
import logging
import math
import queue
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from cloverleaf.kernel.ellipse import sigma_ellipse
from cloverleaf.kernel.extras import missing_extra
from cloverleaf.kernel.geodesy import ned_to_geodetic
from cloverleaf.kernel.gimbal import gimbal_aim, pointed_footprint_ne, pointed_in_view_cost
from cloverleaf.kernel.models import PSI, footprint_ne, target_in_view_cost
from cloverleaf.kernel.plan import Plan
from cloverleaf.kernel.scenario import Scenario
from cloverleaf.protocol.codec import ProtocolError, decode
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.messages import PlanMsg, StateMsg, StatusMsg, TargetMsg, TickMsg
from cloverleaf.protocol.transport import Transport

log = logging.getLogger(__name__)

QUEUE_SIZE = 10_000
FRAME = "home"


@dataclass(frozen=True, kw_only=True)
class ViewConfig:
    mission: str
    host: str = "127.0.0.1"
    port: int | None = 8765  # None: no live server (record only)
    record_mcap: str | None = None
    wait_client_s: float = 0.0  # before saying "ready": wait this long for a Foxglove client
    mission_start_unix_s: float | None = None  # mission time -> log time; None: the wall clock


def _quaternion(roll: float, pitch: float, yaw_enu: float) -> tuple[float, float, float, float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw_enu / 2), math.sin(yaw_enu / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


class LiveView:
    def __init__(self, scenario: Scenario, cfg: ViewConfig, transport: Transport) -> None:
        try:
            import foxglove
        except ImportError as exc:
            raise missing_extra("foxglove", "the live view") from exc
        from foxglove.channels import GeoJsonChannel, LocationFixChannel, PoseInFrameChannel, SceneUpdateChannel

        self.fg, self.scenario, self.cfg, self.transport = foxglove, scenario, cfg, transport
        self.keys = Keys(cfg.mission)
        self.inbox: queue.Queue[tuple[str, Any]] = queue.Queue(maxsize=QUEUE_SIZE)
        self.dropped = self.malformed = 0
        self.counts: dict[str, int] = {}
        self.stop_event, self.client = threading.Event(), threading.Event()
        self.alt = {v.id: v.alt_m for v in scenario.vehicles}
        self.cams = {v.id: v.camera for v in scenario.vehicles}
        self.gimbals = {v.id: v.gimbal for v in scenario.vehicles if v.gimbal is not None}
        self.plans: dict[str, Plan] = {}  # each gimballed vehicle's latest, for its aim
        self.pointing: dict[str, tuple[float, float]] = {}  # its gimbal's (tilt, pan) as aimed
        self.states: dict[str, StateMsg] = {}
        self.fixes: dict[str, TargetMsg] = {}
        self.writer = foxglove.open_mcap(cfg.record_mcap, allow_overwrite=True) if cfg.record_mcap else None
        self.server = None
        if cfg.port is not None:
            view = self

            class Listener(foxglove.ServerListener):  # type: ignore[misc,name-defined]
                def on_subscribe(self, client: Any, channel: Any) -> None:
                    view.client.set()

            self.server = foxglove.start_server(name=f"cloverleaf {cfg.mission}", host=cfg.host, port=cfg.port,
                                                server_listener=Listener())
        ch: dict[str, Any] = {}
        for v in scenario.vehicles:
            ch[f"/{v.id}/pose"] = PoseInFrameChannel(f"/{v.id}/pose")
            ch[f"/{v.id}/location"] = LocationFixChannel(f"/{v.id}/location")
            ch[f"/{v.id}/plan"] = SceneUpdateChannel(f"/{v.id}/plan")
            ch[f"/{v.id}/footprint"] = SceneUpdateChannel(f"/{v.id}/footprint")
            ch[f"/{v.id}/map"] = GeoJsonChannel(f"/{v.id}/map")
            ch[f"/{v.id}/status"] = foxglove.Channel(f"/{v.id}/status", message_encoding="json")
        for t in scenario.targets:
            ch[f"/{t.id}/fix"] = LocationFixChannel(f"/{t.id}/fix")
            ch[f"/{t.id}/pose"] = PoseInFrameChannel(f"/{t.id}/pose")
            for v in scenario.vehicles:  # what each agent believes (the estimate its plan was made on)
                ch[f"/{t.id}/estimate/{v.id}"] = LocationFixChannel(f"/{t.id}/estimate/{v.id}")
                ch[f"/{t.id}/ellipse/{v.id}"] = SceneUpdateChannel(f"/{t.id}/ellipse/{v.id}")
        ch["/view/in_view"] = foxglove.Channel("/view/in_view", message_encoding="json")
        ch["/view/membership"] = foxglove.Channel("/view/membership", message_encoding="json")
        self.channels = ch

    # -- the mesh side: never block ----------------------------------------------------
    def _enqueue(self, kind: str, item: Any) -> None:
        try:
            self.inbox.put_nowait((kind, item))
        except queue.Full:
            self.dropped += 1

    def subscribe(self) -> None:
        for expr in (self.keys.state(), self.keys.plan(), self.keys.target(), self.keys.status(), self.keys.tick()):
            self.transport.subscribe(expr, lambda key, payload: self._enqueue("msg", payload))
        self.transport.watch_liveliness(self.keys.alive(),
                                        lambda key, alive: self._enqueue("alive", (self.keys.last_segment(key), alive)))

    # -- the Foxglove side ---------------------------------------------------------------
    def _time(self, t_s: float) -> tuple[Any, int]:
        unix = (self.cfg.mission_start_unix_s + t_s) if self.cfg.mission_start_unix_s is not None else time.time()
        ns = round(unix * 1e9)
        return self.fg.messages.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000), ns

    def _log(self, topic: str, msg: Any, ns: int) -> None:
        if topic in self.channels:
            self.channels[topic].log(msg, log_time=ns)
            self.counts[topic] = self.counts.get(topic, 0) + 1

    def _ll(self, n: float, e: float) -> tuple[float, float]:
        s = self.scenario
        return ned_to_geodetic(n, e, s.home_lat_deg, s.home_lon_deg, s.home_alt_m)

    def _pose(self, n: float, e: float, up: float, roll: float, pitch: float, heading: float, ts: Any) -> Any:
        m = self.fg.messages
        q = _quaternion(roll, pitch, math.pi / 2 - heading)
        pose = m.Pose(position=m.Vector3(x=e, y=n, z=up), orientation=m.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))
        return m.PoseInFrame(timestamp=ts, frame_id=FRAME, pose=pose)

    def _line(self, vid: str, kind: str, pts: list[tuple[float, float, float]], loop: bool, ts: Any,
              meta: dict[str, str]) -> Any:
        m = self.fg.messages
        kind_of_line = m.LinePrimitiveLineType.LineLoop if loop else m.LinePrimitiveLineType.LineStrip
        line = m.LinePrimitive(type=kind_of_line, thickness=2.0, scale_invariant=True,
                               points=[m.Point3(x=e, y=n, z=u) for n, e, u in pts],
                               color=m.Color(r=1.0 if kind == "footprint" else 0.2, g=0.6, b=0.2, a=1.0))
        ent = m.SceneEntity(timestamp=ts, frame_id=FRAME, id=f"{vid}-{kind}", lines=[line],
                            metadata=[m.KeyValuePair(key=k, value=v) for k, v in meta.items()])
        return m.SceneUpdate(entities=[ent])

    def on_state(self, msg: StateMsg) -> None:
        vid, x = msg.vehicle, msg.state
        if vid not in self.alt:
            return
        self.states[vid] = msg
        ts, ns = self._time(msg.t_s)
        h = self.alt[vid]
        self._log(f"/{vid}/pose", self._pose(x[0], x[1], h, msg.bank_rad, 0.0, x[PSI], ts), ns)
        lat, lon = self._ll(x[0], x[1])
        fix = self.fg.messages.LocationFix(timestamp=ts, frame_id=FRAME, latitude=lat, longitude=lon,
                                           altitude=self.scenario.home_alt_m + h)
        self._log(f"/{vid}/location", fix, ns)
        g = self.gimbals.get(vid)
        if g is None:
            corners = footprint_ne(x, msg.bank_rad, h, self.cams[vid])
        else:
            aim = self.plans[vid].aim_at(msg.t_s) if vid in self.plans else None
            tilt, pan = gimbal_aim(x[:2], h, x[PSI], x[:2] if aim is None else aim, g)
            self.pointing[vid] = float(tilt), float(pan)
            corners = pointed_footprint_ne(x[:2], h, x[PSI], *self.pointing[vid], self.cams[vid],
                                           g.range_max_m(self.cams[vid]))
        self._log(f"/{vid}/footprint", self._line(vid, "footprint", [(c[0], c[1], 0.0) for c in corners], True, ts,
                                                  {"t_s": f"{msg.t_s:.2f}"}), ns)
        self._in_view(msg.t_s)

    def on_plan(self, msg: PlanMsg) -> None:
        vid = msg.sender
        if vid not in self.alt:
            return
        plan: Plan = msg.to_plan()
        if vid in self.gimbals:
            self.plans[vid] = plan
        ts, ns = self._time(msg.t_s)
        t = np.linspace(plan.start_s, plan.end_s, 41)
        xs = plan.sample(t)[0]
        pts = [(float(xs[0, k]), float(xs[1, k]), plan.alt_m) for k in range(t.size)]
        meta = {"start_s": f"{plan.start_s:.2f}", "cycle": str(msg.cycle), "fallback": str(msg.fallback).lower()}
        self._log(f"/{vid}/plan", self._line(vid, "plan", pts, False, ts, meta), ns)
        geo = {"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"vehicle": vid, **meta},
               "geometry": {"type": "LineString", "coordinates": [list(reversed(self._ll(n, e))) for n, e, _ in pts]}}]}
        self._log(f"/{vid}/map", self.fg.messages.GeoJson(geojson=json.dumps(geo)), ns)
        covs = dict(msg.estimate_cov)
        for tid, (n, e, _vn, _ve) in msg.estimates:
            lat, lon = self._ll(n, e)
            est = self.fg.messages.LocationFix(timestamp=ts, frame_id=FRAME, latitude=lat, longitude=lon,
                                               altitude=self.scenario.home_alt_m)
            self._log(f"/{tid}/estimate/{vid}", est, ns)
            if tid in covs:  # an agent before the covariance was on the mesh sends none
                ring = [(pn, pe, 0.0) for pn, pe in sigma_ellipse((n, e), covs[tid])]
                self._log(f"/{tid}/ellipse/{vid}", self._line(f"{tid}-{vid}", "ellipse", ring, True, ts, meta), ns)

    def on_target(self, msg: TargetMsg) -> None:
        self.fixes[msg.target] = msg
        ts, ns = self._time(msg.t_s)
        n, e = msg.pos_ne_m
        lat, lon = self._ll(n, e)
        self._log(f"/{msg.target}/fix", self.fg.messages.LocationFix(timestamp=ts, frame_id=FRAME, latitude=lat,
                                                                     longitude=lon, altitude=self.scenario.home_alt_m),
                  ns)
        course = math.atan2(msg.vel_ne_m_s[1], msg.vel_ne_m_s[0])
        self._log(f"/{msg.target}/pose", self._pose(n, e, 0.0, 0.0, 0.0, course, ts), ns)

    def _in_view(self, t_s: float) -> None:
        seen: dict[str, list[str]] = {}
        for tid, fix in self.fixes.items():
            seen[tid] = [vid for vid, st in self.states.items() if self._cost(vid, st, fix) < 1.0]
        _ts, ns = self._time(t_s)
        self._log("/view/in_view", {"t_s": t_s, "seen_by": seen}, ns)

    def _cost(self, vid: str, st: StateMsg, fix: TargetMsg) -> float:
        g, tgt = self.gimbals.get(vid), np.asarray(fix.pos_ne_m)
        if g is not None and vid in self.pointing:
            return float(pointed_in_view_cost(st.state[:2], self.alt[vid], st.state[PSI], *self.pointing[vid], tgt,
                                              self.cams[vid], g))
        return float(target_in_view_cost(st.state, st.bank_rad, self.alt[vid], tgt, self.cams[vid]))

    def on_status(self, msg: StatusMsg) -> None:
        _ts, ns = self._time(msg.t_s)
        solve = [float(s) for s in msg.solve_ms]
        self._log(f"/{msg.sender}/status", {"t_s": msg.t_s, "state": msg.state, "replans": msg.replans,
                                            "failed_solves": msg.failed_solves, "fallbacks": msg.fallbacks,
                                            "solve_ms_median": float(np.median(solve)) if solve else None,
                                            "note": msg.note}, ns)

    def handle(self, kind: str, item: Any) -> bool:
        """One queued sample; False once the mission's final tick has been seen."""
        if kind == "alive":
            agent, alive = item
            now = time.time()
            self._log("/view/membership", {"agent": agent, "alive": alive, "wall_s": now}, round(now * 1e9))
            return True
        try:
            msg = decode(item)
        except ProtocolError:
            self.malformed += 1
            return True
        if isinstance(msg, StateMsg):
            self.on_state(msg)
        elif isinstance(msg, PlanMsg):
            self.on_plan(msg)
        elif isinstance(msg, TargetMsg):
            self.on_target(msg)
        elif isinstance(msg, StatusMsg):
            self.on_status(msg)
        elif isinstance(msg, TickMsg) and msg.final:
            return False
        return True

    def run(self) -> None:
        while not self.stop_event.is_set():
            try:
                kind, item = self.inbox.get(timeout=0.2)
            except queue.Empty:
                continue
            if not self.handle(kind, item):
                break
        while True:  # what is already queued still goes out
            try:
                self.handle(*self.inbox.get_nowait())
            except queue.Empty:
                break

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        if self.server is not None:
            self.server.stop()
        log.info("view: %s messages out, %d malformed, %d dropped (queue full)", sum(self.counts.values()),
                 self.malformed, self.dropped)
