"""The compile cache: processes that start together on an empty cache compile each NLP
structure once; the others wait for it (slow: it runs gcc)."""

import os
import subprocess
import sys

import pytest

BUILD = """
import logging, sys
logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(message)s")
from cloverleaf.agents.planner import Planner
from cloverleaf.kernel.config import PlannerConfig
p = Planner(PlannerConfig(horizon_s=8.0, n_segments=4, max_iter=20))
assert p.solvers.wait_compiled(600), "no compiled library"
"""


@pytest.mark.slow
def test_three_processes_on_an_empty_cache_compile_once(tmp_path):
    env = {**os.environ, "CLOVERLEAF_CACHE": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, "-c", BUILD], env=env, stderr=subprocess.PIPE, text=True)
             for _ in range(3)]
    logs = [p.communicate(timeout=600)[1] for p in procs]
    assert all(p.returncode == 0 for p in procs), logs
    (compile_log,) = tmp_path.glob("dcnlp_*.log")  # what the compiler processes said
    text = compile_log.read_text()
    assert text.count("compiling the NLP functions") == 1, text
    assert text.count("were compiled by another process") <= 2, text
    assert len(list(tmp_path.glob("dcnlp_*.so"))) == 1
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob("*.c"))


@pytest.mark.slow
def test_an_empty_cache_plans_at_once_and_switches_to_the_same_plans(tmp_path, monkeypatch):
    """No one waits for the compiler: the first plan comes from the SX functions, the
    compiled library is swapped in when it is ready, and it plans the same."""
    import numpy as np

    from cloverleaf.agents.planner import Planner
    from cloverleaf.kernel.config import PlannerConfig
    from cloverleaf.kernel.plan import TargetTrack

    monkeypatch.setenv("CLOVERLEAF_CACHE", str(tmp_path))
    cfg = PlannerConfig(horizon_s=8.0, n_segments=4, max_iter=50)
    x0, track, wind = np.array([-300.0, 0.0, 20.0, 0.0]), [TargetTrack((0.0, 0.0), (0.0, 0.0), 0.0)], np.zeros(2)
    early = Planner(cfg)
    first = early.solve(x0, 0.0, track, wind)
    assert first.success and not early.solvers.compiled and early.solvers.solves_before_compiled == 1
    assert early.solvers.wait_compiled(600) and list(tmp_path.glob("dcnlp_*.so"))
    again = early.solve(x0, 0.0, track, wind)  # now through the compiled library
    sx = Planner(PlannerConfig(horizon_s=8.0, n_segments=4, max_iter=50, compiled=False)).solve(x0, 0.0, track, wind)
    assert np.array_equal(again.plan.states, sx.plan.states) and np.array_equal(first.plan.states, sx.plan.states)
    assert Planner(cfg).solvers.compiled  # a later planner loads it at once
