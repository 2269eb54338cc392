"""Real processes on a real Zenoh mesh over loopback: launch, schemes, clocks, router,
shutdown. Every test bounds its wall time and leaves no process behind."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from _procs import Marked, stop_all

from cloverleaf.launch import free_port

pytestmark = pytest.mark.slow

CLI = [sys.executable, "-m", "cloverleaf.cli"]


# Every process this test file starts (and theirs, orphans included) inherits this marker;
# other cloverleaf processes on the machine do not count.
MARK = Marked("CLOVERLEAF_TEST_RUN")
our_processes = MARK.processes


def wait_gone(timeout=10.0):
    return MARK.wait_gone(timeout)


def run_launch(scenario, tmp_path, *extra, timeout=240):
    js = tmp_path / "out.json"
    proc = subprocess.run([*CLI, "launch", str(scenario), "--quiet", "--json", str(js), *extra],
                          capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert wait_gone() == []
    return json.loads(js.read_text())


def test_realtime_launch(scenario_dir, tmp_path):
    out = run_launch(scenario_dir / "case4.toml", tmp_path, "--clock", "realtime", "--speed", "5")
    assert out["mesh"]["clock"] == "realtime"
    # what realtime promises, whatever else the machine is doing: every agent planned all the
    # way through and the simulator flew its plans (coverage itself depends on the CPU here)
    assert all(pv["replans"] >= 45 and pv["failed_solves"] == 0 for pv in out["per_vehicle"].values())
    assert out["mesh"]["plan_latency_ms"]["n"] >= 90
    assert out["coverage"] > 0.5


def test_mavlink_launch_flies_through_bridges_and_autopilots(scenario_dir, tmp_path):
    out = run_launch(scenario_dir / "case4.toml", tmp_path, "--link", "mavlink")
    assert out["coverage"] >= 0.93 and out["overlap"] <= 0.05
    mav = out["mesh"]["mavlink"]
    assert all(v["attitude_targets"] > 500 and v["denied"] == 0 for v in mav.values())


def test_sigterm_stops_the_launch_and_every_child(scenario_dir, tmp_path):
    proc = subprocess.Popen([*CLI, "launch", str(scenario_dir / "case4.toml"), "--quiet", "--clock", "realtime"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while len(our_processes()) < 4 and time.monotonic() < deadline:  # launcher + sim + 2 agents
            time.sleep(0.2)
        assert len(our_processes()) >= 4
        time.sleep(2.0)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert wait_gone() == []
    assert proc.returncode != 0
    assert "interrupted" in err


def test_agents_meet_through_a_router(scenario_dir, tmp_path):
    """The multi-host layout on one machine: a router, the simulator and each agent as
    separate processes that only know the router's endpoint."""
    port = free_port()
    router_ep = f"tcp/127.0.0.1:{port}"
    scenario = scenario_dir / "case2.toml"
    record = tmp_path / "record.json"
    procs = []
    try:
        router = subprocess.Popen([*CLI, "router", "--listen", router_ep], stdout=subprocess.PIPE, text=True)
        procs.append(router)
        assert "router" in router.stdout.readline()
        common = ["--mission", "routed", "--connect", router_ep, "--mode", "peer"]
        sim = subprocess.Popen([*CLI, "sim", str(scenario), *common, "--listen", f"tcp/127.0.0.1:{free_port()}",
                                "--run-record", str(record)], stdout=subprocess.DEVNULL)
        procs.append(sim)
        procs.append(subprocess.Popen([*CLI, "agent", "--id", "uav1", str(scenario), *common]))
        assert sim.wait(timeout=180) == 0
    finally:
        stop_all(procs, grace_s=10)
    data = json.loads(record.read_text())
    assert data["stats"]["uav1"]["replans"] == 50
    assert wait_gone() == []


def test_garbage_on_the_mesh_is_counted_not_fatal(scenario_dir, tmp_path):
    """100 000 random, truncated and bit-flipped messages on the keys a running agent
    process and the simulator listen to: no crash, no hang, drops counted."""
    import random

    from _messages import samples

    from cloverleaf.protocol.codec import encode
    from cloverleaf.protocol.keys import Keys
    from cloverleaf.protocol.zenoh_transport import ZenohSettings, ZenohTransport

    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    scenario = scenario_dir / "case2.toml"
    record = tmp_path / "record.json"
    procs = []
    try:
        sim = subprocess.Popen([*CLI, "sim", str(scenario), "--mission", "fuzz", "--listen", ep, "--run-record",
                                str(record), "--clock", "realtime", "--speed", "2"], stdout=subprocess.PIPE, text=True)
        procs.append(sim)
        while "ready" not in sim.stdout.readline():
            pass
        fuzzer = ZenohTransport(ZenohSettings(mode="client", connect=(ep,)))
        try:
            procs.append(subprocess.Popen([*CLI, "agent", "--id", "uav1", str(scenario), "--mission", "fuzz",
                                           "--connect", ep, "--clock", "realtime"]))
            keys, rng = Keys("fuzz"), random.Random(3)
            valid = [encode(m) for m in samples().values()]
            from cloverleaf.protocol.codec import ProtocolError, decode

            ready = threading.Event()
            fuzzer.subscribe(keys.status("uav1"), lambda k, p: ready.set())  # the agent is up and listening
            assert ready.wait(60)
            time.sleep(0.5)
            # Undecodable bytes on every key; mutated-but-decodable messages only where the
            # protocol says to ignore them (a stranger's plan, an unknown target, a status).
            # A well-formed forged tick or state would be obeyed: that is what --tls stops.
            sent = undecodable_to_agent = 0
            any_key = [keys.plan("uav9"), keys.plan("uav1"), keys.state("uav1"), keys.tick(), keys.status("uav1"),
                       keys.target("tgt1"), keys.target("tgt7")]
            harmless = [keys.plan("uav9"), keys.status("uav9"), keys.target("tgt7")]
            while sim.poll() is None and sent < 100_000:
                blob = bytearray(rng.choice(valid))
                if sent % 3 == 2:
                    blob[rng.randrange(len(blob))] ^= 1 << rng.randrange(8)
                    junk, key = bytes(blob), rng.choice(harmless)
                else:
                    junk = (bytes(rng.getrandbits(8) for _ in range(rng.randrange(1, 48))) if sent % 3 == 0
                            else bytes(blob[: rng.randrange(len(blob))]))
                    key = rng.choice(any_key)
                try:
                    decode(junk)
                except ProtocolError:
                    undecodable_to_agent += "/status/" not in key
                else:
                    undecodable_to_agent += "/status/" not in key  # decodable, but on a foreign key
                fuzzer.publish(key, junk)
                sent += 1
                if sent % 100 == 0:
                    time.sleep(0.008)  # a few thousand messages/s: hostile, but not saturating 2 cores
        finally:
            fuzzer.close()
        assert sim.wait(timeout=180) == 0
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
            p.wait(timeout=15)
    data = json.loads(record.read_text())
    assert data["stats"]["uav1"]["replans"] >= 45  # the mission went on
    assert sent == 100_000
    # every undecodable message on the agent's keys was counted as dropped
    assert data["extra"]["agent_dropped_messages"]["uav1"] >= undecodable_to_agent
    assert data["extra"]["sim_dropped_messages"] > 0
    assert wait_gone() == []


# ------------------------------------------------------------------- faults (issue 5)
@pytest.mark.parametrize("fault", ["kill", "freeze"])
def test_survivors_drop_a_dead_or_frozen_agent_and_keep_covering(scenario_dir, tmp_path, fault):
    out = run_launch(scenario_dir / "three_uav.toml", tmp_path, f"--{fault}", "uav3@40", "--window", "50:100")
    left = [m for m in out["membership"] if m["agent"] == "uav3" and m["event"] == "left"]
    assert {m["seen_by"] for m in left} >= {"sim", "uav1", "uav2"}
    assert all(m["after_s"] is not None and m["after_s"] <= 3.0 for m in left)  # the 2 s lease (processes.MeshOptions)
    assert out["window"]["coverage"] >= 0.93
    assert out["mesh"]["failures"] == {}  # an injected fault is not a failure
    assert out["per_vehicle"]["uav3"]["replans"] > 0  # its last interim counts are kept


def test_late_joiner_joins_the_stagger(scenario_dir, tmp_path):
    out = run_launch(scenario_dir / "case4.toml", tmp_path, "--join", "uav2@30", "--window", "50:100")
    joined = [m for m in out["membership"] if m["agent"] == "uav2" and m["event"] == "joined"]
    assert {m["seen_by"] for m in joined} >= {"sim", "uav1"}
    assert out["per_vehicle"]["uav2"]["replans"] >= 30
    assert out["window"]["coverage"] >= 0.93


def test_lossy_delayed_plans(scenario_dir, tmp_path):
    out = run_launch(scenario_dir / "case4.toml", tmp_path, "--plan-loss", "0.2", "--plan-delay", "0.2")
    assert out["coverage"] >= 0.93 and out["overlap"] <= 0.05


def test_a_crashing_agent_is_named_in_the_summary(scenario_dir, tmp_path):
    """An agent that dies on its own (here: a scenario it cannot find its id in is not
    possible, so kill it from outside the launcher) is reported with its last log record."""
    js = tmp_path / "out.json"
    proc = subprocess.Popen([*CLI, "launch", str(scenario_dir / "case2.toml"), "--quiet", "--json", str(js),
                             "--clock", "realtime", "--speed", "5", "--log-dir", str(tmp_path / "logs")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300  # a bound: on a busy machine the agent starts late
        agent_pid = None
        while agent_pid is None and time.monotonic() < deadline:
            # this launcher's own child only: another suite on the machine may be running agents too
            out = subprocess.run(["pgrep", "-P", str(proc.pid), "-f", "cloverleaf.cli.*agent --config .*/uav1.json"],
                                 capture_output=True, text=True)
            pids = [int(p) for p in out.stdout.split()]
            agent_pid = pids[0] if pids else None
            time.sleep(0.2)
        assert agent_pid is not None, "the launcher started no agent"
        time.sleep(3.0)
        os.kill(agent_pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=600)  # a bound, not a timing: a busy machine is slow
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1
    assert "uav1 killed by signal SIGKILL" in err and "last logged event" in err
    data = json.loads(js.read_text())
    assert "uav1" in data["mesh"]["failures"]
    assert wait_gone() == []
