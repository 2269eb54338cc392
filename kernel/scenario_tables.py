"""Parsers of the scenario file's leaf tables: each returns its typed value or raises
`ScenarioError` naming the field (see `kernel.scenario`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from cloverleaf.kernel.config import Fence, Weights
from cloverleaf.kernel.detection_model import Cue, DetectionSettings
from cloverleaf.kernel.gimbal import Gimbal
from cloverleaf.kernel.models import Camera, Limits, Surrogate
from cloverleaf.kernel.motion import constant_turn, stop_and_go, waypoints
from cloverleaf.kernel.tables import Table, non_negative, positive, within
from cloverleaf.kernel.target_filter import FilterSettings
from cloverleaf.kernel.track import TrackPath


def limits_table(t: Table) -> Limits:
    d = Limits()
    lim = Limits(
        speed_min_m_s=t.num("speed_min_m_s", d.speed_min_m_s, positive),
        speed_max_m_s=t.num("speed_max_m_s", d.speed_max_m_s, positive),
        accel_max_m_s2=t.num("accel_max_m_s2", d.accel_max_m_s2, positive),
        bank_max_rad=math.radians(t.num("bank_max_deg", math.degrees(d.bank_max_rad), within(1.0, 60.0))),
        bank_rate_max_rad_s=math.radians(t.num("bank_rate_max_deg_s", math.inf, positive)),
    )
    t.done()
    if lim.speed_max_m_s <= lim.speed_min_m_s:
        raise t.error("speed_max_m_s", f"must exceed speed_min_m_s ({lim.speed_min_m_s:g})")
    return lim


MOUNTS = ("fixed", "gimbal")
_GIMBAL_KEYS = ("tilt_max_deg", "pan_limits_deg", "rate_max_deg_s", "gsd_max_m")


def camera_table(t: Table, alt_m: float) -> tuple[Camera, Gimbal | None]:
    """The pinhole camera, and its gimbal when `mount = "gimbal"` (docs/design.md §14), of a
    vehicle flying at `alt_m`."""
    d = Camera()
    mount = t.text("mount", "fixed", MOUNTS)
    if mount == "fixed":
        given = [k for k in _GIMBAL_KEYS if k in t.data]
        if given:
            raise t.error(given[0], 'is a gimbal setting: it needs mount = "gimbal"')
    elif "pitch_deg" in t.data:
        raise t.error("pitch_deg", 'is the fixed camera\'s body pitch; a gimbal (mount = "gimbal") is stabilised')
    cam = Camera(**{name: t.num(name, getattr(d, name), positive) for name in Camera.names() if name != "pitch_rad"},
                 pitch_rad=math.radians(t.num("pitch_deg", 0.0, within(-20.0, 20.0))))
    gimbal = _gimbal(t, cam, alt_m) if mount == "gimbal" else None
    t.done()
    return cam, gimbal


def _gimbal(t: Table, cam: Camera, alt_m: float) -> Gimbal:
    d = Gimbal()
    gsd = t.num("gsd_max_m", d.gsd_max_m, positive)
    if gsd * cam.focal_px <= alt_m:  # even straight down the target is too far to resolve: it is never seen
        raise t.error("gsd_max_m", f"gives a resolution range of {gsd * cam.focal_px:.3g} m (gsd_max_m x focal_px), "
                                   f"not beyond the vehicle's altitude {alt_m:g} m: the camera would never see "
                                   f"the target, got {gsd!r}")
    t.used.add("pan_limits_deg")
    pan = t.data.get("pan_limits_deg", [math.degrees(d.pan_min_rad), math.degrees(d.pan_max_rad)])
    if not (isinstance(pan, list) and len(pan) == 2 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in pan)):
        raise t.error("pan_limits_deg", f"must be [min_deg, max_deg], two numbers, got {pan!r}")
    lo, hi = float(pan[0]), float(pan[1])
    if not -180.0 <= lo < hi <= 180.0:
        raise t.error("pan_limits_deg", f"must be -180 <= min < max <= 180, got [{lo:g}, {hi:g}]")
    return Gimbal(
        tilt_max_rad=math.radians(t.num("tilt_max_deg", math.degrees(d.tilt_max_rad), within(0.0, 90.0))),
        pan_min_rad=math.radians(lo), pan_max_rad=math.radians(hi),
        rate_max_rad_s=math.radians(t.num("rate_max_deg_s", math.degrees(d.rate_max_rad_s), within(1.0, 1000.0))),
        gsd_max_m=gsd,
    )


def weights_table(t: Table) -> Weights:
    d = Weights()
    w = Weights(
        accel=t.num("accel", d.accel, non_negative),
        bank=t.num("bank", d.bank, non_negative),
        distance=t.num("distance", d.distance, non_negative),
        distance_scale_m=t.num("distance_scale_m", d.distance_scale_m, positive),
        view=t.num("view", d.view, non_negative),
        overlap=t.num("overlap", d.overlap, non_negative),
        overlap_pair=t.num("overlap_pair", d.overlap_pair, non_negative),
    )
    t.done()
    return w


def surrogate_table(t: Table) -> Surrogate:
    d = Surrogate()
    s = Surrogate(
        max_sharpness=t.num("max_sharpness", d.max_sharpness, positive),
        clip_sharpness=t.num("clip_sharpness", d.clip_sharpness, positive),
        team_sharpness=t.num("team_sharpness", d.team_sharpness, positive),
        depth_eps_m2=t.num("depth_eps_m2", d.depth_eps_m2, positive),
        guide=t.num("guide", d.guide, non_negative),
    )
    t.done()
    return s


def fence_table(t: Table) -> Fence:
    d = Fence()
    f = Fence(radius_m=t.num("radius_m", d.radius_m, positive), alt_min_m=t.num("alt_min_m", d.alt_min_m),
              alt_max_m=t.num("alt_max_m", d.alt_max_m, positive))
    t.done()
    if f.alt_max_m <= f.alt_min_m:
        raise t.error("alt_max_m", f"must exceed alt_min_m ({f.alt_min_m:g})")
    return f


def filter_table(t: Table) -> FilterSettings:
    d = FilterSettings()
    f = FilterSettings(accel_sigma_m_s2=t.num("accel_sigma_m_s2", d.accel_sigma_m_s2, positive),
                       initial_speed_sigma_m_s=t.num("initial_speed_sigma_m_s", d.initial_speed_sigma_m_s, positive),
                       lost_after_s=t.num("lost_after_s", d.lost_after_s, positive),
                       stationary_gate_sigma=t.num("stationary_gate_sigma", d.stationary_gate_sigma, non_negative),
                       gate_sigma=t.num("gate_sigma", d.gate_sigma, non_negative),
                       restart_after_s=t.num("restart_after_s", d.restart_after_s, positive))
    t.done()
    return f


def detection_table(t: Table) -> DetectionSettings:
    d = DetectionSettings()
    unit = within(0.0, 1.0)
    s = DetectionSettings(
        frame_hz=t.num("frame_hz", d.frame_hz, within(0.1, 100.0)),
        p_detect=t.num("p_detect", d.p_detect, unit),
        pixel_sigma_px=t.num("pixel_sigma_px", d.pixel_sigma_px, non_negative),
        attitude_sigma_rad=math.radians(t.num("attitude_sigma_deg", math.degrees(d.attitude_sigma_rad),
                                              within(0.0, 10.0))),
        height_sigma_m=t.num("height_sigma_m", d.height_sigma_m, non_negative),
        position_sigma_m=t.num("position_sigma_m", d.position_sigma_m, non_negative),
        false_alarm=t.num("false_alarm", d.false_alarm, unit),
        dropout=t.num("dropout", d.dropout, unit),
        seed=t.integer("seed", d.seed, 0, 2 ** 31 - 1),
        blind=tuple((a, b) for a, b in t.points("blind", 0, "[from_s, to_s]") or []),
    )
    t.done()
    for a, b in s.blind:
        if not 0 <= a < b:
            raise t.error("blind", f"each window is [from_s, to_s] with 0 <= from_s < to_s, got [{a:g}, {b:g}]")
    return s


def cue_table(t: Table) -> Cue | None:
    """A target's `cue = { north_m, east_m, radius_m, vel_bound_m_s }`, None when not given."""
    if not t.data:
        return None
    c = Cue(north_m=t.num("north_m"), east_m=t.num("east_m"), radius_m=t.num("radius_m", check=within(1.0, 5000.0)),
            vel_bound_m_s=t.num("vel_bound_m_s", 0.0, within(0.0, 60.0)))
    t.done()
    return c


def motion_table(t: Table, spec: Any, duration_s: float) -> TrackPath | None:
    """A target's declared motion, if any: `turn_rate_deg_s` (a constant turn at its initial
    velocity), `stop_go = { go_s, stop_s }`, or `waypoints = [[n, e], ...]` with `speed_m_s`."""
    turn = t.num("turn_rate_deg_s", 0.0, within(-30.0, 30.0))
    sg = t.table("stop_go")
    pts = t.points("waypoints")
    speed = t.num("speed_m_s", 0.0, non_negative)
    n0, e0, vn, ve = spec.north_m, spec.east_m, spec.vel_north_m_s, spec.vel_east_m_s
    chosen = [name for name, on in (("turn_rate_deg_s", turn != 0.0), ("stop_go", bool(sg.data)),
                                    ("waypoints", pts is not None)) if on]
    if len(chosen) > 1:
        raise t.error(chosen[1], f"a target has one motion; {chosen[0]} is given too")
    if pts is not None:
        if speed <= 0:
            raise t.error("speed_m_s", "waypoints need a positive speed_m_s")
        return waypoints(pts, speed, duration_s)
    if speed:
        raise t.error("speed_m_s", "is only for waypoints")
    if sg.data:
        go, stop = sg.num("go_s", check=positive), sg.num("stop_s", check=positive)
        sg.done()
        return stop_and_go(n0, e0, vn, ve, go, stop, duration_s)
    if turn:
        if math.hypot(vn, ve) == 0:
            raise t.error("turn_rate_deg_s", "a turning target needs a velocity (vel_north_m_s, vel_east_m_s)")
        return constant_turn(n0, e0, vn, ve, math.radians(turn), duration_s)
    return None


def portable(data: dict[str, Any], base: Path) -> dict[str, Any]:
    """The file as parsed, with track files made absolute: a run record carries it, and
    must load again wherever the record is."""
    targets = data.get("targets")
    if not isinstance(targets, list) or not any(isinstance(t, dict) and "track_file" in t for t in targets):
        return data
    fixed = [{**t, "track_file": str((base / t["track_file"]).resolve())} if isinstance(t, dict) and
             isinstance(t.get("track_file"), str) else t for t in targets]
    return {**data, "targets": fixed}
