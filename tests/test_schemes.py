"""Every registered coordination scheme: its rules on a toy team (fast), and case 4 flown
through it in one process and over the mesh (slow; lockstep reproduces the one-process
run exactly, so any disagreement between the two readings of a scheme shows)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from cloverleaf.closed_loop import run_closed_loop
from cloverleaf.coordinator import Round, Scheme, make_scheme, scheme_names
from cloverleaf.kernel.plan import Plan
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.sim.reporting.summary import summarize

TEAM = ("a", "b", "c")
FLOORS = {"sequential": (0.95, 0.03), "consensus": (0.95, 0.05), "central": (0.95, 0.03)}


def tagged(tag: str) -> Plan:
    """A plan whose start time carries a label, so a test can see who saw what."""
    return Plan(np.array([float(len(tag)), len(tag) + 1.0]), np.ones((2, 4)), np.zeros((2, 2)), (0.0, 0.0), 100.0)


def run_toy_cycle(scheme: Scheme, previous: dict[str, Plan]) -> tuple[dict[str, Plan], list[tuple[str, list[float]]]]:
    seen: list[tuple[str, list[float]]] = []
    counter = iter(range(10, 100))

    def solve(aid, peers):
        seen.append((aid, [p.start_s for p in peers]))
        return tagged("x" * next(counter))

    return scheme.cycle(TEAM, previous, solve), seen


def test_sequential_is_block_coordinate_descent():
    s = make_scheme("sequential")
    prev = {a: tagged("p" * (i + 1)) for i, a in enumerate(TEAM)}  # start times 1, 2, 3
    plans, seen = run_toy_cycle(s, prev)
    # a sees last cycle's b, c; b sees this cycle's a and last cycle's c; c sees this cycle's a, b
    assert seen == [("a", [2.0, 3.0]), ("b", [10.0, 3.0]), ("c", [10.0, 11.0])]
    assert [s.round(TEAM, k, 0).waits_for for k in range(3)] == [(), ("a",), ("a", "b")]
    assert s.schedule_offset_s(2, 3, 2.0) == pytest.approx(4.0 / 3.0)
    assert {a: p.start_s for a, p in plans.items()} == {"a": 10.0, "b": 11.0, "c": 12.0}


def test_consensus_rounds_see_only_the_previous_round():
    s = make_scheme("consensus", rounds=2)
    prev = {a: tagged("p" * (i + 1)) for i, a in enumerate(TEAM)}
    plans, seen = run_toy_cycle(s, prev)
    # round 0: everyone from last cycle; round 1: the odd half (b) re-plans on round 0's a and c,
    # a and c carry their round-0 plans forward
    assert seen == [("a", [2.0, 3.0]), ("b", [1.0, 3.0]), ("c", [1.0, 2.0]), ("b", [10.0, 12.0])]
    assert s.round(TEAM, 0, 1) == Round(replans=False, waits_for=("b", "c"), against=0)
    assert {a: p.start_s for a, p in plans.items()} == {"a": 10.0, "b": 13.0, "c": 12.0}
    assert s.final_round == 1


def test_a_first_cycle_starts_from_nothing():
    plans, seen = run_toy_cycle(make_scheme("sequential"), {})
    assert seen[0] == ("a", []) and len(plans) == 3


def test_unknown_scheme_is_named():
    with pytest.raises(ValueError, match="unknown scheme 'anarchy'"):
        make_scheme("anarchy")


@pytest.fixture(scope="module")
def case4(scenario_dir):
    return load_scenario(scenario_dir / "case4.toml")


@pytest.mark.slow
@pytest.mark.parametrize("name", scheme_names())
def test_case4_through_every_scheme_in_one_process_and_over_the_mesh(name, case4, scenario_dir, tmp_path):
    one = summarize(run_closed_loop(case4.with_scheme(name)))
    floor, ceiling = FLOORS.get(name, (0.9, 0.1))
    assert one["scheme"] == name and one["coverage"] >= floor and one["overlap"] <= ceiling
    js = tmp_path / "launch.json"
    proc = subprocess.run([sys.executable, "-m", "cloverleaf.cli", "launch", str(scenario_dir / "case4.toml"),
                           "--scheme", name, "--quiet", "--json", str(js)], capture_output=True, text=True, timeout=300)
    if not make_scheme(name).distributed:  # launch offers only the distributed schemes
        assert proc.returncode == 2 and "invalid choice" in proc.stderr
        return
    assert proc.returncode == 0, proc.stderr[-3000:]
    mesh = json.loads(js.read_text())
    assert mesh["mesh"]["missing_plans"] == 0 and mesh["mesh"]["failures"] == {}
    # the same scheme object drives both: lockstep over the mesh is the one-process run
    assert (mesh["coverage"], mesh["overlap"], mesh["replans"]) == (one["coverage"], one["overlap"], one["replans"])
