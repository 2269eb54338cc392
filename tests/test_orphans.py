"""Machine faults around a launch, with real processes on loopback: a killed launcher, a
killed simulator, an interrupted mission. Nothing may be left behind (no process, no
work directory), and no record may claim a mission it did not fly."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from _procs import Marked

from cloverleaf.launch import free_port

CLI = [sys.executable, "-m", "cloverleaf.cli"]

# Every process this test file starts (and theirs, orphans included) inherits this marker.
MARK = Marked("CLOVERLEAF_ORPHANS_RUN")
our_processes = MARK.processes


def cmdline(pid):
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return []


def wait_gone(timeout=15.0):
    return MARK.wait_gone(timeout)


def kill_ours():
    for pid in our_processes():
        for sig in (signal.SIGCONT, signal.SIGKILL):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, sig)


def wait_for(what, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if what():
            return True
        time.sleep(0.2)
    return False


def replans(log):
    try:
        return sum('"replan"' in line for line in Path(log).read_text().splitlines())
    except OSError:
        return 0


class Stderr:
    """A child's stderr, read in a thread (the child may leave orphans holding the pipe)."""

    def __init__(self, proc):
        self.text = ""
        self.thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self.thread.start()

    def _read(self, proc):
        for line in proc.stderr:
            self.text += line


def launcher(args, tmp_path, **kw):
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    return subprocess.Popen([*CLI, "launch", *map(str, args)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, env=env, **kw)


@pytest.mark.slow
@pytest.mark.parametrize("freeze", [False, True])
def test_a_killed_launcher_leaves_the_record_and_no_process(scenario_dir, tmp_path, freeze):
    """SIGKILL to the launcher mid-mission: the simulator writes its record (marked as
    interrupted: the launcher is gone) and every child goes, a frozen agent included."""
    logs = tmp_path / "logs"
    args = [scenario_dir / "case4.toml", "--quiet", "--log-dir", logs] + (["--freeze", "uav2@6"] if freeze else [])
    proc = launcher(args, tmp_path)
    err = Stderr(proc)
    try:
        if freeze:
            assert wait_for(lambda: "fault: freeze uav2" in err.text, 180), err.text[-3000:]
        else:
            assert wait_for(lambda: replans(logs / "uav1.jsonl") >= 4, 180), err.text[-3000:]
        time.sleep(1.0)
        proc.kill()
        proc.wait(timeout=10)
        records = lambda: list(tmp_path.glob("cloverleaf-launch-*/record.json"))  # noqa: E731
        assert wait_for(records, 40), f"no record written; {err.text[-3000:]}"
        left = wait_gone(20)
        assert left == [], [b" ".join(cmdline(p)) for p in left]
    finally:
        if proc.poll() is None:
            proc.kill()
        kill_ours()
    from cloverleaf.sim.reporting.record import load_record

    record = load_record(records()[0])
    assert record.extra.completed is False and record.extra.stop_reason == "launcher gone"
    assert 0 < record.extra.ended_at_s < 100


@pytest.mark.slow
def test_sigterm_then_report_says_where_the_run_was_cut(scenario_dir, tmp_path):
    """SIGTERM to the launcher mid-mission: the record, the printed and the --json summary,
    the report's page all say where it stopped, and the launch exits non-zero saying so."""
    logs, out, js = tmp_path / "logs", tmp_path / "report", tmp_path / "out.json"
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    proc = subprocess.Popen([*CLI, "launch", str(scenario_dir / "case4.toml"), "--quiet", "--log-dir", str(logs),
                             "--report", str(out), "--json", str(js)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert wait_for(lambda: replans(logs / "uav1.jsonl") >= 4, 180)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        kill_ours()
    assert proc.returncode != 0
    summary = json.loads(js.read_text())
    cut = summary["interrupted"]
    assert 0 < cut["at_s"] < 100 and cut["of_s"] == 100 and cut["why"] == "received SIGTERM"
    assert f"interrupted at {cut['at_s']:g} s of 100 s (received SIGTERM)" in stdout
    assert f"interrupted at {cut['at_s']:g} s of 100 s" in stderr
    rep = subprocess.run([*CLI, "report", str(out / "record.json"), "--out", str(tmp_path / "again")],
                         capture_output=True, text=True, timeout=120)
    assert rep.returncode == 0, rep.stderr[-2000:]
    page = Path(rep.stdout.strip().splitlines()[-1]).read_text()
    assert f"interrupted at {cut['at_s']:g} s of 100 s (received SIGTERM)" in page
    assert "100 s simulated" not in page
    assert wait_gone() == []


@pytest.mark.slow
def test_a_simulator_stopped_early_makes_the_launch_fail(scenario_dir, tmp_path):
    """The simulator stopped (SIGTERM) mid-mission, the launcher untouched: its record
    ends early, and the launch says so and exits non-zero."""
    logs = tmp_path / "logs"
    proc = launcher([scenario_dir / "case4.toml", "--quiet", "--log-dir", logs], tmp_path)
    err = Stderr(proc)
    try:
        assert wait_for(lambda: replans(logs / "uav1.jsonl") >= 4, 180)
        (sim,) = [p for p in our_processes() if b"sim" in cmdline(p)[3:6]]
        os.kill(sim, signal.SIGTERM)
        proc.wait(timeout=60)
        err.thread.join(10)
    finally:
        if proc.poll() is None:
            proc.kill()
        kill_ours()
    assert proc.returncode != 0
    assert "the mission was interrupted at" in err.text and "of 100 s (received SIGTERM)" in err.text
    assert wait_gone() == []


@pytest.mark.slow
def test_an_agent_leaves_when_its_simulator_dies(scenario_dir, tmp_path):
    """`cloverleaf sim` and `cloverleaf agent` by hand; the simulator SIGKILLed: the agent
    loiters, and exits (status 4) once the default 30 s are up, with one clear line."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    scenario = scenario_dir / "case2.toml"
    log = tmp_path / "uav1.jsonl"
    sim = subprocess.Popen([*CLI, "sim", str(scenario), "--mission", "orphan", "--listen", ep],
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(sim.stdout), daemon=True)
    reader.start()
    if not wait_for(lambda: "ready\n" in lines, 60):
        sim.kill()
        pytest.fail(f"the simulator did not become ready: {lines}")
    agent = subprocess.Popen([*CLI, "agent", "--id", "uav1", str(scenario), "--mission", "orphan", "--connect", ep,
                              "--event-log", str(log)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    err = Stderr(agent)
    try:
        assert wait_for(lambda: replans(log) >= 3, 180), err.text[-3000:]
        sim.kill()
        sim.wait(timeout=10)
        t0 = time.monotonic()
        agent.wait(timeout=30 + 30)
        took = time.monotonic() - t0
        err.thread.join(10)
    finally:
        for p in (sim, agent):
            if p.poll() is None:
                p.kill()
                p.wait()
    assert agent.returncode == 4, err.text[-3000:]
    assert 28 <= took <= 60
    assert "the simulator has been gone for 30 s: exiting (status 4)" in err.text
    assert '"sim_gone"' in log.read_text()


@pytest.mark.slow
def test_a_launch_leaves_no_work_directory(scenario_dir, tmp_path):
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    js = tmp_path / "out.json"
    proc = subprocess.run([*CLI, "launch", str(scenario_dir / "case2.toml"), "--quiet", "--json", str(js)],
                          capture_output=True, text=True, timeout=240, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(js.read_text())["coverage"] > 0.3
    assert list(tmp_path.glob("cloverleaf-launch-*")) == []
    kept = subprocess.run([*CLI, "launch", str(scenario_dir / "case2.toml"), "--quiet", "--keep-workdir"],
                          capture_output=True, text=True, timeout=240, env=env)
    assert kept.returncode == 0, kept.stderr[-3000:]
    (work,) = tmp_path.glob("cloverleaf-launch-*")
    assert (work / "record.json").exists() and (work / "sim.jsonl").exists()
    assert wait_gone() == []


def test_a_child_slow_to_exit_after_its_final_event_is_no_failure(scenario_dir, tmp_path, monkeypatch):
    """stop_all kills two children that ignore SIGTERM: the one that had logged its final
    event is only slow, the other one failed."""
    import tempfile

    from cloverleaf.launch import LaunchConfig
    from cloverleaf.mission_plan import plan_mission
    from cloverleaf.process_entry import scenario_of
    from cloverleaf.supervisor import Supervisor

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    scenario = scenario_of(str(scenario_dir / "case4.toml"), None)
    cfg = LaunchConfig(scenario=str(scenario_dir / "case4.toml"), log_dir=str(tmp_path), grace_s=0.3)
    sup = Supervisor(plan_mission(cfg, scenario, "slow"))
    (tmp_path / "uav1.jsonl").write_text(json.dumps({"event": "final", "wall_s": 1.0}) + "\n")
    (tmp_path / "uav2.jsonl").write_text(json.dumps({"event": "replan", "wall_s": 1.0}) + "\n")
    stubborn = "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); print('up', flush=True); " \
               "time.sleep(60)"
    for name in ("uav1", "uav2"):
        p = subprocess.Popen([sys.executable, "-c", stubborn], stdout=subprocess.PIPE, text=True)
        assert p.stdout.readline() == "up\n"
        sup.procs.append(p)
        sup.names[p.pid] = name
    try:
        sup.stop_all()
        sup._post_mortem()
    finally:
        for p in sup.procs:
            if p.poll() is None:
                p.kill()
    assert list(sup.failures) == ["uav2"]
    assert "SIGKILL" in sup.failures["uav2"]
