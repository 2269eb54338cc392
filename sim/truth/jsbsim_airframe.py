"""A vehicle flown by JSBSim, a 6-DOF flight model nobody here wrote.

The aircraft (any model in JSBSim's package data, e.g. `J3Cub`) is trimmed level at the
scenario's initial airspeed, heading and altitude, then flown at `rate_hz` under the
ArduPlane-like inner loop of `sim.truth.inner_loop`, which holds the setpoints the vehicle is
given (bank, airspeed, altitude: what a MAVLink bridge's roll stream, speed and guided
point ask for, or what a plan says when flown directly). Optionally JSBSim's atmosphere
adds Dryden turbulence (its MIL-F-8785C model).

The scenario's steady, uniform wind is carried by the frame: JSBSim flies in the air mass
and the air mass drifts over the ground (position = JSBSim's + wind × t). For a uniform
steady wind that is exact (the aircraft's dynamics depend only on its motion through the
air), and it keeps JSBSim's trim valid: its trim routine zeroes the atmosphere's wind, and
its initial conditions with a wind do not start the aircraft in trim.

What the rest of the simulator sees is the planner's state (north, east, true airspeed,
heading of the air-relative velocity) plus the full attitude and the true height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cloverleaf.kernel.extras import missing_extra
from cloverleaf.kernel.geodesy import geodetic_to_ned, ned_to_geodetic
from cloverleaf.sim.truth.inner_loop import InnerLoop6Dof, LoopGains, Sensed, Setpoints

FT = 0.3048
KT = 0.514444
TURBULENCE = {"none": 0, "light": 1, "moderate": 3, "severe": 5}  # MIL-F-8785C severity levels
_TURB_WIND_20FT_KT = {"none": 0.0, "light": 15.0, "moderate": 30.0, "severe": 45.0}


class AirframeError(ValueError):
    """The flight model could not be set up (unknown aircraft, no trim): a bad scenario,
    reported as one line by the command line (exit 2)."""


@dataclass(frozen=True)
class Attitude:
    roll_rad: float
    pitch_rad: float
    yaw_rad: float


def _jsbsim() -> Any:
    try:
        import jsbsim  # deferred: only flight-model runs need it
    except ImportError as exc:
        raise missing_extra("jsbsim", "a JSBSim airframe") from exc
    return jsbsim


def available_models() -> list[str]:
    jsbsim = _jsbsim()
    root = Path(jsbsim.get_default_root_dir()) / "aircraft"
    return sorted(p.name for p in root.iterdir() if (p / f"{p.name}.xml").exists())


class JsbsimAirframe:
    def __init__(self, model: str, home: tuple[float, float, float], x0: np.ndarray, alt_m: float,
                 wind_ne_m_s: tuple[float, float], gains: LoopGains, turbulence: str = "none",
                 rate_hz: float = 120.0, seed: int = 0) -> None:
        jsbsim = _jsbsim()
        self.home = home
        self.wind_ne = (float(wind_ne_m_s[0]), float(wind_ne_m_s[1]))
        self.dt = 1.0 / rate_hz
        jsbsim.FGJSBBase().debug_lvl = 0  # no start-up banner
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        if not fdm.load_model(model):
            raise AirframeError(f"JSBSim has no aircraft {model!r} (have {', '.join(available_models())})")
        fdm.set_dt(self.dt)
        lat, lon = ned_to_geodetic(float(x0[0]), float(x0[1]), home[0], home[1], home[2])
        fdm["ic/lat-geod-deg"], fdm["ic/long-gc-deg"] = lat, lon
        fdm["ic/h-sl-ft"] = (home[2] + alt_m) / FT
        fdm["ic/terrain-elevation-ft"] = home[2] / FT
        fdm["ic/psi-true-deg"] = math.degrees(float(x0[3]))
        fdm["ic/vt-kts"] = float(x0[2]) / KT
        fdm["ic/gamma-deg"] = 0.0
        self.elapsed_s = 0.0
        if turbulence not in TURBULENCE:
            raise AirframeError(f"turbulence must be one of {list(TURBULENCE)}, got {turbulence!r}")
        if turbulence != "none":
            fdm["atmosphere/turb-type"] = 3  # Milspec Dryden
            fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = _TURB_WIND_20FT_KT[turbulence] * KT / FT
            fdm["atmosphere/turbulence/milspec/severity"] = TURBULENCE[turbulence]
        fdm["simulation/randomseed"] = seed
        fdm.run_ic()
        fdm["propulsion/set-running"] = -1
        try:
            fdm["simulation/do_simple_trim"] = 1  # level flight at the initial airspeed
        except Exception as exc:  # JSBSim raises a bare TrimFailureException
            raise AirframeError(f"{model} does not trim level at {x0[2]:.1f} m/s, {alt_m:.0f} m: {exc}") from exc
        self.fdm = fdm
        trim = LoopGains(**{**vars(gains), "trim_throttle": float(fdm["fcs/throttle-cmd-norm"]),
                            "pitch_trim_rad": float(fdm["attitude/theta-rad"])})
        self.loop = InnerLoop6Dof(trim)
        self.loop.i_pitch = -float(fdm["fcs/elevator-cmd-norm"])  # start the elevator at its trim
        self._read()

    # -- state ----------------------------------------------------------------------
    def _read(self) -> None:
        f = self.fdm
        n, e = geodetic_to_ned(f["position/lat-geod-deg"], f["position/long-gc-deg"], self.home[0], self.home[1],
                               self.home[2])
        self.north_m = n + self.wind_ne[0] * self.elapsed_s  # the air mass's drift (see the module note)
        self.east_m = e + self.wind_ne[1] * self.elapsed_s
        self.alt_m = float(f["position/h-sl-ft"]) * FT - self.home[2]
        self.climb_m_s = -float(f["velocities/v-down-fps"]) * FT
        self.airspeed_m_s = float(f["velocities/vt-fps"]) * FT
        vn, ve = float(f["velocities/v-north-fps"]), float(f["velocities/v-east-fps"])  # through the air mass
        self.air_heading_rad = math.atan2(ve, vn)  # the planner's heading: of the air-relative velocity
        self.attitude = Attitude(float(f["attitude/phi-rad"]), float(f["attitude/theta-rad"]),
                                 float(f["attitude/psi-rad"]))

    def state(self) -> np.ndarray:
        """(north, east, true airspeed, air-relative heading), the planner's state."""
        return np.array([self.north_m, self.east_m, self.airspeed_m_s, self.air_heading_rad])

    def _sensed(self) -> Sensed:
        f = self.fdm
        return Sensed(roll_rad=float(f["attitude/phi-rad"]), pitch_rad=float(f["attitude/theta-rad"]),
                      p_rad_s=float(f["velocities/p-rad_sec"]), q_rad_s=float(f["velocities/q-rad_sec"]),
                      r_rad_s=float(f["velocities/r-rad_sec"]), beta_rad=float(f["aero/beta-rad"]),
                      airspeed_m_s=float(f["velocities/vt-fps"]) * FT,
                      alt_m=float(f["position/h-sl-ft"]) * FT - self.home[2],
                      climb_m_s=-float(f["velocities/v-down-fps"]) * FT)

    # -- flight ---------------------------------------------------------------------
    def step(self, sp: Setpoints, dt_s: float) -> None:
        """Fly `dt_s` holding the setpoints (a whole number of flight-model steps)."""
        f = self.fdm
        for _ in range(max(1, round(dt_s / self.dt))):
            out = self.loop.update(sp, self._sensed(), self.dt)
            f["fcs/aileron-cmd-norm"] = out.aileron
            f["fcs/elevator-cmd-norm"] = out.elevator
            f["fcs/rudder-cmd-norm"] = out.rudder
            f["fcs/throttle-cmd-norm"] = out.throttle
            if not f.run():
                raise AirframeError("JSBSim stopped")
            self.elapsed_s += self.dt
        self._read()
