"""A UDP proxy between a MAVLink client and a vehicle endpoint that can drop one direction:
the client sends to `port` (udpout:127.0.0.1:PORT), the proxy forwards to the vehicle from
one socket of its own, and the vehicle's answers go back to the client's last address.
`drop_up` drops client → vehicle packets, `drop_down` vehicle → client; `up` keeps every
forwarded client packet as (unix time, GPS time, bytes) for the test to parse (`sent`);
`gps_unix_s` is the vehicle's newest SYSTEM_TIME (its GPS time, the mission's clock), 0
before one, and `gps_now()` that clock now: the newest SYSTEM_TIME carried on by the
monotonic clock, so that a host clock that jumps (the machine paused and resumed: seen in a
test run) does not move it."""

import select
import socket
import threading
import time

from pymavlink import mavutil


class UdpProxy:
    def __init__(self, vehicle_port: int, host: str = "127.0.0.1") -> None:
        self.vehicle = (host, vehicle_port)
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind((host, 0))
        self.port = self.front.getsockname()[1]
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind((host, 0))
        self.client: tuple[str, int] | None = None
        self.drop_up = threading.Event()
        self.drop_down = threading.Event()
        self.dropped_up = 0
        self.up: list[tuple[float, float, bytes]] = []
        self.gps_unix_s = 0.0
        self._gps_mono = 0.0  # the monotonic clock at the newest SYSTEM_TIME
        self.dropped: list[tuple[float, float, bytes]] = []
        self._down = mavutil.mavlink.MAVLink(None)
        self._down.robust_parsing = True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="udp-proxy")
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.front, self.back], [], [], 0.05)
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if sock is self.front:
                    self.client = addr
                    stamped = (time.time(), self.gps_now(), data)
                    if self.drop_up.is_set():
                        self.dropped_up += 1
                        self.dropped.append(stamped)
                        continue
                    self.up.append(stamped)
                    self.back.sendto(data, self.vehicle)
                else:
                    for msg in self._down.parse_buffer(data) or []:
                        if msg.get_type() == "SYSTEM_TIME" and msg.time_unix_usec:
                            self.gps_unix_s, self._gps_mono = msg.time_unix_usec / 1e6, time.monotonic()
                    if self.client is not None and not self.drop_down.is_set():
                        self.front.sendto(data, self.client)

    def gps_now(self) -> float:
        return self.gps_unix_s + (time.monotonic() - self._gps_mono) if self.gps_unix_s else 0.0

    def sent(self, kind: str, dropped: bool = False, gps: bool = False) -> list[tuple[float, object]]:
        """(unix time, message) of every forwarded (or dropped) client message of type `kind`;
        `gps`: the vehicle's GPS time at its receipt instead (`gps_now`)."""
        parser = mavutil.mavlink.MAVLink(None)
        parser.robust_parsing = True
        out = []
        for t, t_gps, data in list(self.dropped if dropped else self.up):
            for msg in parser.parse_buffer(data) or []:
                if msg.get_type() == kind:
                    out.append((t_gps if gps else t, msg))
        return out

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.front.close()
        self.back.close()
