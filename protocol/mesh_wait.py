"""Waiting for the mesh: a process that starts before its network (a companion computer
booting before its radio link, a router not up yet) tries again with back-off — 1, 2,
4, 8 s, then every 10 s — says once per try what it is waiting for and why, and starts
when the network appears, or gives up after its timeout with one line.

Why not Zenoh's own `connect/retry`: in client mode `zenoh.open` either fails at once or,
with `connect/timeout_ms`, blocks inside Rust for the whole wait, where a Python signal
handler cannot run (Ctrl-C would wait for it), and it tells nobody why. So the loop is
here, and for tcp/tls endpoints a plain TCP probe first (interruptible, bounded) finds
the reason ("connection refused", "no route to host", "timed out") — an attempt at an
address that drops packets would otherwise block in `zenoh.open` for its 10 s open
timeout. In peer mode `zenoh.open` returns at once and Zenoh keeps connecting in the
background; the wait is then for the first peer or router to appear.
"""

from __future__ import annotations

import errno
import logging
import math
import re
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

log = logging.getLogger(__name__)

T = TypeVar("T")

EXIT_UNREACHABLE = 5  # the process's exit status when the mesh was not reachable within its timeout


class MeshUnreachable(Exception):
    """The mesh was not reachable within the process's --connect-timeout (exit status 5)."""


@dataclass(frozen=True, kw_only=True)
class MeshWait:
    """How long a process waits for its mesh at start, and how it says so."""

    who: str  # the process's name in its log lines: "uav1", "source-tgt1"
    timeout_s: float = math.inf  # 0: one attempt
    first_s: float = 1.0
    cap_s: float = 10.0
    probe_s: float = 3.0  # longest TCP probe of one endpoint (an address that drops packets)


@dataclass(frozen=True)
class Failure:
    """One failed attempt: what is missing ("no Zenoh router at tcp/…") and why."""

    what: str
    reason: str


def backoff_s(attempt: int, first_s: float = 1.0, cap_s: float = 10.0) -> float:
    """The wait after the `attempt`-th failure (0-based): first_s doubling, capped."""
    return min(cap_s, first_s * 2.0 ** min(attempt, 30))


def tcp_address(endpoint: str) -> tuple[str, int] | None:
    """(host, port) of a TCP-carried Zenoh endpoint (tcp/, tls/, ws/), else None:
    `tls/10.0.0.1:7447?prio=1#iface=eth0` -> ("10.0.0.1", 7447), `tcp/[::1]:7447` -> ("::1", 7447)."""
    proto, sep, rest = endpoint.partition("/")
    if not sep or proto not in ("tcp", "tls", "ws"):
        return None
    host, sep, port = re.split(r"[?#]", rest, maxsplit=1)[0].rpartition(":")
    if not sep or not port.isdigit() or not host:
        return None
    return host.strip("[]"), int(port)


IP_PROTOCOLS = ("tcp", "tls", "udp", "quic", "ws")
OTHER_PROTOCOLS = ("unixsock-stream", "unixpipe", "serial", "vsock")


def endpoint_problem(endpoint: str) -> str | None:
    """What is wrong with an endpoint's form, or None. Zenoh takes `tcp/foo` or
    `tcp/10.0.0.1` and only fails to connect, which a waiting process would retry forever."""
    proto, sep, rest = endpoint.partition("/")
    if not sep or proto not in IP_PROTOCOLS + OTHER_PROTOCOLS:
        return f"endpoint {endpoint!r}: expected PROTOCOL/ADDRESS with PROTOCOL one of {', '.join(IP_PROTOCOLS)}, ..."
    address = re.split(r"[?#]", rest, maxsplit=1)[0]
    host, colon, port = address.rpartition(":")
    if proto in IP_PROTOCOLS and (not colon or not host or not port.isdigit() or not 0 <= int(port) < 65536):
        return f"endpoint {endpoint!r}: expected {proto}/HOST:PORT"
    return None


def probe(endpoint: str, timeout_s: float) -> str | None:
    """Why a TCP connection to `endpoint` fails ("connection refused", …), or None: it was
    accepted, or the endpoint is not TCP-carried (nothing to tell before Zenoh tries)."""
    addr = tcp_address(endpoint)
    if addr is None:
        return None
    try:
        with socket.create_connection(addr, timeout=max(timeout_s, 0.05)):
            return None
    except TimeoutError:
        return f"no answer within {timeout_s:.2g} s"
    except socket.gaierror as exc:
        return f"cannot resolve {addr[0]}: {exc.strerror}"
    except OSError as exc:
        return (exc.strerror or errno.errorcode.get(exc.errno or 0, str(exc))).lower()


def short_error(text: str) -> str:
    """A Zenoh error without its Rust source locations."""
    return re.sub(r"\s+at /\S+?\.rs:\d+\.?", "", text).strip().rstrip(".!")


def listen_failure(text: str) -> Failure | None:
    """`zenoh.open`'s error when it could not listen (an address not yet assigned, a port
    in use): "Can not create a new TCP listener bound to tcp/…: […: Cannot assign
    requested address (os error 99) …]"."""
    m = re.search(r"listener bound to (\S+?):? \[", text)
    if m is None:
        return None
    why = re.search(r":\s*([^:\[\]]+?) \(os error \d+\)", text)
    return Failure(f"cannot listen on {m.group(1)}", why.group(1).lower() if why else short_error(text))


def wait_for(attempt: Callable[[float], T | Failure], w: MeshWait, stop: threading.Event,
             started: float | None = None) -> T | None:
    """`attempt(seconds left)` until it gives a value; after each failure one log line and
    the next back-off; None if `stop` is set meanwhile; MeshUnreachable once `w.timeout_s`
    (from `started`, monotonic) is spent."""
    start = time.monotonic() if started is None else started
    tries = 0
    while not stop.is_set():
        got = attempt(w.timeout_s - (time.monotonic() - start))
        if not isinstance(got, Failure):
            if tries:
                log.info("%s: the mesh is reachable after %.0f s (%d attempts)", w.who, time.monotonic() - start,
                         tries + 1)
            return got
        spent = time.monotonic() - start
        if spent >= w.timeout_s:
            after = f"after {spent:.0f} s" if w.timeout_s > 0 else "at once"
            raise MeshUnreachable(f"{w.who}: {got.what} ({got.reason}); gave up {after} "
                                  f"(--connect-timeout {w.timeout_s:g})")
        pause = min(backoff_s(tries, w.first_s, w.cap_s), w.timeout_s - spent)
        every = f"every {pause:.2g} s" if pause >= w.cap_s else f"in {pause:.2g} s"
        log.warning("%s: %s yet (%s); retrying %s", w.who, got.what, got.reason, every)
        tries += 1
        stop.wait(pause)
    return None
