"""A pilot's ground station for the field rehearsal (not a cloverleaf process: system 255,
MAV_TYPE_GCS, as Mission Planner or QGroundControl would be).

    python tests/field/gcs_override.py LOG_DIR uav1 FBWA@40 GUIDED@60

Waits for the launcher's endpoints.txt in LOG_DIR, connects to the vehicle's MAVLink
port and, as the vehicle's GPS time (SYSTEM_TIME) passes each mission time, selects
that flight mode with DO_SET_MODE (what MAVProxy's `mode` command sends). Prints one
line per change and exits after the last.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from pymavlink import mavutil

M = mavutil.mavlink
MODES = {"FBWA": 5, "GUIDED": 15, "LOITER": 12, "RTL": 11}


def main(log_dir: str, vehicle: str, *changes: str) -> int:
    path = Path(log_dir) / "endpoints.txt"
    deadline = time.monotonic() + 120
    while not path.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    lines = path.read_text().splitlines()
    start = float(next(ln.split()[1] for ln in lines if ln.startswith("mission-start ")))
    conn, sysid = next((ln.split()[2], int(ln.split()[4])) for ln in lines if ln.startswith(f"mavlink {vehicle} "))
    plan = [(float(t), MODES[m]) for m, t in (c.split("@") for c in changes)]
    gcs = mavutil.mavlink_connection(conn, source_system=255, source_component=190)
    last_beat = 0.0
    while plan and time.monotonic() < deadline + 600:
        if time.monotonic() - last_beat > 1.0:
            gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            last_beat = time.monotonic()
        msg = gcs.recv_match(type="SYSTEM_TIME", blocking=True, timeout=0.2)
        if msg is None or msg.get_srcSystem() != sysid or msg.time_unix_usec == 0:
            continue
        t = msg.time_unix_usec / 1e6 - start
        if t >= plan[0][0]:
            _when, mode = plan.pop(0)
            gcs.mav.command_long_send(sysid, 1, M.MAV_CMD_DO_SET_MODE, 0, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode,
                                      0, 0, 0, 0, 0)
            print(f"t={t:.2f} s: {vehicle} -> mode {mode}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
