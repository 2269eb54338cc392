"""`cloverleaf view` on the command line.

    cloverleaf view SCENARIO --connect tcp/HOST:7447 [--mission M] [--port 8765] [--record-mcap F.mcap]

joins the mission's mesh read-only (`cloverleaf.live_view`) and serves it to Foxglove on
ws://HOST:PORT ("Open connection" → "Foxglove WebSocket"), and/or records it to MCAP.
`launch --view` and `sim --view` start it as one more process (`cloverleaf.view_launch`).
"""

from __future__ import annotations

import argparse
from typing import Any

from cloverleaf.flags import add_settings, overrides
from cloverleaf.process_settings import START_HELP, MeshSettings


def add_view_parser(sub: Any) -> None:
    view = sub.add_parser("view", help="watch a mission live in Foxglove (WebSocket) and/or record it to MCAP; "
                                       "read-only on the mesh")
    view.add_argument("scenario")
    view.add_argument("--host", default="127.0.0.1", help="where the Foxglove WebSocket server binds")
    view.add_argument("--port", type=int, default=8765, help="its port (0: no live server, record only)")
    view.add_argument("--record-mcap", metavar="FILE.mcap", help="also write every channel to an MCAP file")
    view.add_argument("--wait-client", type=float, default=0.0, metavar="S",
                      help="wait up to S seconds for a Foxglove client before reporting ready (to watch from t=0)")
    view.add_argument("--events", action="store_true", help="stdout: JSON events (ready), for a launcher")
    view.add_argument("--mission-start", metavar="UTC", help=START_HELP)
    add_settings(view, MeshSettings, "mesh__", title="mesh (Zenoh)")
    view.set_defaults(func=cmd_view)


def cmd_view(args: argparse.Namespace) -> int:
    from cloverleaf.child_events import Reporter
    from cloverleaf.live_view import ViewConfig
    from cloverleaf.process_entry import mesh_options, mission_start, scenario_of
    from cloverleaf.processes import serve_view

    scenario = scenario_of(args.scenario, None)
    mesh = mesh_options(overrides(MeshSettings, args, prefix="mesh__"), scenario.name, "client", "viewer")
    cfg = ViewConfig(mission=mesh.mission, host=args.host, port=args.port or None, record_mcap=args.record_mcap,
                     wait_client_s=args.wait_client, mission_start_unix_s=mission_start(args.mission_start, scenario))
    return serve_view(scenario, cfg, mesh, Reporter(args.events))
