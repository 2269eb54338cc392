"""The agent process's one typed configuration (built by the CLI from the mission file
and its flags)."""

from __future__ import annotations

from dataclasses import dataclass, field

from cloverleaf.agents.faults import PlanFaultSettings
from cloverleaf.agents.link import LinkContext
from cloverleaf.kernel.config import Fence, PlannerConfig
from cloverleaf.kernel.search import SearchSettings, TargetStart
from cloverleaf.kernel.target_filter import FilterSettings
from cloverleaf.protocol.door import Bounds
from cloverleaf.protocol.mavlink.modes import ROLL_LEAD_S, SPEED_LEAD_S


@dataclass(frozen=True, kw_only=True)
class AgentConfig:
    vehicle_id: str
    mission: str
    team: tuple[str, ...]  # every vehicle, in priority order
    planner: PlannerConfig
    replan_s: float = 2.0
    scheme: str = "sequential"
    consensus_rounds: int = 2
    clock: str = "lockstep"
    peer_wait_s: float = 2.0  # lockstep: longest wall wait for a peer's plan in one round
    stale_after_s: float = 10.0  # a peer plan that started longer ago than this is ignored
    queue_size: int = 10000
    faults: PlanFaultSettings = field(default_factory=PlanFaultSettings)  # fault injection on received plans
    event_log: str | None = None
    targets: tuple[str, ...] = ("tgt1",)  # the mission's target ids; fixes for others are ignored
    estimation: FilterSettings = field(default_factory=FilterSettings)
    # camera detections only: what is known of each target at the start, and how to search
    # for it (None: fixes of where the target is, planned on as they are)
    target_starts: tuple[TargetStart, ...] = ()
    search: SearchSettings | None = None
    # lockstep: a state stamped this near the tick is carried to it (telemetry is stamped when
    # sent, a few ms after the step); under half a step, so the previous step never counts
    state_tolerance_s: float = 0.05
    # what a message of this mission can plausibly say (protocol.door); None: no door
    bounds: Bounds | None = None
    # the simulator (the state source) gone, its alive/sim token lost: loiter, and exit after this
    sim_gone_timeout_s: float = 30.0

    @property
    def position(self) -> int:
        return self.team.index(self.vehicle_id)


MISSION_START_NEEDED = ("the mavlink link needs the mission's start time (--mission-start, or start_utc in the "
                        "mission file): mission time is UTC less the start, the same for the whole team")


@dataclass(frozen=True, kw_only=True)
class BridgeConfig:
    connection: str
    vehicle_id: str
    home_lat_deg: float
    home_lon_deg: float
    alt_m: float  # altitude above home to hold
    mission_start_unix_s: float
    sysid: int = 1  # the vehicle's system id (its SYSID_THISMAV); the bridge uses it too
    autopilot_component: int = 1
    engage: bool = False  # select GUIDED once at start; otherwise wait for the pilot to
    time_source: str = "gps"  # "gps": SYSTEM_TIME; "host": this computer's (NTP-disciplined) clock
    fence: Fence = field(default_factory=Fence)
    tlog: str | None = None
    signing_key: str | None = None  # sign with the key in this file (protocol.mavlink.signing)
    telemetry_hz: float = 10.0
    roll_lead_s: float = ROLL_LEAD_S  # command the plan's bank this far ahead: the roll loop lags
    speed_lead_s: float = SPEED_LEAD_S
    heartbeat_timeout_s: float = 30.0
    speed_min_m_s: float = 11.176  # the plan's cubic may overshoot its node bounds a little
    speed_max_m_s: float = 26.822
    # confirmed commands (agents.mavlink_commands): a command unanswered after ack_timeout_s is
    # counted; one unanswered for deaf_after_s, with none answered since (two commands at least),
    # is an autopilot not hearing us
    ack_timeout_s: float = 1.5
    deaf_after_s: float = 2.0
    param_refresh_s: float = 10.0  # read the limit parameters again this often (a lost PARAM_VALUE)

    @staticmethod
    def for_link(ctx: LinkContext, connection: str, mission_start_unix_s: float) -> BridgeConfig:
        return BridgeConfig(connection=connection, vehicle_id=ctx.vehicle_id, home_lat_deg=ctx.home_lat_deg,
                            home_lon_deg=ctx.home_lon_deg, alt_m=ctx.alt_m, mission_start_unix_s=mission_start_unix_s,
                            sysid=ctx.sysid, engage=ctx.engage, time_source=ctx.time_source, fence=ctx.fence,
                            tlog=ctx.tlog, signing_key=ctx.signing_key, speed_min_m_s=ctx.limits.speed_min_m_s,
                            speed_max_m_s=ctx.limits.speed_max_m_s)
