"""Each package's face: the names its `__init__.py` exports are pinned here, so a change
of the public API is a visible decision (and every name really resolves)."""

import importlib

import pytest

PUBLIC = {
    "cloverleaf.kernel": [
        "Camera", "EventLog", "Limits", "Packed", "Plan", "PlannerConfig", "PlannerSettings", "Scenario",
        "ScenarioError", "SolveStats", "Surrogate", "TargetSpec", "TargetTrack", "VehicleSpec", "VehicleState",
        "Weights", "load_scenario", "parse_scenario",
    ],
    "cloverleaf.protocol": [
        "Inbox", "Keys", "MemoryBus", "MemoryTransport", "Message", "PlanMsg", "ProtocolError", "StateMsg",
        "StatusMsg", "TargetMsg", "TickMsg", "Transport", "VERSION", "ZenohSettings", "ZenohTransport", "check_name",
        "decode", "encode",
    ],
    "cloverleaf.coordinator": ["Round", "Scheme", "make_scheme", "scheme_names"],
    "cloverleaf.agents": [
        "AgentConfig", "AgentNode", "CentralAgent", "CentralPlanner", "JointResult", "LINKS", "LinkContext",
        "LinkHealth", "PlanResult", "Planner", "PlanningAgent", "VehicleLink", "loiter_plan", "open_link",
    ],
    "cloverleaf.sim": [
        "DirectFleet", "FLEETS", "Fleet", "FleetOptions", "Lockstep", "Mission", "Realtime", "Recorder", "RunExtra",
        "RunRecord", "SimConfig", "SimNode", "World", "load_record", "make_clock", "make_fleet", "plot_run",
        "save_record", "summarize", "write_report",
    ],
    "cloverleaf": ["LaunchConfig", "launch", "main", "run_closed_loop"],
}


@pytest.mark.parametrize("package", sorted(PUBLIC))
def test_public_api_is_pinned(package):
    mod = importlib.import_module(package)
    assert sorted(mod.__all__) == sorted(PUBLIC[package])
    for name in mod.__all__:
        assert getattr(mod, name) is not None, f"{package}.{name} does not resolve"


def test_registries_name_what_the_cli_offers():
    from cloverleaf.agents import LINKS
    from cloverleaf.coordinator import scheme_names
    from cloverleaf.sim import FLEETS

    assert scheme_names() == ("sequential", "consensus", "central")
    assert scheme_names(distributed_only=True) == ("sequential", "consensus")
    assert set(LINKS) == {"mesh", "mavlink"} and set(FLEETS) == {"direct", "mavlink"}
