"""The settings of each process the launcher starts (and a deployment runs by hand), each
declared once: `cloverleaf sim --config FILE` / `cloverleaf agent --config FILE` read
them as JSON (`kernel.settings`), the command line's flags are generated from them
(`cloverleaf.flags`) and override the file. `cloverleaf.process_entry` turns them into
the processes' runtime configurations.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field

from cloverleaf.agents.faults import PlanFaultSettings
from cloverleaf.kernel.clock import CLOCKS, TIME_SOURCES
from cloverleaf.kernel.settings import setting


def scheme_choices() -> tuple[str, ...]:
    from cloverleaf.coordinator import scheme_names

    return scheme_names()


def window(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"window must be A:B in seconds, got {text!r}") from None
    if b <= a:
        raise argparse.ArgumentTypeError(f"window end must be after its start, got {text!r}")
    return a, b


def floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(",") if x)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def ints(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(",") if x)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def agent_at(text: str) -> tuple[str, float]:
    agent, _, when = text.partition("@")
    try:
        return agent, float(when or 0.0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected AGENT@SECONDS, got {text!r}") from None


def reboot_at(text: str) -> tuple[str, float, float]:
    """"uav1@40:8": reboot uav1's autopilot at mission time 40 s, its GPS time gone for 8 s."""
    vehicle, _, rest = text.partition("@")
    at, _, gone = rest.partition(":")
    try:
        t, g = float(at), float(gone or 8.0)
    except ValueError:
        t = g = -1.0
    if not vehicle or not (0 <= t < math.inf and 0 <= g < math.inf):  # (nan: never due, and it blocks the rest)
        raise argparse.ArgumentTypeError(f"expected VEHICLE@SECONDS[:GPS_GONE_S], got {text!r}")
    return vehicle, t, g


REBOOT_HELP = ("reboot the vehicle's simulated autopilot at mission time S, as an in-flight watchdog reset: "
               "boot clock from 0, no GPS time for G s (default 8) (repeatable; --link mavlink)")
SIGNING_HELP = ("MAVLink 2 signing with the key in FILE (64 hex digits, or 'passphrase:TEXT' as MAVProxy's "
                "`signing setup TEXT`; mode 0600): sign everything sent, take only what is signed with it")
CLOCK_HELP = ("lockstep: the simulator waits for each cycle's plans (reproducible); "
              "realtime: wall clock x --speed, plans take effect when they arrive")
START_HELP = ("the mission's start, the team's one time base: unix seconds or ISO 8601 "
              "(2026-12-16T20:00:00Z); default: start_utc in the mission file")


@dataclass(frozen=True, kw_only=True)
class MeshSettings:
    """How a process joins the mesh (Zenoh), as given; `process_entry.mesh_options` fills
    in each process's defaults."""

    mission: str | None = setting(None, help="mission name prefixing every key (default: the scenario's name)")
    connect: tuple[str, ...] = setting((), repeat=True, metavar="ENDPOINT",
                                       help="Zenoh endpoint to connect to, e.g. tcp/10.0.0.1:7447 (repeatable)")
    listen: tuple[str, ...] = setting((), repeat=True, metavar="ENDPOINT",
                                      help="Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable)")
    zenoh_config: str | None = setting(None, metavar="FILE",
                                       help="Zenoh JSON5 configuration; the options above override it")
    mode: str | None = setting(None, choices=("peer", "client", "router"),
                               help="Zenoh mode (default depends on the process)")
    tls: str | None = setting(None, metavar="DIR",
                              help="mutual TLS with the certificates in DIR (cloverleaf certs); endpoints become "
                                   "tls/...; a router enforces per-agent access rules")
    connect_timeout_s: float | None = setting(None, flag="--connect-timeout", metavar="S",
                                              help="longest wait at start for the mesh (the router, a first peer, "
                                                   "a listen address) before exiting with status 5; meanwhile it "
                                                   "retries every 1, 2, 4 ... 10 s; default: forever for agent and "
                                                   "target, one attempt (0) for the others; 'inf': forever")


@dataclass(frozen=True, kw_only=True)
class ViewSettings:
    """A `cloverleaf view` process beside a mission (`launch`, `sim`)."""

    view: bool = setting(False, help="serve the mission to Foxglove (ws://127.0.0.1:--view-port)")
    view_port: int = setting(8765)
    view_wait_s: float = setting(0.0, flag="--view-wait", metavar="S",
                                 help="with --view: hold the mission's start up to S seconds for a Foxglove client")
    record_mcap: str | None = setting(None, metavar="FILE", help="record the mission's channels to an MCAP file")


@dataclass(frozen=True, kw_only=True)
class FixSettings:
    """The simulator as a target source."""

    target_fixes: str = setting("mesh", choices=("mesh", "rover", "none", "camera"),
                                help="mesh: target/<id> fixes from the truth; rover: each target rides a simulated "
                                     "MAVLink rover (read it with `cloverleaf target --mavlink`); none: nobody is "
                                     "told; camera: each aircraft's simulated detector ([detection] in the scenario)")
    fix_noise_m: float = setting(0.0, flag="--fix-noise", metavar="M", help="position error (1 sigma) of fixes")
    fix_rate_hz: float = setting(0.0, flag="--fix-rate", metavar="HZ",
                                 help="fixes per second (0: with every state publication; rover: 1)")
    fix_dropout: float = setting(0.0, metavar="P", help="lose each mesh fix with P")
    fix_outages: tuple[tuple[float, float], ...] = setting((), flag="--fix-outage", repeat=True, parse=window,
                                                          metavar="A:B",
                                                          help="no mesh fixes from mission time A to B s (repeatable)")
    rover_ports: tuple[int, ...] = setting((), parse=ints, metavar="P1,...", help="UDP port of each target's rover")


@dataclass(frozen=True, kw_only=True)
class SimSettings:
    """`cloverleaf sim`: truth, states, target fixes; flies the agents' plans."""

    scenario: str = setting("", positional=True, help="scenario TOML file (see scenarios/); or in --config")
    clock: str = setting("lockstep", choices=CLOCKS, help=CLOCK_HELP)
    scheme: str | None = setting(None, choices=scheme_choices, help="override the scenario's coordination scheme")
    speed: float = setting(1.0, help="realtime clock: simulated seconds per wall second")
    run_record: str | None = setting(None, metavar="FILE", help="write the run record (JSON) at the end")
    progress: bool = setting(False, help="print 'progress T' lines on stdout")
    events: bool = setting(False, help="stdout: one JSON object per line (an event: announce, ready, progress, "
                                       "not-ready), for a launcher")
    plan_timeout_s: float = setting(10.0, flag="--plan-timeout", metavar="S",
                                    help="lockstep: longest wall wait for a cycle's plans")
    ready_timeout_s: float = setting(180.0, flag="--ready-timeout", metavar="S",
                                     help="longest wait for every agent to report ready")
    no_agents: bool = setting(False, help="do not wait for agents: the vehicles fly on their own "
                                          "(e.g. for a ground station)")
    link: str = setting("direct", choices=("direct", "mavlink"),
                        help="direct: fly the agents' plans; mavlink: expose every vehicle as a MAVLink endpoint "
                             "(ports 14561, 14562, ...) and obey MAVLink commands through a simulated ArduPlane "
                             "inner loop")
    mavlink_ports: tuple[int, ...] = setting((), parse=ints, metavar="P1,P2,...",
                                             help="UDP port per vehicle (implies --link mavlink)")
    mavlink_host: str = setting("127.0.0.1", help="address the MAVLink ports bind to")
    roll_tau_s: float = setting(0.5, flag="--roll-tau", metavar="S", help="inner-loop roll time constant")
    stamping: str = setting("lockstep", choices=("lockstep", "ardupilot"),
                            help="telemetry time stamps: one per step, or each message when sent, as ArduPlane does")
    boot_s: tuple[float, ...] = setting((), parse=floats, metavar="S1,S2,...",
                                        help="each autopilot's uptime at mission start")
    signing_key: str | None = setting(None, metavar="FILE",
                                      help="--link mavlink: every simulated autopilot (and rover) signs and "
                                           "enforces signing as ArduPilot does, with the key in FILE")
    mission_start: str | None = setting(None, metavar="UTC", help=START_HELP)
    reboot: tuple[tuple[str, float, float], ...] = setting((), repeat=True, parse=reboot_at, metavar="UAV@S:G",
                                                           help=REBOOT_HELP)
    fixes: FixSettings = field(default_factory=FixSettings)
    join: tuple[tuple[str, float], ...] = setting((), repeat=True, parse=agent_at, metavar="AGENT@S",
                                                  help="an agent that joins at mission time S: not waited for at the "
                                                       "start; in lockstep the clock waits for it at S")
    event_log: str | None = setting(None, metavar="FILE", help="append one JSON record per event")
    mesh: MeshSettings = field(default_factory=MeshSettings)
    view: ViewSettings = field(default_factory=ViewSettings)


@dataclass(frozen=True, kw_only=True)
class AgentSettings:
    """`cloverleaf agent`: one aircraft's planner; needs only the scenario file and the mesh."""

    vehicle_id: str = setting("", flag="--id", metavar="ID",
                              help="vehicle id in the scenario, e.g. uav1 (required; or in --config)")
    scenario: str = setting("", positional=True, help="scenario TOML file (see scenarios/); or in --config")
    clock: str = setting("lockstep", choices=CLOCKS, help=CLOCK_HELP)
    scheme: str | None = setting(None, choices=scheme_choices, help="override the scenario's coordination scheme")
    peer_wait_s: float = setting(2.0, flag="--peer-wait", metavar="S",
                                 help="lockstep: longest wall wait for a peer's plan in one round")
    stale_after_s: float = setting(10.0, flag="--stale-after", metavar="S",
                                   help="ignore a peer plan that started more than S mission seconds ago")
    target_fixes: str = setting("mesh", choices=("mesh", "camera"),
                                help="mesh: fixes of where the target is; camera: only camera detections: start from "
                                     "the cue (or a handover), gate them, search when the estimate is too wide")
    sim_gone_s: float = setting(30.0, flag="--sim-gone", metavar="S",
                                help="the simulator seen and then gone (its alive/sim token lost): loiter, and "
                                     "exit with status 4 if it is not back within S seconds")
    faults: PlanFaultSettings = field(default_factory=PlanFaultSettings)
    event_log: str | None = setting(None, metavar="FILE", help="append one JSON record per event")
    mavlink: str | None = setting(None, metavar="CONNECTION",
                                  help="fly through an autopilot: a pymavlink connection string (udpout:HOST:PORT, "
                                       "udpin:..., tcp:HOST:PORT, /dev/ttyAMA0,921600); the state then comes from "
                                       "its telemetry")
    sysid: int | None = setting(None, metavar="N", help="--mavlink: the vehicle's system id (SYSID_THISMAV; "
                                                        "default: its place in the team, 1, 2, ...)")
    engage: bool = setting(False, help="--mavlink: select GUIDED once at start; without it the agent waits for the "
                                       "pilot to select GUIDED")
    time_source: str = setting("gps", choices=TIME_SOURCES,
                               help="--mavlink: gps: the autopilot's SYSTEM_TIME; host: this computer's clock "
                                    "(NTP/chrony/PTP)")
    tlog: str | None = setting(None, metavar="FILE", help="--mavlink: write every MAVLink message in and out to "
                                                          "FILE (.tlog)")
    signing_key: str | None = setting(None, metavar="FILE", help=f"--mavlink: {SIGNING_HELP}")
    mission_start: str | None = setting(None, metavar="UTC", help=START_HELP)
    mesh: MeshSettings = field(default_factory=MeshSettings)


@dataclass(frozen=True, kw_only=True)
class TargetSettings:
    """`cloverleaf target`: publish target/<id> fixes from one source (exactly one of
    `mavlink`, `file`, `detections`)."""

    scenario: str = setting("", positional=True, help="scenario TOML file (see scenarios/); or in --config")
    target: str | None = setting(None, help="the target's id (default: the scenario's first)")
    mavlink: str | None = setting(None, metavar="CONNECTION", help="source: a tracker or ground vehicle over MAVLink")
    file: str | None = setting(None, metavar="TRACK",
                               help="source: a track file (CSV or GeoJSON of time, lat, lon) to replay")
    detections: bool = setting(False, help="source: relay JSON detections from detection/<id> "
                                           "(schema: protocol/detection.py)")
    sysid: int = setting(10, metavar="N", help="--mavlink: the tracked system's id")
    component: int = setting(1, metavar="N", help="--mavlink: its component id")
    message: str = setting("GLOBAL_POSITION_INT", choices=("GLOBAL_POSITION_INT", "FOLLOW_TARGET"),
                           help="--mavlink: the message that carries the fix")
    time_source: str = setting("gps", choices=TIME_SOURCES, help="--mavlink: where UTC comes from")
    tlog: str | None = setting(None, metavar="FILE", help="--mavlink: write every MAVLink message to FILE (.tlog)")
    own_sysid: int | None = setting(None, metavar="N",
                                    help="--mavlink: the system id this source announces itself with (default: "
                                         "200 + the target's place in the scenario; never 255 nor the tracked one)")
    signing_key: str | None = setting(None, metavar="FILE", help=f"--mavlink: {SIGNING_HELP}")
    follow: str = setting("ticks", choices=("ticks", "utc"),
                          help="--file: replay against the simulator's lockstep ticks, or against UTC")
    sigma_m: float = setting(5.0, flag="--sigma", metavar="M", help="the fixes' position uncertainty")
    mission_start: str | None = setting(None, metavar="UTC", help=START_HELP)
    mesh: MeshSettings = field(default_factory=MeshSettings)


@dataclass(frozen=True, kw_only=True)
class ViewerSettings:
    """`cloverleaf view`: the mission, read-only, to Foxglove and/or an MCAP file."""

    scenario: str = setting("", positional=True, help="scenario TOML file (see scenarios/); or in --config")
    host: str = setting("127.0.0.1", help="where the Foxglove WebSocket server binds")
    port: int = setting(8765, help="its port (0: no live server, record only)")
    record_mcap: str | None = setting(None, metavar="FILE.mcap", help="also write every channel to an MCAP file")
    wait_client_s: float = setting(0.0, flag="--wait-client", metavar="S",
                                   help="wait up to S seconds for a Foxglove client before reporting ready "
                                        "(to watch from t=0)")
    events: bool = setting(False, help="stdout: JSON events (ready), for a launcher")
    mission_start: str | None = setting(None, metavar="UTC", help=START_HELP)
    mesh: MeshSettings = field(default_factory=MeshSettings)


GROUPS = {"mesh": "mesh (Zenoh)", "view": "live view and recording",
          "fixes": "target fixes (the simulator as a target source)",
          "faults": "fault injection (for testing the team's resilience)"}
