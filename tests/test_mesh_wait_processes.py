"""Deployed processes that start before their network (protocol/mesh_wait.py), as real
processes: an agent started 20 s before its router joins and flies when it comes up;
--connect-timeout ends a process with one line and status 5; a signal ends a waiting
process at once; Ctrl-C after the network went away is not held up by Zenoh's close."""

import os
import shutil
import signal
import subprocess
import sys
import time
import uuid

import pytest
from _procs import Marked, stop_all

from cloverleaf.launch import free_port

CLI = [sys.executable, "-m", "cloverleaf.cli"]
MARK = Marked("CLOVERLEAF_TEST_MESH_WAIT")


def wait_for_text(path, text, proc, timeout_s=120.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if text in path.read_text():
            return True
        assert proc.poll() is None, path.read_text()[-3000:]
        time.sleep(0.2)
    return False


@pytest.mark.slow
def test_an_agent_started_20_s_before_its_router_joins_and_flies(scenario_dir, tmp_path):
    """`cloverleaf agent` (a Zenoh client, waiting by default) 20 s before `cloverleaf router`;
    then the simulator joins the router too: the agent says why it waits, joins, plans every
    cycle, and the mission completes; no traceback."""
    scenario = tmp_path / "mission.toml"
    scenario.write_text((scenario_dir / "case1.toml").read_text().replace("duration_s = 50.0", "duration_s = 20.0"))
    ep = f"tcp/127.0.0.1:{free_port()}"
    record, err = tmp_path / "record.json", tmp_path / "agent.err"
    common = ["--mission", "late-router", "--connect", ep]
    procs = []
    try:
        with err.open("w") as f:
            agent = subprocess.Popen([*CLI, "agent", "--id", "uav1", str(scenario), *common], stderr=f)
        procs.append(agent)
        assert wait_for_text(err, f"uav1: no Zenoh router at {ep} yet (connection refused)", agent)
        # 20 s from its first try, not from its start: a busy machine takes seconds to start it,
        # and the try that says "every 10 s" comes 15 s after the first
        time.sleep(20.0)
        assert agent.poll() is None  # still waiting, 20 s on
        router = subprocess.Popen([*CLI, "router", "--listen", ep], stdout=subprocess.PIPE, text=True)
        procs.append(router)
        assert "listening" in router.stdout.readline()
        sim = subprocess.Popen([*CLI, "sim", str(scenario), *common, "--mode", "client", "--run-record", str(record)],
                               stdout=subprocess.DEVNULL)
        procs.append(sim)
        assert sim.wait(timeout=240) == 0
        assert agent.wait(timeout=60) == 0
    finally:
        stop_all(procs)
    text = err.read_text()
    assert "Traceback" not in text, text[-3000:]
    waits = [line for line in text.splitlines() if f"uav1: no Zenoh router at {ep} yet (connection refused)" in line]
    # 1, 2, 4, 8, then every 10 s: one line per try, and no more (fewer only on a slow machine)
    assert 3 <= len(waits) <= 8, waits
    assert "retrying in 1 s" in waits[0] and any("retrying every 10 s" in w for w in waits)
    assert "uav1: the mesh is reachable after" in text
    import json

    data = json.loads(record.read_text())
    assert data["stats"]["uav1"]["replans"] == 10  # every 2 s cycle of the 20 s mission
    assert MARK.wait_gone() == []


@pytest.mark.parametrize("command", [["agent", "--id", "uav1"], ["target", "--file", "TRACK"]])
def test_connect_timeout_ends_the_process_with_one_line_and_status_5(scenario_dir, tmp_path, command):
    ep = f"tcp/127.0.0.1:{free_port()}"
    track = tmp_path / "track.csv"
    track.write_text("t_s,lat_deg,lon_deg\n0,0,0\n")
    argv = [str(track) if a == "TRACK" else a for a in command]
    out = subprocess.run([*CLI, *argv, str(scenario_dir / "case1.toml"), "--connect", ep, "--connect-timeout", "3"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 5, out.stderr[-3000:]
    assert "Traceback" not in out.stderr
    who = "uav1" if command[0] == "agent" else "source-tgt1"
    final = [line for line in out.stderr.splitlines() if line.startswith("cloverleaf:")]
    assert final == [f"cloverleaf: {who}: no Zenoh router at {ep} (connection refused); gave up after 3 s "
                     "(--connect-timeout 3)"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_a_waiting_agent_at_once(scenario_dir, tmp_path, sig):
    err = tmp_path / "agent.err"
    with err.open("w") as f:  # a SIGINT ignored by a shell's background job would never arrive: restore it
        agent = subprocess.Popen([*CLI, "agent", "--id", "uav1", str(scenario_dir / "case1.toml"), "--connect",
                                  f"tcp/127.0.0.1:{free_port()}"], stderr=f,
                                 preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert wait_for_text(err, "retrying", agent)
        agent.send_signal(sig)
        assert agent.wait(timeout=30) == 0
    finally:
        stop_all([agent])
    text = err.read_text()
    assert "Traceback" not in text and "uav1: stopped before the mesh was reachable" in text


def netns_missing() -> str | None:
    if os.geteuid() != 0 or shutil.which("ip") is None:
        return "needs root and iproute2 to cut a link between network namespaces"
    probe = f"clw{uuid.uuid4().hex[:6]}"
    if subprocess.run(["ip", "netns", "add", probe], capture_output=True).returncode != 0:
        return "`ip netns add` is not possible here"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


@pytest.mark.slow
def test_ctrl_c_after_the_network_went_away_is_not_held_up(scenario_dir, tmp_path):
    """An agent connected to its router on another host (a network namespace); the link goes
    down and the agent gets SIGINT at once, before the lease notices: Zenoh's close would
    wait 10 s for the dead link; the agent says so and ends anyway (status 0)."""
    why = netns_missing()
    if why:
        pytest.skip(why)
    tag = uuid.uuid4().hex[:5]
    ground, air, dev = f"clg{tag}", f"cla{tag}", f"a{tag}"
    sh = lambda *cmd: subprocess.run(cmd, check=True, capture_output=True)  # noqa: E731
    procs = []
    try:
        for ns in (ground, air):
            sh("ip", "netns", "add", ns)
            sh("ip", "-n", ns, "link", "set", "lo", "up")
        sh("ip", "link", "add", f"g{tag}", "netns", ground, "type", "veth", "peer", "name", dev, "netns", air)
        sh("ip", "-n", ground, "addr", "add", "10.78.0.1/24", "dev", f"g{tag}")
        sh("ip", "-n", air, "addr", "add", "10.78.0.2/24", "dev", dev)
        sh("ip", "-n", ground, "link", "set", f"g{tag}", "up")
        sh("ip", "-n", air, "link", "set", dev, "up")
        router = subprocess.Popen(["ip", "netns", "exec", ground, *CLI, "router", "--listen", "tcp/10.78.0.1:7447"],
                                  stdout=subprocess.PIPE, text=True)
        procs.append(router)
        assert "listening" in router.stdout.readline()
        err = tmp_path / "agent.err"
        with err.open("w") as f:
            agent = subprocess.Popen(["ip", "netns", "exec", air, *CLI, "agent", "--id", "uav1",
                                      str(scenario_dir / "case1.toml"), "--connect", "tcp/10.78.0.1:7447"], stderr=f)
        procs.append(agent)
        assert wait_for_text(err, "uav1: agent up", agent)
        time.sleep(1.0)
        sh("ip", "-n", air, "link", "set", dev, "down")
        agent.send_signal(signal.SIGINT)
        assert agent.wait(timeout=60) == 0
        text = err.read_text()
        assert "Traceback" not in text
        assert "did not close within 3 s" in text, text[-2000:]
    finally:
        stop_all(procs)
        for ns in (ground, air):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
