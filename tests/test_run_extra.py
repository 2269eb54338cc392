"""A run's extra figures are a typed object (`sim.reporting.extra.RunExtra`); in
record.json they stay the `extra` object they always were, so older records load and
save unchanged, and a launch's "mesh" block keeps its shape."""

import json

import numpy as np

from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.sim.reporting.extra import RunExtra
from cloverleaf.sim.reporting.record import load_record, record_to_dict
from cloverleaf.sim.truth.world import World

# the `extra` of a MAVLink launch's record.json as the simulator and launcher wrote it
# before it was typed (lists shortened), with one key from a version to come
OLD = {
    "footprint_err_m": {"uav1": [0.0, 0.001, 0.4], "uav2": [0.0, 0.0, 0.2]},
    "flight_model": {},
    "target_fixes": {"source": "mesh", "published": 50, "dropped": 0},
    "agent_states": [[0.0, "uav2", "ready"], [0.0, "uav1", "ready"], [36.0, "uav2", "planning"]],
    "mavlink": {"uav1": {"bank_clips": 2, "bank_rate_clips": 0}, "uav2": {"bank_clips": 0, "bank_rate_clips": 1}},
    "vehicle_events": {"uav1": {"modes": [[0.0, "GUIDED"]], "commands": [[1.0, "SET_ATTITUDE_TARGET"]],
                                "heartbeats": {"255": 12}}},
    "membership_observed": [{"observer": "sim", "agent": "uav2", "alive": True, "t_s": 0.0, "wall_s": 1797520714.9},
                            {"observer": "uav2", "agent": "uav1", "alive": True, "t_s": 0.0, "wall_s": 1797520715.1}],
    "clock": "lockstep", "speed": 1.0, "startup_s": 2.7, "sim_dropped_messages": 0, "missing_plans": 1,
    "plan_latency_ms": {"n": 100, "median": 1.15, "p99": 4.84}, "agent_dropped_messages": {"uav1": 0, "uav2": None},
    "faults": [{"kind": "kill", "agent": "uav2", "t_s": 50.0, "at_mission_s": 50.0, "wall_s": 1797520800.0}],
    "logs": "/tmp/cloverleaf-launch-x", "from_the_future": {"a": 1},
}


def old_mesh_block(extra):
    """How `cloverleaf launch` shaped its summary's "mesh" block from the untyped extra."""
    extra = dict(extra)
    extra.pop("membership_observed", [])
    for own in ("footprint_err_m", "flight_model"):
        extra.pop(own, None)
    events = extra.pop("vehicle_events", {})
    extra["vehicle_modes"] = {v: {"modes": e["modes"], "heartbeats": e["heartbeats"]} for v, e in events.items()}
    return extra


def test_an_old_extra_loads_typed_and_saves_the_same():
    x = RunExtra.from_dict(json.loads(json.dumps(OLD)))
    assert x.clock == "lockstep" and x.missing_plans == 1 and x.target_fixes["published"] == 50
    assert x.agent_states[2] == (36.0, "uav2", "planning") and x.other == {"from_the_future": {"a": 1}}
    assert json.dumps(x.to_dict()) == json.dumps(OLD)  # same keys, same order, same values
    assert json.dumps(x.mesh_figures()) == json.dumps(old_mesh_block(OLD))


def test_a_one_process_record_has_only_the_recorders_figures():
    x = RunExtra(footprint_err_m={"uav1": [0.1]}, flight_model={})
    assert list(x.to_dict()) == ["footprint_err_m", "flight_model"]
    assert RunExtra.from_dict({}).to_dict() == {}  # a record from before any extra figures


def test_an_old_record_file_loads_and_saves_byte_for_byte(scenario_dir, tmp_path):
    s = load_scenario(scenario_dir / "case2.toml")
    w = World(s)
    t = [0.0, s.step_s]
    # record.json as written before the extra figures were typed, with the mesh figures of a launch
    raw = {"scenario": s.raw, "scheme": "sequential", "t_s": t,
           "tracks": {v.id: {"states": [w.state(v.id).tolist()] * 2, "bank_rad": [0.0, 0.0]} for v in s.vehicles},
           "target_ne": np.zeros((len(s.targets), 2, 2)).tolist(), "first_plans": {},
           "stats": {v.id: {"solve_times_s": [0.01], "iterations": [9], "replans": 1, "failed_solves": 0,
                            "fallbacks": 0, "safe_loiters": 0, "unconverged": 0} for v in s.vehicles},
           "wall_s": 1.0, "limit_violations": {}, "speed_saturations": {}, "extra": OLD}
    path = tmp_path / "record.json"
    path.write_text(json.dumps(raw))
    rec = load_record(path)
    assert rec.extra.logs == "/tmp/cloverleaf-launch-x" and rec.extra.vehicle_events["uav1"]["heartbeats"]
    assert json.dumps(record_to_dict(rec)) == path.read_text()
