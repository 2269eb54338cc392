"""`cloverleaf view` on the command line.

    cloverleaf view SCENARIO --connect tcp/HOST:7447 [--mission M] [--port 8765] [--record F.mcap]

joins the mission's mesh read-only (`cloverleaf.live_view`) and serves it to Foxglove on
ws://HOST:PORT ("Open connection" → "Foxglove WebSocket"), and/or records it to MCAP.
`launch --view` and `sim --view` start it as one more process (`cloverleaf.view_launch`).
"""

from __future__ import annotations

import argparse
from typing import Any


def add_view_parser(sub: Any, add_mesh_args: Any, add_time_arg: Any) -> None:
    view = sub.add_parser("view", help="watch a mission live in Foxglove (WebSocket) and/or record it to MCAP; "
                                       "read-only on the mesh")
    view.add_argument("scenario")
    view.add_argument("--host", default="127.0.0.1", help="where the Foxglove WebSocket server binds")
    view.add_argument("--port", type=int, default=8765, help="its port (0: no live server, record only)")
    view.add_argument("--record", metavar="FILE.mcap", help="also write every channel to an MCAP file")
    view.add_argument("--wait-client", type=float, default=0.0, metavar="S",
                      help="wait up to S seconds for a Foxglove client before reporting ready (to watch from t=0)")
    add_time_arg(view)
    add_mesh_args(view)
    view.set_defaults(func=cmd_view)


def cmd_view(args: argparse.Namespace) -> int:
    from cloverleaf.commands import _default_endpoint, _mesh, _start
    from cloverleaf.coordinator import scheme_names
    from cloverleaf.kernel.scenario import load_scenario
    from cloverleaf.live_view import ViewConfig
    from cloverleaf.processes import serve_view

    scenario = load_scenario(args.scenario, scheme_names())
    mesh = _mesh(args, scenario.name, "client", "viewer")
    if not mesh.connect and not mesh.zenoh_config:
        mesh = type(mesh)(**{**mesh.__dict__, "connect": (_default_endpoint(args),)})
    cfg = ViewConfig(mission=mesh.mission, host=args.host, port=args.port or None, record_mcap=args.record,
                     wait_client_s=args.wait_client, mission_start_unix_s=_start(args, scenario))
    return serve_view(scenario, cfg, mesh)
