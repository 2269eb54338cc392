"""Scenario input nobody meant to write: ids with a trailing newline, names that print as
lies, files that never end or are nested past any need; each refused with the field or the
file named, quickly, and never with a traceback."""

import os
import subprocess
import sys
import threading

import pytest

from cloverleaf.kernel.file_limits import MAX_DEPTH, SCENARIO_MAX_BYTES
from cloverleaf.kernel.scenario import ScenarioError, load_scenario

ONE = """
duration_s = 10.0
name = {name}
[[vehicles]]
id = {vid}
initial = {{ north_m = 0.0, east_m = 0.0, speed_m_s = 20.0 }}
[[vehicles]]
id = "uav2"
initial = {{ north_m = 50.0, east_m = 0.0, speed_m_s = 20.0 }}
[[targets]]
id = "tgt1"
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_a_well_formed_file_still_loads(tmp_path):
    s = load_scenario(write(tmp_path, ONE.format(name='"ok"', vid='"uav1"')))
    assert [v.id for v in s.vehicles] == ["uav1", "uav2"]


@pytest.mark.parametrize("vid", ['"uav1\\n"', '"uav2\\n"', '"uav1\\r\\n"', '" uav1"', '"uav1/x"'])
def test_an_id_is_anchored_for_real(tmp_path, vid):
    with pytest.raises(ScenarioError, match=r"vehicles\[0\]\.id: must be"):
        load_scenario(write(tmp_path, ONE.format(name='"ok"', vid=vid)))


def test_the_name_rule_itself_has_no_trailing_newline_hole():
    from cloverleaf.kernel.tables import NAME_RE

    assert NAME_RE.match("uav1") and not NAME_RE.match("uav1\n") and not NAME_RE.match("uav1\n\n")


@pytest.mark.parametrize("name", ['"evil\\u202Eliam"', '"a\\u0000b"', '"bell\\u0007"', '"tab\\tname"'])
def test_names_are_printable_text(tmp_path, name):
    with pytest.raises(ScenarioError, match="name: must be printable text"):
        load_scenario(write(tmp_path, ONE.format(name=name, vid='"uav1"')))


def test_deep_nesting_is_refused_not_a_recursion_error(tmp_path):
    deep = "x = " + "[" * 100_000 + "]" * 100_000 + "\n"
    with pytest.raises(ScenarioError, match=f"nested deeper than {MAX_DEPTH}"):
        load_scenario(write(tmp_path, deep + ONE.format(name='"ok"', vid='"uav1"')))
    modest = "x = " + "[" * (MAX_DEPTH + 2) + "]" * (MAX_DEPTH + 2) + "\n"
    with pytest.raises(ScenarioError, match=f"nested deeper than {MAX_DEPTH}"):
        load_scenario(write(tmp_path, modest + ONE.format(name='"ok"', vid='"uav1"')))


def test_a_huge_file_is_refused_before_it_is_read(tmp_path):
    p = tmp_path / "huge.toml"
    with open(p, "wb") as f:
        f.truncate(50 << 20)  # 50 MB, sparse: nothing is written
    with pytest.raises(ScenarioError, match=f"at most {SCENARIO_MAX_BYTES}"):
        load_scenario(p)


def test_a_device_is_refused():
    with pytest.raises(ScenarioError, match="not a regular file"):
        load_scenario("/dev/zero")


def test_a_fifo_is_refused_without_hanging(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    result = {}

    def load():
        try:
            load_scenario(fifo)
        except ScenarioError as exc:
            result["error"] = str(exc)

    t = threading.Thread(target=load, daemon=True)
    t.start()
    t.join(10.0)
    if t.is_alive():  # unblock the reader before failing
        with open(fifo, "w"):
            pass
        pytest.fail("loading a FIFO hung")
    assert "not a regular file" in result["error"]


def test_the_cli_says_it_in_one_line(tmp_path):
    p = write(tmp_path, ONE.format(name='"ok"', vid='"uav1\\n"'))
    out = subprocess.run([sys.executable, "-m", "cloverleaf.cli", "run", str(p)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines()[-1].startswith(f"cloverleaf: {p}: vehicles[0].id")
