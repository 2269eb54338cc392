"""One typed path from the launcher to every process: settings declared once (flags are
generated from them), written as JSON and read back exactly, flags overriding a file;
the children's typed stdout events; the mission plan as data; a light `--help`."""

import dataclasses
import subprocess
import sys

import pytest

from cloverleaf.agents.faults import PlanFaultSettings
from cloverleaf.child_events import Announce, NotReady, Progress, Ready, decode, encode, text
from cloverleaf.cli import build_parser
from cloverleaf.flags import settings_from_args
from cloverleaf.kernel.settings import from_dict, load, save
from cloverleaf.mission_plan import Fault, LaunchConfig, plan_mission
from cloverleaf.process_settings import (
    AgentSettings,
    FixSettings,
    MeshSettings,
    SimSettings,
    TargetSettings,
    ViewerSettings,
    ViewSettings,
)

SIM = SimSettings(scenario="s.toml", clock="realtime", scheme="consensus", speed=2.5, run_record="r.json",
                  events=True, link="mavlink", mavlink_ports=(14561, 14562), boot_s=(100.0, 60.0),
                  mission_start="1765915200", join=(("uav2", 20.0),), event_log="sim.jsonl",
                  fixes=FixSettings(target_fixes="rover", fix_noise_m=3.0, fix_outages=((10.0, 20.0), (30.5, 40.0)),
                                    rover_ports=(15000,)),
                  mesh=MeshSettings(mission="m", listen=("tcp/127.0.0.1:7447",), tls="pki"),
                  view=ViewSettings(view=True, view_port=9000, view_wait_s=5.0, record_mcap="x.mcap"))
AGENT = AgentSettings(vehicle_id="uav2", scenario="s.toml", scheme="sequential", peer_wait_s=1.5,
                      faults=PlanFaultSettings(plan_loss=0.2, plan_delay_s=0.25), mavlink="udpout:127.0.0.1:14562",
                      sysid=2, engage=True, time_source="host", tlog="uav2.tlog", mission_start="1765915200",
                      mesh=MeshSettings(mission="m", connect=("tcp/127.0.0.1:7447", "tcp/10.0.0.1:7447")))


@pytest.mark.parametrize("settings", [
    SIM, AGENT, SimSettings(), AgentSettings(), LaunchConfig(scenario="s.toml"),
    TargetSettings(scenario="s.toml", file="t.csv", follow="utc", sigma_m=2.5, mesh=MeshSettings(connect=("tcp/h:1",))),
    ViewerSettings(scenario="s.toml", port=0, record_mcap="x.mcap", wait_client_s=3.0, events=True),
])
def test_settings_round_trip_exactly_through_their_file(settings, tmp_path):
    back = load(type(settings), save(settings, tmp_path / "c.json"))
    assert back == settings and type(back.__dict__) is dict
    for f in dataclasses.fields(settings):  # tuples stay tuples, floats floats, nested settings theirs
        assert type(getattr(back, f.name)) is type(getattr(settings, f.name)), f.name


def test_a_misspelt_or_mistyped_setting_is_an_error():
    with pytest.raises(ValueError, match=r"unknown setting.*plan_los"):
        from_dict(AgentSettings, {"faults": {"plan_los": 0.1}})
    with pytest.raises(ValueError, match="speed"):
        from_dict(SimSettings, {"speed": "fast"})
    assert from_dict(SimSettings, {"speed": 2}).speed == 2.0 and isinstance(from_dict(SimSettings, {"speed": 2}).speed,
                                                                          float)


def test_flags_override_the_file_and_only_the_flags_given(tmp_path):
    path = save(AGENT, tmp_path / "agent.json")
    args = build_parser().parse_args(["agent", "--config", str(path), "--plan-loss", "0.5", "--connect", "tcp/h:1"])
    got = settings_from_args(AgentSettings, args)
    assert got == dataclasses.replace(AGENT, faults=PlanFaultSettings(plan_loss=0.5, plan_delay_s=0.25),
                                      mesh=dataclasses.replace(AGENT.mesh, connect=("tcp/h:1",)))
    # the deployed form: flags only, the same object
    args = build_parser().parse_args(["agent", "--id", "uav2", "s.toml", "--scheme", "sequential", "--peer-wait", "1.5",
                                      "--plan-loss", "0.2", "--plan-delay", "0.25", "--mavlink",
                                      "udpout:127.0.0.1:14562", "--sysid", "2", "--engage", "--time-source", "host",
                                      "--tlog", "uav2.tlog", "--mission-start", "1765915200", "--mission", "m",
                                      "--connect", "tcp/127.0.0.1:7447", "--connect", "tcp/10.0.0.1:7447"])
    assert settings_from_args(AgentSettings, args) == AGENT


def test_the_simulator_flags_build_itssettings_from_args():
    args = build_parser().parse_args([
        "sim", "s.toml", "--clock", "realtime", "--scheme", "consensus", "--speed", "2.5", "--run-record", "r.json",
        "--events", "--link", "mavlink", "--mavlink-ports", "14561,14562", "--boot-s", "100,60", "--mission-start",
        "1765915200", "--join", "uav2@20", "--event-log", "sim.jsonl", "--target-fixes", "rover", "--fix-noise", "3",
        "--fix-outage", "10:20", "--fix-outage", "30.5:40", "--rover-ports", "15000", "--mission", "m", "--listen",
        "tcp/127.0.0.1:7447", "--tls", "pki", "--view", "--view-port", "9000", "--view-wait", "5", "--record-mcap",
        "x.mcap"])
    assert settings_from_args(SimSettings, args) == SIM


def test_one_flag_name_per_idea():
    parser = build_parser()
    for old in (["sim", "s.toml", "--late", "uav2@20"], ["sim", "s.toml", "--record", "r.json"],
                ["sim", "s.toml", "--mavlink"], ["view", "s.toml", "--record", "x.mcap"],
                ["launch", "s.toml", "--scheme", "central"]):
        with pytest.raises(SystemExit):
            parser.parse_args(old)
    assert parser.parse_args(["run", "s.toml", "--scheme", "central"]).scheme == "central"
    assert parser.parse_args(["view", "s.toml", "--record-mcap", "x.mcap"]).record_mcap == "x.mcap"


def test_help_lists_user_commands_apart_from_process_commands():
    text_ = build_parser().format_help()
    users, processes = text_.split("process commands")
    for cmd in ("run", "launch", "report", "view", "prepare", "certs"):
        assert f"    {cmd} " in users
    for cmd in ("sim", "agent", "target", "router"):
        assert f"  {cmd} " in processes and f"    {cmd} " not in users


@pytest.mark.parametrize("code", [
    "from cloverleaf.cli import build_parser; build_parser().format_help()",
    "import sys; sys.argv = ['cloverleaf', '--help']\nfrom cloverleaf.cli import main\ntry:\n    main()\n"
    "except SystemExit as e:\n    assert e.code == 0",
])
def test_help_imports_neither_casadi_nor_zenoh(code):
    check = "\nimport sys\nheavy = {'casadi', 'zenoh', 'numpy'} & set(sys.modules)\nassert not heavy, heavy\n"
    out = subprocess.run([sys.executable, "-c", code + check], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


@pytest.mark.parametrize("event", [Announce("listening tcp/127.0.0.1:7447"), Ready(), Progress(12.5),
                                   NotReady(("uav1", "uav2"))])
def test_child_events_round_trip(event):
    assert decode(encode(event)) == event
    assert decode(text(event)) is None  # a person's line is no event


def test_the_mission_plan_is_data_built_once(scenario_dir):
    from cloverleaf.process_entry import scenario_of

    cfg = LaunchConfig(scenario=str(scenario_dir / "case4.toml"), link="mavlink",
                       faults=(Fault("kill", "uav1", 30.0), Fault("join", "uav2", 20.0)),
                       plan_faults=PlanFaultSettings(plan_loss=0.1))
    plan = plan_mission(cfg, scenario_of(cfg.scenario, None), "case4-1")
    assert [f.kind for f in plan.faults] == ["join", "kill"] and plan.joining == {"uav2"}
    sim = plan.sim.settings
    assert isinstance(sim, SimSettings) and sim.join == (("uav2", 20.0),) and len(sim.mavlink_ports) == 2
    assert plan.sim.argv == ("sim", "--config", str(plan.workdir / "sim.json"))
    for child in plan.agents:
        a = child.settings
        assert isinstance(a, AgentSettings) and a.faults.plan_loss == 0.1 and a.engage
        assert a.mesh.connect == (plan.endpoint,) and a.mission_start == f"{plan.start_unix_s:.0f}"
    assert plan.viewer is None and plan.target is None


def test_a_field_rehearsal_with_a_viewer_plans_every_child_with_its_settings(scenario_dir):
    from cloverleaf.process_entry import scenario_of

    cfg = LaunchConfig(scenario=str(scenario_dir / "case4.toml"), field=True,
                       view=ViewSettings(view=True, view_port=9001, view_wait_s=4.0))
    plan = plan_mission(cfg, scenario_of(cfg.scenario, None), "case4-1")
    sim, target, viewer = plan.sim.settings, plan.target, plan.viewer
    assert isinstance(sim, SimSettings) and sim.stamping == "ardupilot" and sim.boot_s == (100.0, 60.0)
    assert target is not None and isinstance(target.settings, TargetSettings)
    assert target.settings.mavlink and target.settings.mesh.connect == (plan.endpoint,)
    assert sim.fixes.target_fixes == "rover" and target.settings.mavlink.endswith(f":{sim.fixes.rover_ports[0]}")
    assert viewer is not None and viewer.argv == ("view", "--config", str(plan.workdir / "viewer.json"))
    assert viewer.settings == ViewerSettings(scenario=cfg.scenario, port=9001, wait_client_s=4.0, events=True,
                                             mission_start=f"{plan.start_unix_s:.0f}",
                                             mesh=MeshSettings(mission="case4-1", connect=(plan.endpoint,)))
