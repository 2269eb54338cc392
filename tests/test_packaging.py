"""One installed package, a core that an agent can fly with, and extras that say what to
install when they are missing."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "cloverleaf.cli"]
EXTRAS = ("jsbsim", "foxglove", "matplotlib", "simplekml", "markdown", "cryptography")
# installed as a site customisation, it makes the extras' libraries unimportable in this
# process and in every child it starts (the launcher passes its environment on)
BLOCKER = f"""
import importlib.abc, sys
class _NoExtras(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {EXTRAS!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None
sys.meta_path.insert(0, _NoExtras())
"""


@pytest.fixture
def core_only(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(BLOCKER)
    import os

    return {**os.environ, "PYTHONPATH": str(site)}


def run(args, env, cwd, timeout=600):
    return subprocess.run([*CLI, *args], env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def test_the_blocker_blocks(core_only, tmp_path):
    out = subprocess.run([sys.executable, "-c", "import matplotlib"], env=core_only, capture_output=True, text=True)
    assert out.returncode != 0 and "No module named 'matplotlib'" in out.stderr


@pytest.mark.parametrize(("args", "extra"), [
    (["run", "scenarios/case4_j3cub.toml"], "sim"),
    (["run", "scenarios/case2.toml", "--plot", "{tmp}/x.png"], "report"),
    (["certs", "{tmp}/certs", "--agents", "uav1"], "tls"),
])
def test_a_missing_extra_is_one_line_naming_the_install(core_only, tmp_path, args, extra):
    out = run([a.replace("{tmp}", str(tmp_path)) for a in args], core_only, ROOT)
    assert out.returncode == 2, out.stderr[-2000:]
    lines = [line for line in out.stderr.splitlines() if line.startswith("cloverleaf:")]
    assert len(lines) == 1 and f"pip install 'cloverleaf[{extra}]'" in lines[0], out.stderr[-2000:]
    assert "Traceback" not in out.stderr


def test_agent_help_on_a_core_install(core_only):
    out = run(["agent", "--help"], core_only, ROOT, timeout=120)
    assert out.returncode == 0 and "--id" in out.stdout


@pytest.mark.slow
def test_a_core_install_launches_case4(core_only, tmp_path):
    out = run(["launch", "scenarios/case4.toml", "--quiet", "--json", str(tmp_path / "s.json")], core_only, ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    import json

    assert json.loads((tmp_path / "s.json").read_text())["coverage"] > 0.9


@pytest.mark.slow
def test_the_wheel_holds_one_top_level_package(tmp_path):
    out = subprocess.run([sys.executable, "-m", "build", "--wheel", "--outdir", str(tmp_path), str(ROOT)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    (wheel,) = tmp_path.glob("cloverleaf-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"cloverleaf"}
    top_level = next(n for n in names if n.endswith("top_level.txt"))
    assert zipfile.ZipFile(wheel).read(top_level).decode().split() == ["cloverleaf"]
    # every module of the design card's folders is in it, under cloverleaf/
    for folder in ("agents", "coordinator", "kernel", "protocol", "sim"):
        for path in (ROOT / folder).rglob("*.py"):
            assert f"cloverleaf/{path.relative_to(ROOT).as_posix()}" in names, path
