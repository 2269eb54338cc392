from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="session")
def scenario_dir() -> Path:
    return SCENARIOS


@pytest.fixture
def vehicle(scenario_dir):
    from _vehicle import Vehicle

    v = Vehicle(scenario_dir)
    yield v
    v.close()
