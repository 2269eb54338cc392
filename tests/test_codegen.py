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
Planner(PlannerConfig(horizon_s=8.0, n_segments=4, max_iter=20))
"""


@pytest.mark.slow
def test_three_processes_on_an_empty_cache_compile_once(tmp_path):
    env = {**os.environ, "CLOVERLEAF_CACHE": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, "-c", BUILD], env=env, stderr=subprocess.PIPE, text=True)
             for _ in range(3)]
    logs = [p.communicate(timeout=600)[1] for p in procs]
    assert all(p.returncode == 0 for p in procs), logs
    text = "\n".join(logs)
    assert text.count("compiling the NLP functions") == 1, text
    assert text.count("were compiled by another process") == 2, text
    assert len(list(tmp_path.glob("dcnlp_*.so"))) == 1
