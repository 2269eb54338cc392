"""Compile an NLP's CasADi functions to C once, cache the shared library, reuse it.

CasADi's SX virtual machine spends most of a solve evaluating the Lagrangian Hessian;
the same expressions compiled with gcc run about twice as fast. Compiling takes a minute
or more on a small machine (several under load), so nobody waits for it: a planner whose
library is not in the cache plans with the SX functions from its first cycle, and switches
when the library is there (the same plans). gcc runs in a compiler process of its own
(`codegen.main`) at the lowest priority, detached, so the
library is finished and cached even if the process that asked for it ends first.

The library is cached under a key made from the generated C source (any change of
structure or CasADi version gives a new key). Processes that start together each start a
compiler process; those take a lock on the cache entry in turn, and all but the first
find the library built. If no compiler is available the SX solver is used and a warning
says so. `cloverleaf prepare` compiles in the foreground instead.
"""

from __future__ import annotations

import fcntl
import hashlib
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import casadi as ca

log = logging.getLogger(__name__)

CC_FLAGS = ["-O2", "-fPIC", "-shared"]
COMPILE_TIMEOUT_S = 1800.0  # a compiler process that has not finished by then has failed
WORKER = "import sys; from cloverleaf.agents.codegen import main; sys.exit(main(sys.argv[1:]))"


def cache_dir() -> Path:
    root = os.environ.get("CLOVERLEAF_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "cloverleaf"
    )
    path = Path(root)
    path.mkdir(parents=True, exist_ok=True)
    return path


def _compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")


class CompileJob:
    """The compiled library of one NLP: in the cache already, compiled in the foreground,
    or being compiled by a compiler process (`finished` turns true when it is done)."""

    def __init__(self, lib: Path, ok: bool | None = None) -> None:
        self.lib = lib
        self.ok = ok  # None while it compiles; then whether the library is there
        self.started = time.monotonic()
        self._thread: threading.Thread | None = None

    @property
    def finished(self) -> bool:
        return self.ok is not None

    def watch(self, proc: subprocess.Popen[bytes]) -> None:
        def work() -> None:
            deadline = time.monotonic() + COMPILE_TIMEOUT_S
            while not self.lib.exists() and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.5)
            if proc.poll() is None and not self.lib.exists():
                log.warning("the compiler process for %s took over %.0f s: staying with the SX solver",
                            self.lib.name, COMPILE_TIMEOUT_S)
            self.ok = self.lib.exists()

        self._thread = threading.Thread(target=work, daemon=True, name=f"compile-{self.lib.stem}")
        self._thread.start()

    def wait(self, timeout_s: float | None = None) -> bool:
        if self._thread is not None:
            self._thread.join(timeout_s)
        return bool(self.ok)


def library_for(solver: ca.Function, what: str = "", background: bool = True) -> CompileJob | None:
    """The compiled library of `solver`'s functions: from the cache, or compiled now
    (`background`: by a detached compiler process at the lowest priority, while the caller
    goes on). None when there is no C compiler."""
    if _compiler() is None:
        log.warning("no C compiler found: solving with CasADi's SX virtual machine (slower)")
        return None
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
    if lib.exists():
        return CompileJob(lib, ok=True)
    c_file = lib.with_suffix(".c")
    if not c_file.exists():  # written once, atomically: a compiler process may be reading it
        partial = lib.with_suffix(f".{os.getpid()}.{threading.get_ident()}.c.tmp")
        partial.write_bytes(source)
        os.replace(partial, c_file)
    job = CompileJob(lib)
    if not background:
        job.ok = compile_library(c_file, lib, what or solver.name())
        return job
    log.warning("%s: the compiled library is not in the cache: planning with CasADi's SX functions while it "
                "compiles in the background at low priority (once per problem structure and machine; log %s)",
                what or solver.name(), lib.with_suffix(".log"))
    with open(lib.with_suffix(".log"), "ab") as out:
        proc = subprocess.Popen([sys.executable, "-c", WORKER, str(c_file), str(lib), what or solver.name()],
                                stdin=subprocess.DEVNULL, stdout=out, stderr=out, start_new_session=True,
                                preexec_fn=_lowest_priority)
    job.watch(proc)
    return job


COMPILER_NICE = 10  # low enough to yield to every planner; 19 would starve it for an hour on a busy machine


def _lowest_priority() -> None:
    os.nice(COMPILER_NICE)  # in the compiler process: the planners and the simulator come first


def compile_library(source: Path, lib: Path, what: str) -> bool:
    """Compile `source` into `lib` unless another process is doing it or has done it: the
    compilers of processes started together take a lock on the cache entry in turn, and
    the ones that wait find the library built instead of compiling it again."""
    compiler = _compiler()
    if compiler is None:
        return False
    with open(lib.with_suffix(".lock"), "w") as lock:
        start = time.monotonic()
        fcntl.flock(lock, fcntl.LOCK_EX)  # blocks while another process compiles this entry
        if lib.exists():
            log.info("NLP functions %s were compiled by another process (waited %.1f s)", lib.name,
                     time.monotonic() - start)
            source.unlink(missing_ok=True)
            return True
        for stale in lib.parent.glob(f"{lib.stem}.*.tmp"):  # left by a compiler that was killed
            stale.unlink(missing_ok=True)
        log.warning("compiling the NLP functions of %s to %s", what, lib)
        partial = lib.with_suffix(f".{os.getpid()}.tmp")
        result = subprocess.run([compiler, *CC_FLAGS, str(source), "-o", str(partial), "-lm"],
                                capture_output=True, text=True)
        if result.returncode != 0:
            log.warning("compiling the NLP failed, staying with the SX solver: %s", result.stderr[-500:])
            partial.unlink(missing_ok=True)
            return False
        os.replace(partial, lib)
        source.unlink(missing_ok=True)
        log.warning("compiled %s in %.0f s", lib.name, time.monotonic() - start)
        return True


def main(argv: list[str]) -> int:
    """The compiler process (`WORKER`): compile SOURCE into LIB [for WHAT]."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s pid %(process)d: %(message)s")
    source, lib = Path(argv[0]), Path(argv[1])
    return 0 if compile_library(source, lib, argv[2] if len(argv) > 2 else lib.stem) else 1
