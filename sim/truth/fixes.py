"""Where the simulator's target fixes go: the simulator is one more target source.

- "mesh" (the default): `target/<id>` fixes on the mesh from the truth — exact, at every
  state publication (each cycle in lockstep, each step in realtime), as before; or with
  `noise_m` of Gaussian position error (then no velocity: the agents' filter estimates
  it), at `rate_hz`, losing each fix with probability `dropout`, and none at all during
  `outages` (the agents then report the target lost and hold over its last estimate).
- "rover": no fixes on the mesh; each target rides a simulated MAVLink rover
  (`sim.ardupilot.rover`) for `cloverleaf target --mavlink` to read.
- "none": the simulator tells nobody where the target is (a track file, a detector or
  a real tracker does).
- "camera": only each aircraft's simulated detector does (`sim.truth.cameras`): its
  detections, at each state publication, as fixes from that aircraft.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from cloverleaf.kernel.scenario import Scenario
from cloverleaf.kernel.target_filter import UNKNOWN_VELOCITY
from cloverleaf.protocol.codec import encode
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.messages import TargetMsg
from cloverleaf.protocol.transport import Transport
from cloverleaf.sim.ardupilot.rover import MavlinkRover, RoverOptions, wall_beat
from cloverleaf.sim.truth.cameras import Cameras
from cloverleaf.sim.truth.world import World

SOURCES = ("mesh", "rover", "none", "camera")


@dataclass(frozen=True, kw_only=True)
class FixOptions:
    source: str = "mesh"
    noise_m: float = 0.0
    rate_hz: float = 0.0  # 0: with every state publication
    dropout: float = 0.0
    outages: tuple[tuple[float, float], ...] = ()  # (from, to) mission s: no fixes at all
    seed: int = 11
    rover: RoverOptions = field(default_factory=RoverOptions)
    rover_ports: tuple[int, ...] = ()  # one per target; empty: any free port


class TargetFixes:
    def __init__(self, scenario: Scenario, options: FixOptions) -> None:
        if options.source not in SOURCES:
            raise ValueError(f"target fixes must come from one of {SOURCES}, got {options.source!r}")
        self.o, self.scenario = options, scenario
        self.rng = np.random.default_rng(options.seed)
        self.next_s = 0.0
        self.published = self.dropped = 0
        self.rovers: list[MavlinkRover] = []
        if options.source == "rover":
            home = (scenario.home_lat_deg, scenario.home_lon_deg, scenario.home_alt_m)
            for i, _t in enumerate(scenario.targets):
                port = options.rover_ports[i] if options.rover_ports else 0
                ro = replace(options.rover, sysid=options.rover.sysid + i, port=port, seed=options.rover.seed + i)
                self.rovers.append(MavlinkRover(ro, home))
        self._beats = [0.0] * len(self.rovers)
        self.cameras = Cameras(scenario) if options.source == "camera" else None
        self._declared = False

    def waiting_for(self) -> list[str]:
        """Rovers nobody listens to yet (the simulator waits for them, as for its agents)."""
        return [f"a listener of rover {t.id}" for t, r in zip(self.scenario.targets, self.rovers, strict=False)
                if not r.peers]

    def announce(self) -> list[str]:
        return [f"rover {t.id} {r.connection_string} system {r.o.sysid}"
                for t, r in zip(self.scenario.targets, self.rovers, strict=False)]

    def publish(self, world: World, transport: Transport, keys: Keys, seq: int) -> int:
        """Fixes of the current truth on the mesh, if due; returns the next sequence number."""
        if self.cameras is not None:
            return self._publish_detections(transport, keys, seq)
        if self.o.source != "mesh" or world.t_s + 1e-9 < self.next_s:
            return seq
        if self.o.rate_hz > 0:
            self.next_s = world.t_s + 1.0 / self.o.rate_hz
        out = any(a <= world.t_s < b for a, b in self.o.outages)
        for spec, track in zip(world.scenario.targets, world.tracks(), strict=True):
            if out or (self.o.dropout and self.rng.random() < self.o.dropout):
                self.dropped += 1
                continue
            pos, vel, vel_sigma = track.pos_ne_m, track.vel_ne_m_s, 0.0
            if self.o.noise_m > 0:
                n, e = np.asarray(pos) + self.rng.normal(0.0, self.o.noise_m, 2)
                pos, vel, vel_sigma = (float(n), float(e)), (0.0, 0.0), UNKNOWN_VELOCITY
            seq += 1
            msg = TargetMsg(sender="sim", seq=seq, t_s=track.t_s, target=spec.id, pos_ne_m=pos, vel_ne_m_s=vel,
                            sigma_m=self.o.noise_m, vel_sigma_m_s=vel_sigma)
            transport.publish(keys.target(spec.id), encode(msg))
            self.published += 1
        return seq

    def _publish_detections(self, transport: Transport, keys: Keys, seq: int) -> int:
        """Every aircraft's detections since the last publication, each a fix from that aircraft."""
        assert self.cameras is not None
        if not self._declared:  # long before the first detection: its route is known when it comes
            for spec in self.scenario.targets:
                transport.declare_publisher(keys.target(spec.id))
            self._declared = True
        for d in self.cameras.take():
            seq += 1
            f = d.fix
            msg = TargetMsg(sender=d.vehicle, seq=seq, t_s=f.t_s, target=d.target, pos_ne_m=f.pos_ne_m,
                            vel_ne_m_s=f.vel_ne_m_s, sigma_m=f.sigma_m, vel_sigma_m_s=f.vel_sigma_m_s)
            transport.publish(keys.target(d.target), encode(msg))
            self.published += 1
        return seq

    def update(self, world: World) -> None:
        """The truth after a step (and at the start): the rovers send what is due."""
        for r, p, v in zip(self.rovers, world.target_positions(), world.target_velocities(), strict=False):
            r.update(world.t_s, p, v)

    def service(self) -> None:
        for i, r in enumerate(self.rovers):
            r.poll()
            self._beats[i] = wall_beat(r, self._beats[i])

    def counters(self) -> dict[str, object]:
        out: dict[str, object] = {"source": self.o.source, "published": self.published, "dropped": self.dropped}
        if self.rovers:
            out["rovers"] = {t.id: {"fixes_sent": r.fixes_sent, "heartbeats": dict(r.heartbeats)}
                             for t, r in zip(self.scenario.targets, self.rovers, strict=False)}
        return out

    def close(self) -> None:
        for r in self.rovers:
            r.close()
