"""Compile an NLP's CasADi functions to C once, cache the shared library, reuse it.

CasADi's SX virtual machine spends most of a solve evaluating the Lagrangian Hessian;
the same expressions compiled with gcc run several times faster. Compiling takes
seconds, so the library is cached under a key made from the generated C source (any
change of structure or CasADi version gives a new key). Several processes may start at
once: one compiles (under a lock on the cache entry) into a temporary file and renames it
into place atomically; the others wait for it.
If no compiler is available the SX solver is used and a warning says so.
"""

from __future__ import annotations

import fcntl
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import casadi as ca

log = logging.getLogger(__name__)

CC_FLAGS = ["-O2", "-fPIC", "-shared"]


def cache_dir() -> Path:
    root = os.environ.get("CLOVERLEAF_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "cloverleaf"
    )
    path = Path(root)
    path.mkdir(parents=True, exist_ok=True)
    return path


def compiled_solver(solver: ca.Function, opts: dict[str, Any], what: str = "") -> ca.Function:
    """The same NLP solver with its functions loaded from a cached compiled library."""
    compiler = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        log.warning("no C compiler found: solving with CasADi's SX virtual machine (slower)")
        return solver
    with tempfile.TemporaryDirectory() as tmp:
        c_name = "dcnlp.c"
        cwd = os.getcwd()
        os.chdir(tmp)  # generate_dependencies writes into the working directory
        try:
            solver.generate_dependencies(c_name)
        finally:
            os.chdir(cwd)
        source = Path(tmp, c_name).read_bytes()
        version = str(getattr(ca, "__version__", ""))
        key = hashlib.sha256(source + version.encode() + " ".join(CC_FLAGS).encode()).hexdigest()[:16]
        lib = cache_dir() / f"dcnlp_{key}.so"
        if not lib.exists() and not _compile_once(compiler, Path(tmp, c_name), lib, what or solver.name()):
            return solver
    return ca.nlpsol(solver.name(), "ipopt", str(lib), opts)


def _compile_once(compiler: str, source: Path, lib: Path, what: str) -> bool:
    """Compile `source` into `lib` unless another process is doing it: processes started
    together (a launch of N agents) take a lock on the cache entry, and the ones that
    wait find the library built instead of compiling it side by side on the same cores."""
    with open(lib.with_suffix(".lock"), "w") as lock:
        start = time.monotonic()
        fcntl.flock(lock, fcntl.LOCK_EX)  # blocks while another process compiles this entry
        if lib.exists():
            log.info("NLP functions %s were compiled by another process (waited %.1f s)", lib.name,
                     time.monotonic() - start)
            return True
        log.warning("compiling the NLP functions of %s to %s (once per problem structure and machine; "
                    "15-60 s)", what, lib)
        partial = lib.with_suffix(f".{os.getpid()}.tmp")
        result = subprocess.run([compiler, *CC_FLAGS, str(source), "-o", str(partial), "-lm"],
                                capture_output=True, text=True)
        if result.returncode != 0:
            log.warning("compiling the NLP failed, using the SX solver: %s", result.stderr[-500:])
            partial.unlink(missing_ok=True)
            return False
        os.replace(partial, lib)
        log.warning("compiled %s in %.0f s", lib.name, time.monotonic() - start)
        return True
