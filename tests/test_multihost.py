"""Several hosts: router/simulator and each agent in its own network namespace, joined by
veth pairs. A mission runs across them; then one agent's link is cut and the rest must
carry on without it. Needs root and `ip netns` (skipped otherwise)."""

import json
import os
import shutil
import signal
import subprocess
import sys
import uuid

import pytest

pytestmark = pytest.mark.slow

CLI = [sys.executable, "-m", "cloverleaf.cli"]


def sh(*cmd):
    subprocess.run(cmd, check=True, capture_output=True, text=True)


def netns_available() -> str | None:
    if os.geteuid() != 0:
        return "needs root to create network namespaces"
    if shutil.which("ip") is None:
        return "needs iproute2 (`ip`)"
    name = f"clprobe{uuid.uuid4().hex[:6]}"
    try:
        sh("ip", "netns", "add", name)
        sh("ip", "netns", "del", name)
    except (subprocess.CalledProcessError, OSError) as exc:
        return f"`ip netns add` is not possible here: {getattr(exc, 'stderr', exc)}"
    return None


@pytest.fixture
def hosts():
    why = netns_available()
    if why:
        pytest.skip(why)
    tag = uuid.uuid4().hex[:5]
    r, a, b = f"clr{tag}", f"cla{tag}", f"clb{tag}"
    made = []
    try:
        for ns in (r, a, b):
            sh("ip", "netns", "add", ns)
            made.append(ns)
            sh("ip", "-n", ns, "link", "set", "lo", "up")
        for i, ns in ((1, a), (2, b)):
            ra, hb = f"r{i}{tag}", f"h{i}{tag}"
            sh("ip", "link", "add", ra, "type", "veth", "peer", "name", hb)
            sh("ip", "link", "set", ra, "netns", r)
            sh("ip", "link", "set", hb, "netns", ns)
            sh("ip", "-n", r, "addr", "add", f"10.77.{i}.1/24", "dev", ra)
            sh("ip", "-n", ns, "addr", "add", f"10.77.{i}.2/24", "dev", hb)
            sh("ip", "-n", r, "link", "set", ra, "up")
            sh("ip", "-n", ns, "link", "set", hb, "up")
        yield {"router": r, "uav1": a, "uav2": b, "cut": (b, f"h2{tag}")}
    finally:
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def test_mission_across_namespaces_survives_a_cut_link(hosts, scenario_dir, tmp_path):
    scenario = tmp_path / "mission.toml"
    scenario.write_text((scenario_dir / "case4.toml").read_text().replace("duration_s = 100.0", "duration_s = 60.0"))
    record = tmp_path / "record.json"
    env = {**os.environ}
    procs = []

    def start(ns, *args, **kw):
        p = subprocess.Popen(["ip", "netns", "exec", ns, *CLI, *args], start_new_session=True, env=env, **kw)
        procs.append(p)
        return p

    try:
        sim = start(hosts["router"], "sim", str(scenario), "--mission", "multihost", "--clock", "realtime",
                    "--speed", "4", "--listen", "tcp/10.77.1.1:7447", "--listen", "tcp/10.77.2.1:7447",
                    "--run-record", str(record), "--progress", stdout=subprocess.PIPE, text=True)
        while "ready" not in sim.stdout.readline():
            assert sim.poll() is None
        start(hosts["uav1"], "agent", "--id", "uav1", str(scenario), "--mission", "multihost", "--clock", "realtime",
              "--connect", "tcp/10.77.1.1:7447")
        start(hosts["uav2"], "agent", "--id", "uav2", str(scenario), "--mission", "multihost", "--clock", "realtime",
              "--connect", "tcp/10.77.2.1:7447")
        cut = False
        for line in sim.stdout:
            if line.startswith("progress ") and float(line.split()[1]) >= 30.0 and not cut:
                ns, dev = hosts["cut"]
                sh("ip", "-n", ns, "link", "set", dev, "down")  # uav2's host drops off the network
                cut = True
        assert sim.wait(timeout=60) == 0
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
    data = json.loads(record.read_text())
    assert cut
    left = [e for e in data["extra"]["membership_observed"]
            if e["agent"] == "uav2" and not e["alive"] and e["observer"] in ("sim", "uav1")]
    assert {e["observer"] for e in left} == {"sim", "uav1"}
    assert all(30.0 <= e["t_s"] <= 30.0 + 4 * 3.0 for e in left)  # within ~3 wall seconds of the cut
    assert data["stats"]["uav1"]["replans"] >= 25  # uav1 carried on to the end
    # no final status came back from the cut host: its last interim counts are kept, its
    # solve times (sent only in the final status) are missing
    assert data["stats"]["uav2"]["replans"] > 0 and data["stats"]["uav2"]["solve_times_s"] == []
