"""Dropped and refused counts reach the people: the printed summary and the report page."""

import dataclasses

import pytest

from cloverleaf.closed_loop import run_closed_loop
from cloverleaf.kernel.scenario import load_scenario
from cloverleaf.sim.reporting.summary import summarize
from cloverleaf.text import format_summary


@pytest.fixture(scope="module")
def record(scenario_dir):
    s = load_scenario(scenario_dir / "case2.toml")
    return run_closed_loop(dataclasses.replace(s, duration_s=10.0))


def test_a_run_over_the_mesh_says_what_was_dropped_and_why(record, tmp_path):
    record.extra.sim_refused = {"rate limit": 1200, "implausible: time outside the mission": 1}
    record.extra.agent_refused = {"uav1": {"implausible: final tick before the mission's end": 1}}
    summary = summarize(record)
    text = format_summary(summary)
    assert "dropped messages: sim 1201, uav1 1" in text
    assert "sim: rate limit 1200, implausible: time outside the mission 1" in text
    from cloverleaf.sim.reporting.report import write_report

    page = write_report(record, tmp_path, summary).read_text()
    assert "## Messages dropped at the door" in page and "| sim | 1201 |" in page


def test_a_one_process_run_has_no_mesh_to_drop_from(record):
    record.extra.sim_refused = record.extra.agent_refused = None
    summary = summarize(record)
    assert "refused" not in summary and "dropped messages" not in format_summary(summary)
