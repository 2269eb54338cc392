"""Zenoh sessions: the only module that imports zenoh.

Defaults suit a laptop: peer mode, multicast scouting off, loopback endpoints given
explicitly, so nothing outside the machine is touched. For several hosts pass
`connect`/`listen` endpoints (e.g. tcp/10.0.0.5:7447) or a Zenoh JSON5 config file,
whose settings the explicit options then override. Always `close()` a session: an
unclosed one keeps the process from exiting.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from cloverleaf.protocol.mesh_wait import (
    Failure,
    MeshWait,
    endpoint_problem,
    listen_failure,
    probe,
    short_error,
    wait_for,
)
from cloverleaf.protocol.transport import Callback, LivelinessCallback
from cloverleaf.protocol.zenoh_acl import mission_acl as mission_acl  # its home before; callers import it here

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class ZenohSettings:
    mode: str = "peer"  # "peer", "client" or "router"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: str | None = None
    multicast_scouting: bool = False
    lease_ms: int | None = None
    tls_dir: str | None = None  # from `cloverleaf certs`: ca.pem, NAME.pem, NAME-key.pem
    tls_name: str | None = None  # whose certificate this process presents
    acl: dict[str, Any] | None = None  # a Zenoh access_control block (routers)
    mode_given: bool = True  # False: `mode` is only this process's default (a config file may set it)
    extra: dict[str, str] = field(default_factory=dict)  # json5 path -> json5 value


ZENOH_LEASE_MS = "10000"  # Zenoh's own default lease, as `Config.get_json` reports it
CLOSE_TIMEOUT_S = 3.0  # longest wait for a session to close (see ZenohTransport.close)
KEEP_ALIVES = 8  # keep-alives sent per lease: a peer is gone only after missing this many in a row


def build_config(s: ZenohSettings) -> zenoh.Config:
    if s.config_file:
        path = Path(s.config_file)
        if not path.exists():
            raise FileNotFoundError(f"zenoh config file {path} does not exist")
        cfg = zenoh.Config.from_file(str(path))
    else:
        cfg = zenoh.Config()
    # With a config file, cloverleaf's defaults fill in only what the file leaves unset;
    # options given on the command line override both.
    def unset(key: str) -> bool:
        return not s.config_file or cfg.get_json(key) in ("null", "")

    if s.mode_given or unset("mode"):
        cfg.insert_json5("mode", json.dumps(s.mode))
    if s.multicast_scouting or unset("scouting/multicast/enabled"):
        cfg.insert_json5("scouting/multicast/enabled", json.dumps(s.multicast_scouting))
    if s.connect:
        cfg.insert_json5("connect/endpoints", json.dumps(list(s.connect)))
    if s.listen:
        cfg.insert_json5("listen/endpoints", json.dumps(list(s.listen)))
    elif not s.config_file and s.mode != "client":
        # never listen on every interface unless asked to
        cfg.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"]))
    # (Zenoh reports its own 10 s lease for a file that does not set one)
    if s.lease_ms is not None and (not s.config_file or cfg.get_json("transport/link/tx/lease") == ZENOH_LEASE_MS):
        cfg.insert_json5("transport/link/tx/lease", str(int(s.lease_ms)))
        cfg.insert_json5("transport/link/tx/keep_alive", str(KEEP_ALIVES))
        cfg.insert_json5("transport/link/tx/keep_alive", "4")
    if s.tls_dir:
        d = Path(s.tls_dir)
        name = s.tls_name or ""
        for f in (d / "ca.pem", d / f"{name}.pem", d / f"{name}-key.pem"):
            if not f.exists():
                raise FileNotFoundError(f"TLS: {f} is missing (make it with `cloverleaf certs`)")
        tls = {
            "root_ca_certificate": str(d / "ca.pem"),
            "enable_mtls": True,
            "listen_private_key": str(d / f"{name}-key.pem"),
            "listen_certificate": str(d / f"{name}.pem"),
            "connect_private_key": str(d / f"{name}-key.pem"),
            "connect_certificate": str(d / f"{name}.pem"),
        }
        cfg.insert_json5("transport/link/tls", json.dumps(tls))
    if s.acl is not None:
        cfg.insert_json5("access_control", json.dumps(s.acl))
    for key, value in s.extra.items():
        cfg.insert_json5(key, value)
    return cfg


def _connect_endpoints(s: ZenohSettings, cfg: zenoh.Config) -> list[str]:
    if s.connect:
        return list(s.connect)
    found = json.loads(cfg.get_json("connect/endpoints") or "[]")  # a file's list (or a per-mode table)
    return [e for e in found if isinstance(e, str)] if isinstance(found, list) else []


def _try_open(s: ZenohSettings, probe_s: float) -> zenoh.Session | Failure:
    cfg = build_config(s)  # afresh: a Config is consumed by zenoh.open
    endpoints = _connect_endpoints(s, cfg)
    role = "router" if s.mode == "client" else "peer or router"
    if s.mode == "client" and endpoints:  # no Zenoh attempt where TCP already fails (see mesh_wait)
        reasons = [probe(ep, probe_s) for ep in endpoints]
        if all(r is not None for r in reasons):
            return Failure(f"no Zenoh {role} at {', '.join(endpoints)}", "; ".join(dict.fromkeys(map(str, reasons))))
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        text = str(exc)
        return listen_failure(text) or Failure(f"no Zenoh session with the {role} at {', '.join(endpoints)}",
                                               short_error(text))


def _first_contact(session: zenoh.Session, s: ZenohSettings, probe_s: float) -> bool | Failure:
    """A peer's session opens at once and Zenoh keeps connecting in the background: one
    peer or router connected is the mesh having appeared."""
    deadline = time.monotonic() + 1.0  # a link being set up right now is not worth a line
    while not (list(session.info.peers_zid()) or list(session.info.routers_zid())):
        if time.monotonic() > deadline:
            break
        time.sleep(0.05)
    else:
        return True
    endpoints = list(s.connect)
    reasons = [r for r in (probe(ep, probe_s) for ep in endpoints) if r is not None]
    return Failure(f"no Zenoh peer or router at {', '.join(endpoints)}",
                   "; ".join(dict.fromkeys(reasons)) or "no Zenoh session yet")


def open_session(s: ZenohSettings, w: MeshWait, stop: threading.Event) -> zenoh.Session | None:
    """A session once the mesh is reachable (`mesh_wait`): its listen endpoints bound and
    its router (client) or, given time, a first peer (peer, with connect endpoints)
    connected. None if `stop` was set meanwhile; MeshUnreachable after `w.timeout_s`."""
    started = time.monotonic()
    for ep in s.connect + s.listen:  # a wrong form is a mistake to report, not a network to wait for
        problem = endpoint_problem(ep)
        if problem:
            raise ValueError(problem)
    try:
        build_config(s)
    except zenoh.ZError as exc:
        raise ValueError(f"zenoh configuration: {short_error(str(exc))}") from None

    def probe_s(left_s: float) -> float:  # a probe outlasts the timeout by 1 s at most
        return max(1.0, min(w.probe_s, left_s))

    session = wait_for(lambda left: _try_open(s, probe_s(left)), w, stop, started)
    if session is None or s.mode != "peer" or not s.connect or w.timeout_s == 0:
        return session  # (one attempt: a peer's links are Zenoh's background work, as ever)
    try:
        if wait_for(lambda left: _first_contact(session, s, probe_s(left)), w, stop, started) is None:
            session.close()  # type: ignore[no-untyped-call]
            return None
    except BaseException:
        session.close()  # type: ignore[no-untyped-call]
        raise
    return session


class ZenohTransport:
    """One Zenoh session with cached publishers; implements `protocol.transport.Transport`.
    `ZenohTransport(settings)` opens it at once (a failure raises `zenoh.ZError`);
    `ZenohTransport.waiting` waits for the network first."""

    def __init__(self, settings: ZenohSettings, session: zenoh.Session | None = None) -> None:
        self.settings = settings
        self._session = session if session is not None else zenoh.open(build_config(settings))
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._subs: list[object] = []
        self._tokens: list[object] = []
        self._closed = False

    @classmethod
    def waiting(cls, settings: ZenohSettings, w: MeshWait, stop: threading.Event) -> ZenohTransport | None:
        session = open_session(settings, w, stop)
        return None if session is None else cls(settings, session)

    @property
    def zid(self) -> str:
        return str(self._session.info.zid())

    def declare_publisher(self, key: str) -> Any:
        pub = self._pubs.get(key)
        if pub is None:
            # Block rather than drop under congestion: a lost plan costs coverage.
            pub = self._session.declare_publisher(
                key, congestion_control=zenoh.CongestionControl.BLOCK, express=True
            )
            self._pubs[key] = pub
        return pub

    def publish(self, key: str, payload: bytes) -> None:
        self.declare_publisher(key).put(payload)

    def subscribe(self, key_expr: str, callback: Callback) -> None:
        def handler(sample: zenoh.Sample) -> None:
            callback(str(sample.key_expr), sample.payload.to_bytes())

        self._subs.append(self._session.declare_subscriber(key_expr, handler))

    def declare_token(self, key: str) -> None:
        self._tokens.append(self._session.liveliness().declare_token(key))

    def watch_liveliness(self, key_expr: str, callback: LivelinessCallback) -> None:
        def handler(sample: zenoh.Sample) -> None:
            callback(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

        self._subs.append(self._session.liveliness().declare_subscriber(key_expr, handler, history=True))

    def serve(self, key: str, reply: Callable[[], bytes | None]) -> None:
        def handler(query: zenoh.Query) -> None:
            data = reply()
            if data is not None:
                query.reply(key, data)

        self._subs.append(self._session.declare_queryable(key, handler))

    def query(self, key_expr: str, timeout_s: float) -> list[tuple[str, bytes]]:
        out = []
        for rep in self._session.get(key_expr, timeout=timeout_s):
            if rep.ok is not None:
                out.append((str(rep.ok.key_expr), rep.ok.payload.to_bytes()))
        return out

    def close(self, timeout_s: float = CLOSE_TIMEOUT_S) -> None:
        """Close the session, waiting at most `timeout_s`: over a link that went dead less
        than a lease ago Zenoh's close waits 10 s for its tasks, which would hold up a
        Ctrl-C; past the bound it finishes in the background while the process ends."""
        if self._closed:
            return
        self._closed = True

        def close() -> None:
            try:
                self._session.close()  # type: ignore[no-untyped-call]
            except Exception as exc:  # closing twice or after a crash must not mask the cause
                log.debug("closing zenoh session: %s", exc)

        closer = threading.Thread(target=close, name="zenoh-close", daemon=True)
        closer.start()
        closer.join(timeout_s)
        if closer.is_alive():
            log.warning("the Zenoh session did not close within %g s (is the network gone?); not waiting for it",
                        timeout_s)
