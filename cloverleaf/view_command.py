"""`cloverleaf view` on the command line.

    cloverleaf view SCENARIO --connect tcp/HOST:7447 [--mission M] [--port 8765] [--record-mcap F.mcap]

joins the mission's mesh read-only (`cloverleaf.live_view`) and serves it to Foxglove on
ws://HOST:PORT ("Open connection" → "Foxglove WebSocket"), and/or records it to MCAP.
`launch --view` and `sim --view` start it as one more process (`cloverleaf.view_launch`).
Its settings are `process_settings.ViewerSettings`.
"""

from __future__ import annotations

import argparse
from typing import Any

from cloverleaf.flags import add_settings, settings_from_args
from cloverleaf.process_settings import GROUPS, ViewerSettings


def add_view_parser(sub: Any) -> None:
    view = sub.add_parser("view", help="watch a mission live in Foxglove (WebSocket) and/or record it to MCAP; "
                                       "read-only on the mesh")
    view.add_argument("--config", metavar="FILE", help="the viewer's settings as JSON; flags override it")
    add_settings(view, ViewerSettings, groups=GROUPS)
    view.set_defaults(func=cmd_view)


def cmd_view(args: argparse.Namespace) -> int:
    from cloverleaf.process_entry import run_view

    return int(run_view(settings_from_args(ViewerSettings, args)))
