"""ArduPlane's flight modes, named from pymavlink's own mode table, and the leads with which
a plan is commanded: shared by the bridge (which flies an autopilot), the simulated ArduPlane
(which is one) and the simulator's direct fleet (which flies the plan the same way)."""

from __future__ import annotations

from pymavlink import mavutil

# ArduPlane's custom_mode numbers by name (MANUAL 0, CIRCLE 1, ..., GUIDED 15, ...)
MODES: dict[str, int] = {str(name): int(num) for num, name in mavutil.mode_mapping_apm.items()}
GUIDED = MODES["GUIDED"]
LOITER = MODES["LOITER"]
FBWA = MODES["FBWA"]

# The roll loop and the speed loop lag their setpoints: the plan's bank is commanded this far
# ahead of now, its airspeed this far (the bridge and the simulator's direct fleet alike).
ROLL_LEAD_S = 0.5
SPEED_LEAD_S = 1.0


def mode_name(custom_mode: int | None) -> str:
    """ArduPlane's name for a custom mode ("mode 42" for one it does not have)."""
    if custom_mode is None:
        return "unknown"
    return next((k for k, v in MODES.items() if v == custom_mode), f"mode {custom_mode}")
