"""A mission flown by real processes on a real Zenoh mesh with a forger in it: the
simulator and two agents of case 4 started by hand (as on companion computers), and an
attacker's own Zenoh session that publishes well-formed messages once the mission runs."""

import json
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import numpy as np
from _procs import stop_all

from cloverleaf.launch import free_port
from cloverleaf.protocol.codec import decode, encode
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.messages import PlanMsg, StateMsg, StatusMsg, TargetMsg, TickMsg
from cloverleaf.protocol.zenoh_transport import ZenohSettings, ZenohTransport

CLI = [sys.executable, "-m", "cloverleaf.cli"]
MISSION = "atk"
UNDISTURBED = (0.9879839786381842, 0.00801068090787717)  # case 4, lockstep (benchmarks/results/case4.json)


class Forger:
    """The attacker: its own session on the mesh, what it has heard, and a way to publish."""

    def __init__(self, endpoint: str) -> None:
        self.keys = Keys(MISSION)
        self.mesh = ZenohTransport(ZenohSettings(mode="client", connect=(endpoint,)))
        self.ticks: list[TickMsg] = []
        self.plans: dict[str, PlanMsg] = {}
        self.tick_seen = threading.Event()

        def heard(key: str, payload: bytes) -> None:
            msg = decode(payload)
            if isinstance(msg, TickMsg):
                self.ticks.append(msg)
                self.tick_seen.set()
            elif isinstance(msg, PlanMsg):
                self.plans[msg.sender] = msg

        self.mesh.subscribe(self.keys.tick(), heard)
        self.mesh.subscribe(self.keys.plan(), heard)

    def wait_cycle(self, cycle: int, timeout_s: float = 120.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not any(t.cycle >= cycle for t in self.ticks) and time.monotonic() < deadline:
            time.sleep(0.005)

    def send(self, key: str, msg: object) -> None:
        self.mesh.publish(key, encode(msg))

    # well-formed lies, one per message type
    def final_tick(self) -> TickMsg:
        return TickMsg(sender="sim", seq=1, t_s=0.0, cycle=0, final=True)

    def fix(self, **kw) -> TargetMsg:
        return TargetMsg(**{"sender": "sim", "seq": 1, "t_s": 1e9, "target": "tgt1", "pos_ne_m": (0.0, 0.0),
                            "vel_ne_m_s": (0.0, 0.0), **kw})

    def state(self, **kw) -> StateMsg:
        return StateMsg(**{"sender": "sim", "seq": 1, "t_s": 1e9, "vehicle": "uav1",
                           "state": np.array([0.0, 0.0, 20.0, 0.0]), "bank_rad": 0.0, "wind_ne_m_s": (0.0, 0.0),
                           **kw})

    def plan_like(self, of: str, **kw) -> PlanMsg:
        """A copy of `of`'s last plan (waiting for one) with fields replaced."""
        import dataclasses

        deadline = time.monotonic() + 60
        while of not in self.plans and time.monotonic() < deadline:
            time.sleep(0.01)
        return dataclasses.replace(self.plans[of], **kw)

    def status(self, sender: str, state: str) -> StatusMsg:
        last = self.ticks[-1].t_s if self.ticks else 0.0
        return StatusMsg(sender=sender, seq=1, t_s=last, state=state)

    def close(self) -> None:
        self.mesh.close()


def fly(tmp_path, scenario, attack: Callable[[Forger], None], clock: str = "lockstep",
        extra: tuple[str, ...] = ()) -> dict:
    """Fly `scenario` with the forger's `attack` running beside it; the summary of the
    simulator's record, with each process's exit code and wall time."""
    from cloverleaf.sim.reporting.record import load_record
    from cloverleaf.sim.reporting.summary import summarize

    ep = f"tcp/127.0.0.1:{free_port()}"
    record = tmp_path / "record.json"
    common = ["--mission", MISSION, "--clock", clock]
    procs: list[subprocess.Popen] = []
    start = time.monotonic()
    try:
        sim = subprocess.Popen([*CLI, "sim", str(scenario), *common, "--listen", ep, "--run-record", str(record),
                                *extra], stdout=subprocess.PIPE, text=True)
        procs.append(sim)
        while sim.stdout is not None and "ready" not in sim.stdout.readline():
            if sim.poll() is not None:
                raise RuntimeError("the simulator did not start")
        for vid in ("uav1", "uav2"):
            procs.append(subprocess.Popen([*CLI, "agent", "--id", vid, str(scenario), *common, "--connect", ep,
                                           "--event-log", str(tmp_path / f"{vid}.jsonl")]))
        forger = Forger(ep)
        try:
            attacker = threading.Thread(target=attack, args=(forger,), daemon=True)
            attacker.start()
            sim.wait(timeout=600)
            attacker.join(60)
        finally:
            forger.close()
        codes = {"sim": sim.returncode}
        for vid, p in zip(("uav1", "uav2"), procs[1:], strict=True):
            codes[vid] = p.wait(timeout=60)
    finally:
        stop_all(procs)
    summary = summarize(load_record(record))
    summary["exit_codes"] = codes
    summary["wall_total_s"] = time.monotonic() - start
    summary["logs_bytes"] = {vid: (tmp_path / f"{vid}.jsonl").stat().st_size for vid in ("uav1", "uav2")}
    return json.loads(json.dumps(summary, default=float))
