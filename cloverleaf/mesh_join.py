"""A process joining its mesh: the wait for the network (`protocol.mesh_wait`) with
SIGINT/SIGTERM ending it at once — nothing is open yet, so the process just ends
(status 0, as a signal during the mission ends it)."""

from __future__ import annotations

import logging
import signal
import threading
from typing import Any

from cloverleaf.protocol.mesh_wait import MeshWait
from cloverleaf.protocol.zenoh_transport import ZenohSettings, ZenohTransport

log = logging.getLogger(__name__)


def join_mesh(settings: ZenohSettings, w: MeshWait) -> ZenohTransport | None:
    """The process's Zenoh session once its network is there; None if it was told to stop
    meanwhile. Raises MeshUnreachable after `w.timeout_s`."""
    stop = threading.Event()
    before: dict[signal.Signals, Any] = {}
    if threading.current_thread() is threading.main_thread():  # handlers can only be set there

        def handler(signum: int, _frame: object) -> None:
            log.info("%s: received %s while waiting for the mesh", w.who, signal.Signals(signum).name)
            stop.set()

        for sig in (signal.SIGINT, signal.SIGTERM):
            before[sig] = signal.signal(sig, handler)
    try:
        transport = ZenohTransport.waiting(settings, w, stop)
    finally:
        for sig, old in before.items():
            signal.signal(sig, old)
    if transport is None:
        log.warning("%s: stopped before the mesh was reachable", w.who)
    return transport
