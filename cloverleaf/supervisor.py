"""Carries out a `MissionPlan`: every child process of `cloverleaf launch`, from spawn to
post-mortem, in one object.

The simulator starts first and reports on stdout in typed events (`child_events`): how
to reach it (kept in LOGS/endpoints.txt), ready, then its progress in mission time, by
which the fault schedule is applied (kill, freeze, a late join). A watchdog stops a
mission that overruns its wall-time limit. In every case — success, a failed child,
Ctrl-C or SIGTERM — every child is stopped (SIGTERM, then SIGKILL after a grace period),
and any child that exited badly (and was not a fault's victim) is named with its last
logged event; one that had logged its final event and was only slow to exit is not. If
the launcher itself is killed, Linux tells its children (`processes.die_with_parent`):
the agents die with it, the simulator ends the mission early and writes its record.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from typing import Any

from cloverleaf.child_events import Announce, NotReady, Progress, Ready, decode
from cloverleaf.kernel.eventlog import last_record
from cloverleaf.kernel.settings import save
from cloverleaf.mission_plan import Child, Fault, MissionPlan
from cloverleaf.process_settings import ViewerSettings
from cloverleaf.processes import DEATHSIG_ENV, PARENT_ENV
from cloverleaf.view_launch import start_view

log = logging.getLogger(__name__)


def busy_grace(grace_s: float) -> float:
    """The stop's grace period, longer on a busy machine (up to 4x: load per core)."""
    try:
        load = os.getloadavg()[0] / (os.cpu_count() or 1)
    except OSError:
        load = 1.0
    return grace_s * min(max(load, 1.0), 4.0)


class LaunchError(RuntimeError):
    pass


class Supervisor:
    def __init__(self, plan: MissionPlan) -> None:
        self.plan = plan
        self.env = {**os.environ, PARENT_ENV: str(os.getpid())}
        self.base = [sys.executable, "-m", "cloverleaf.cli", "--log-level", plan.log_level]
        self.procs: list[subprocess.Popen[Any]] = []
        self.names: dict[int, str] = {}
        self.agents: dict[str, subprocess.Popen[Any]] = {}
        self.failures: dict[str, Any] = {}
        self.applied: list[dict[str, Any]] = []  # the faults as they happened, for the run record
        self.interrupted = threading.Event()
        self.killed: set[int] = set()  # pids stop_all had to SIGKILL after the grace period
        self._bar: Any = None

    def run(self) -> dict[str, Any]:
        """Fly the mission; returns the failures (who exited badly, and how). Raises
        LaunchError when the simulator never became ready."""

        def on_signal(signum: int, _frame: object) -> None:
            self.interrupted.set()
            raise KeyboardInterrupt

        old = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
        try:
            self._fly()
        except KeyboardInterrupt:
            self.failures["launcher"] = "interrupted (SIGINT/SIGTERM)"
        finally:
            if self._bar is not None:
                self._bar.close()
            self.stop_all()
            for s, h in old.items():
                signal.signal(s, h)
        self._post_mortem()
        return self.failures

    def spawn(self, child: Child, stdout: int | None = None) -> subprocess.Popen[Any]:
        if child.settings is not None and child.config is not None:
            save(child.settings, child.config)
        # if the launcher dies (even by SIGKILL) an agent dies with it (a frozen one too: it
        # could hear nothing else), the simulator hears SIGTERM and writes its record
        env = {**self.env, DEATHSIG_ENV: "SIGTERM" if child is self.plan.sim else "SIGKILL"}
        p = subprocess.Popen([*self.base, *child.argv], stdout=stdout, text=True, env=env)
        self.procs.append(p)
        self.names[p.pid] = child.name
        return p

    def _fly(self) -> None:
        plan = self.plan
        sim = self.spawn(plan.sim, subprocess.PIPE)
        announced = self._await_ready(sim)
        (plan.logs / "endpoints.txt").write_text("\n".join(announced) + "\n")
        v = plan.viewer
        if v is not None and isinstance(v.settings, ViewerSettings) and v.config is not None:
            # before the agents: the viewer sees the mission from its first message
            viewer = start_view(self.base, v.settings, v.config, self.env, plan.viewer_ready_s)
            self.procs.append(viewer)
            self.names[viewer.pid] = "viewer"
        if plan.target is not None:
            self.spawn(plan.target)
        for child in plan.agents:
            if child.name not in plan.joining:
                self._start_agent(child.name)
        self._follow(sim)

    def _await_ready(self, sim: subprocess.Popen[Any], timeout_s: float = 60.0) -> list[str]:
        """The simulator's announcements (how to reach the mission), once it is ready."""
        deadline = time.monotonic() + timeout_s
        announced: list[str] = []
        assert sim.stdout is not None
        while True:
            line = sim.stdout.readline()
            if not line and sim.poll() is not None:
                raise LaunchError(f"simulator exited with code {sim.returncode} before it was ready")
            if time.monotonic() > deadline:
                raise LaunchError(f"simulator did not become ready within {timeout_s:.0f} s")
            event = decode(line)
            if isinstance(event, Ready):
                return announced
            if isinstance(event, Announce):
                announced.append(event.text)
                log.info("%s", event.text)

    def _start_agent(self, vid: str) -> None:
        (child,) = [c for c in self.plan.agents if c.name == vid]
        self.agents[vid] = self.spawn(child)

    def _follow(self, sim: subprocess.Popen[Any]) -> None:
        """Show the simulator's progress and apply the fault schedule until it closes its output."""
        from tqdm import tqdm

        plan = self.plan
        pending = list(plan.faults)
        self._bar = bar = tqdm(total=plan.duration_s, unit="sim s", disable=plan.quiet, file=sys.stderr,
                               bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]")
        limit = plan.wall_limit_s
        wall0 = time.monotonic()

        def over_time() -> None:  # a silent simulator would never reach the check in the loop below
            self.failures["launcher"] = f"mission exceeded its wall-time limit of {limit:.0f} s"
            with contextlib.suppress(ProcessLookupError):
                sim.terminate()

        watchdog = threading.Timer(limit, over_time)
        watchdog.daemon = True
        watchdog.start()
        assert sim.stdout is not None
        for line in sim.stdout:
            event = decode(line)
            if isinstance(event, NotReady):
                self.failures["mission"] = (f"did not run: agent(s) {', '.join(event.missing)} were not ready in "
                                            "time (see their logs; `cloverleaf prepare` compiles the planners ahead)")
            if isinstance(event, Progress):
                bar.update(min(event.t_s, bar.total) - bar.n)
                while pending and pending[0].t_s <= event.t_s + 1e-9:
                    self._apply(pending.pop(0), event.t_s)
            if time.monotonic() - wall0 > limit:
                self.failures["launcher"] = f"mission exceeded its wall-time limit of {limit:.0f} s"
                break
        watchdog.cancel()
        try:
            sim.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.failures["sim"] = "did not exit within 30 s of closing its output; stopped"

    def _apply(self, f: Fault, t_now: float) -> None:
        if f.kind == "join":
            self._start_agent(f.agent)
        elif f.agent in self.agents and self.agents[f.agent].poll() is None:
            self.agents[f.agent].send_signal(signal.SIGKILL if f.kind == "kill" else signal.SIGSTOP)
        self.applied.append({"kind": f.kind, "agent": f.agent, "t_s": f.t_s, "at_mission_s": t_now,
                             "wall_s": time.time()})
        log.warning("fault: %s %s at t=%.1f s", f.kind, f.agent, t_now)

    def stop_all(self) -> None:
        """SIGTERM every child still running (a frozen one thawed first, to hear it), then
        SIGKILL any that has not stopped within the grace period."""
        for p in self.procs:
            if p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    p.send_signal(signal.SIGCONT)
        for p in self.procs:
            if p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    p.send_signal(signal.SIGTERM)
        grace = busy_grace(self.plan.grace_s)
        deadline = time.monotonic() + grace
        for p in self.procs:
            try:
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log.warning("%s (pid %d) did not stop within %.0f s: killing it", self.names[p.pid], p.pid, grace)
                self.killed.add(p.pid)
                p.kill()
                p.wait()

    def _post_mortem(self) -> None:
        injected = {f["agent"] for f in self.applied if f["kind"] in ("kill", "freeze")}
        for p in self.procs:
            name = self.names[p.pid]
            if p.returncode in (0, -signal.SIGTERM, 130, None) or name in injected:
                continue
            last = last_record(self.plan.logs / f"{name}.jsonl")
            if p.pid in self.killed and last and last.get("event") == "final":
                log.info("%s had finished (its final event logged) but was slow to exit: killed, not a failure",
                         name)
                continue
            how = (f"killed by signal {signal.Signals(-p.returncode).name}" if p.returncode < 0
                   else f"exited with code {p.returncode}")
            self.failures[name] = how + (f"; its last logged event: {last.get('event')} at wall {last.get('wall_s')}"
                                         if last else "")
