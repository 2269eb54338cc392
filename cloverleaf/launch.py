"""`cloverleaf launch`: the simulator and one agent process per vehicle, on this machine.

The simulator runs as the Zenoh router on a free loopback port; every agent connects to
it. The launcher shows the simulator's progress, and in every case — success, a failed
child, Ctrl-C or SIGTERM — stops every child (SIGTERM, then SIGKILL after a grace
period) before it returns. Afterwards it summarises the simulator's run record exactly
as `cloverleaf run` does.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cloverleaf.coordinator import make_scheme, scheme_names
from cloverleaf.kernel.eventlog import last_record
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.kernel.tables import NAME_RE, NAME_RULE, ScenarioError
from cloverleaf.processes import PARENT_ENV
from cloverleaf.view_launch import start_view, view_command

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Fault:
    kind: str  # "kill", "freeze" or "join"
    agent: str
    t_s: float

    @staticmethod
    def parse(kind: str, text: str) -> Fault:
        agent, sep, when = text.partition("@")
        try:
            t = float(when)
        except ValueError:
            t = -1.0
        if not sep or not agent or t < 0:
            raise ScenarioError(f"--{kind}: expected AGENT@SECONDS, got {text!r}")
        return Fault(kind, agent, t)


@dataclass(frozen=True, kw_only=True)
class LaunchConfig:
    scenario: str
    scheme: str | None = None
    clock: str = "lockstep"
    speed: float = 1.0
    log_level: str = "warning"
    timeout_s: float | None = None  # whole-mission wall limit (default: generous)
    quiet: bool = False
    grace_s: float = 5.0
    link: str = "direct"
    faults: tuple[Fault, ...] = ()
    plan_loss: float = 0.0
    plan_delay_s: float = 0.0
    log_dir: str | None = None
    tls_dir: str | None = None
    field: bool = False  # field rehearsal: ArduPlane-like telemetry, a MAVLink rover as the target source, UTC
    target_file: str | None = None  # fixes from `cloverleaf target --file` instead of the simulator
    view: bool = False  # serve the mission to Foxglove (a `cloverleaf view` process)
    view_port: int = 8765
    view_wait_s: float = 0.0  # hold the mission's start this long for a Foxglove client
    record_mcap: str | None = None


class LaunchError(RuntimeError):
    pass


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop_all(procs: list[subprocess.Popen[Any]], grace_s: float) -> None:
    for p in procs:
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                p.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for p in procs:
        try:
            p.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            log.warning("pid %d did not stop within %.0f s: killing it", p.pid, grace_s)
            p.kill()
            p.wait()


def launch(cfg: LaunchConfig, record_path: str | None = None) -> tuple[Any, dict[str, Any]]:
    """Run the mission; returns (RunRecord, failures) where failures names any child that
    exited badly. Raises LaunchError if no record could be produced."""
    from cloverleaf.sim.reporting.record import load_record

    scenario = load_scenario(cfg.scenario, scheme_names())  # a bad file stops us before any process starts
    if cfg.scheme:
        scenario = scenario.with_scheme(cfg.scheme, scheme_names())
    scheme = scenario.planner.scheme
    if not make_scheme(scheme).distributed:
        raise LaunchError(f"the {scheme} scheme needs every aircraft in one process: "
                          f"use `cloverleaf run --scheme {scheme}`")
    ids = [v.id for v in scenario.vehicles]
    for f in cfg.faults:
        if f.agent not in ids:
            raise ScenarioError(f"--{f.kind} {f.agent}@{f.t_s:g}: no vehicle {f.agent!r} in {scenario.name} ({ids})")
    late = {f.agent: f.t_s for f in cfg.faults if f.kind == "join"}
    endpoint = f"{'tls' if cfg.tls_dir else 'tcp'}/127.0.0.1:{free_port()}"
    if cfg.tls_dir and not (Path(cfg.tls_dir) / "names.json").exists():
        from cloverleaf.certs import make_mission_certs

        sources = [f"source-{t.id}" for t in scenario.targets] if cfg.field or cfg.target_file else []
        viewers = ["viewer"] if cfg.view or cfg.record_mcap else []  # subscribe-only (protocol.zenoh_transport)
        make_mission_certs(cfg.tls_dir, ["sim", "router", *ids, *sources, *viewers])
    mission = f"{scenario.name}-{os.getpid()}"
    if not NAME_RE.match(mission):
        raise ScenarioError(f"{cfg.scenario}: name {scenario.name!r} cannot name a mission: must be {NAME_RULE}")
    workdir = Path(tempfile.mkdtemp(prefix="cloverleaf-launch-"))
    logs = Path(cfg.log_dir) if cfg.log_dir else workdir
    logs.mkdir(parents=True, exist_ok=True)
    record_file = Path(record_path) if record_path else workdir / "record.json"
    base = [sys.executable, "-m", "cloverleaf.cli", "--log-level", cfg.log_level]
    common = ["--mission", mission, "--clock", cfg.clock, "--scheme", scheme]
    if cfg.tls_dir:
        common += ["--tls", str(cfg.tls_dir)]
    sim_cmd = [*base, "sim", cfg.scenario, *common, "--listen", endpoint, "--speed", str(cfg.speed),
               "--record", str(record_file), "--progress", "--event-log", str(logs / "sim.jsonl")]
    for a, t in sorted(late.items()):
        sim_cmd += ["--late", f"{a}@{t:g}"]
    mavlink = cfg.link == "mavlink" or cfg.field
    udp_ports = [free_port(socket.SOCK_DGRAM) for _ in scenario.vehicles] if mavlink else []
    if udp_ports:
        sim_cmd += ["--mavlink-ports", ",".join(map(str, udp_ports))]
    start = float(int(time.time()))  # the team's one time base, set once here for every process
    common += ["--mission-start", f"{start:.0f}"]
    sim_cmd += ["--mission-start", f"{start:.0f}"]
    rover_port = free_port(socket.SOCK_DGRAM) if cfg.field else 0
    if cfg.field:  # autopilots powered up 40 s apart, stamping as ArduPlane does; the target on a rover
        boots = ",".join(f"{60 + 40 * (len(ids) - 1 - i):g}" for i in range(len(ids)))
        sim_cmd += ["--stamping", "ardupilot", "--boot-s", boots, "--target-fixes", "rover",
                    "--rover-ports", str(rover_port)]
    elif cfg.target_file:
        sim_cmd += ["--target-fixes", "none"]
    env = {**os.environ, PARENT_ENV: str(os.getpid())}
    procs: list[subprocess.Popen[Any]] = []
    names: dict[int, str] = {}
    interrupted = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        interrupted.set()
        raise KeyboardInterrupt

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    failures: dict[str, Any] = {}
    bar = None
    try:
        sim = subprocess.Popen(sim_cmd, stdout=subprocess.PIPE, text=True, env=env)
        procs.append(sim)
        names[sim.pid] = "sim"
        line = ""
        deadline = time.monotonic() + 60.0
        announced = []  # how to reach the mission (mesh, MAVLink endpoints, rovers): logs/endpoints.txt
        while "ready" not in line:
            line = sim.stdout.readline() if sim.stdout else ""
            if not line and sim.poll() is not None:
                raise LaunchError(f"simulator exited with code {sim.returncode} before it was ready")
            if time.monotonic() > deadline:
                raise LaunchError("simulator did not become ready within 60 s")
            if line.strip() and "ready" not in line:
                announced.append(line.strip())
                log.info("%s", line.strip())
        (logs / "endpoints.txt").write_text("\n".join(announced) + "\n")
        view_cmd = view_command(base, cfg.scenario, mission, endpoint, start, view=cfg.view, port=cfg.view_port,
                                wait_s=cfg.view_wait_s, record=cfg.record_mcap, tls=cfg.tls_dir)
        if view_cmd:  # before the agents: the viewer sees the mission from its first message
            viewer = start_view(view_cmd, env, 60.0 + cfg.view_wait_s)
            procs.append(viewer)
            names[viewer.pid] = "viewer"
        agent_cmds = {}
        for i, v in enumerate(scenario.vehicles):
            cmd = [*base, "agent", "--id", v.id, cfg.scenario, *common, "--connect", endpoint,
                   "--event-log", str(logs / f"{v.id}.jsonl")]
            if udp_ports:
                cmd += ["--mavlink", f"udpout:127.0.0.1:{udp_ports[i]}", "--engage",
                        "--tlog", str(logs / f"{v.id}.tlog")]
            if cfg.plan_loss:
                cmd += ["--plan-loss", str(cfg.plan_loss)]
            if cfg.plan_delay_s:
                cmd += ["--plan-delay", str(cfg.plan_delay_s)]
            agent_cmds[v.id] = cmd
        by_agent: dict[str, subprocess.Popen[Any]] = {}

        def start_agent(vid: str) -> None:
            p = subprocess.Popen(agent_cmds[vid], env=env)
            procs.append(p)
            names[p.pid] = vid
            by_agent[vid] = p

        if cfg.field or cfg.target_file:  # the target source: the rover over MAVLink, or a track file
            source = (["--mavlink", f"udpout:127.0.0.1:{rover_port}", "--sysid", "10"] if cfg.field else
                      ["--file", cfg.target_file, "--follow", "ticks" if cfg.clock == "lockstep" else "utc"])
            tgt = subprocess.Popen([*base, "target", cfg.scenario, *source, "--mission", mission, "--mission-start",
                                    f"{start:.0f}", "--connect", endpoint,
                                    *(["--tls", str(cfg.tls_dir)] if cfg.tls_dir else [])], env=env)
            procs.append(tgt)
            names[tgt.pid] = "target"
        for vid in ids:
            if vid not in late:
                start_agent(vid)
        pending = sorted(cfg.faults, key=lambda f: f.t_s)
        applied: list[dict[str, Any]] = []
        from tqdm import tqdm

        bar = tqdm(total=scenario.duration_s, unit="sim s", disable=cfg.quiet, file=sys.stderr,
                   bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]")
        limit = cfg.timeout_s or 300.0 + 5.0 * scenario.duration_s / max(cfg.speed, 1e-3)
        wall0 = time.monotonic()

        def over_time(sim: subprocess.Popen[Any] = sim) -> None:
            # a silent simulator would never reach the check in the loop below
            failures["launcher"] = f"mission exceeded its wall-time limit of {limit:.0f} s"
            with contextlib.suppress(ProcessLookupError):
                sim.terminate()

        watchdog = threading.Timer(limit, over_time)
        watchdog.daemon = True
        watchdog.start()
        assert sim.stdout is not None
        for line in sim.stdout:
            if line.startswith("not-ready "):
                failures["mission"] = (f"did not run: agent(s) {', '.join(line.split()[1:])} were not ready in time "
                                       "(see their logs; `cloverleaf prepare` compiles the planners ahead)")
            if line.startswith("progress "):
                t_now = float(line.split()[1])
                bar.update(min(t_now, bar.total) - bar.n)
                while pending and pending[0].t_s <= t_now + 1e-9:
                    f = pending.pop(0)
                    if f.kind == "join":
                        start_agent(f.agent)
                    elif f.agent in by_agent and by_agent[f.agent].poll() is None:
                        by_agent[f.agent].send_signal(signal.SIGKILL if f.kind == "kill" else signal.SIGSTOP)
                    applied.append({"kind": f.kind, "agent": f.agent, "t_s": f.t_s, "at_mission_s": t_now,
                                    "wall_s": time.time()})
                    log.warning("fault: %s %s at t=%.1f s", f.kind, f.agent, t_now)
            if time.monotonic() - wall0 > limit:
                failures["launcher"] = f"mission exceeded its wall-time limit of {limit:.0f} s"
                break
        watchdog.cancel()
        try:
            sim.wait(timeout=30)
        except subprocess.TimeoutExpired:
            failures["sim"] = "did not exit within 30 s of closing its output; stopped"
    except KeyboardInterrupt:
        failures["launcher"] = "interrupted (SIGINT/SIGTERM)"
    finally:
        if bar is not None:
            bar.close()
        for p in procs:  # a frozen agent must be thawed to hear its SIGTERM
            if p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    p.send_signal(signal.SIGCONT)
        _stop_all(procs, cfg.grace_s)
        for s, h in old.items():
            signal.signal(s, h)
    injected = {(f["agent"]) for f in locals().get("applied", []) if f["kind"] in ("kill", "freeze")}
    for p in procs:
        name = names[p.pid]
        if p.returncode in (0, -signal.SIGTERM, 130, None) or name in injected:
            continue
        how = (f"killed by signal {signal.Signals(-p.returncode).name}" if p.returncode < 0
               else f"exited with code {p.returncode}")
        last = last_record(logs / f"{name}.jsonl")
        failures[name] = how + (f"; its last logged event: {last.get('event')} at wall {last.get('wall_s')}"
                                if last else "")
    if interrupted.is_set() and not record_file.exists():
        raise LaunchError("interrupted before the simulator wrote its record")
    if not record_file.exists():
        if "mission" in failures:
            raise LaunchError(f"the mission {failures['mission']}")
        raise LaunchError(f"no run record: {failures or 'simulator wrote nothing'}")
    record = load_record(record_file, scenario)
    record.extra.faults = locals().get("applied", [])
    record.extra.logs = str(logs)
    return record, failures
