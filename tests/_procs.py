"""The processes a test module started, found by a marker in their environment (every
child inherits it, orphans included; other cloverleaf processes on the machine do not).
A detached NLP compiler (and the gcc it runs) is not counted: it is meant to outlive."""

import os
import signal
import subprocess
import time
from pathlib import Path


class Marked:
    def __init__(self, name: str) -> None:
        # one name per test module: a second Marked of the same name would re-mark every later
        # child, and the first module would find none of its own
        if name in os.environ:
            raise RuntimeError(f"{name} is already a test-run marker: give each module its own")
        self.marker = f"{name}={os.getpid()}-{time.time_ns()}".encode()
        os.environ[name] = self.marker.decode().split("=", 1)[1]

    def processes(self) -> list[int]:
        found = []
        for proc in Path("/proc").iterdir():
            if not proc.name.isdigit() or int(proc.name) == os.getpid():
                continue
            try:
                env = (proc / "environ").read_bytes().split(b"\0")
            except OSError:  # gone meanwhile, or not ours to read
                continue
            if self.marker in env and not self._compiler(proc):
                found.append(int(proc.name))
        return found

    @staticmethod
    def _compiler(proc: Path) -> bool:
        """A detached NLP compiler (agents/codegen.py) outlives its agent on purpose: it
        finishes the library for the next process. It and the gcc it runs are the only
        processes of ours niced above the tests themselves (codegen.COMPILER_NICE): the
        comparison is with our own nice, so that `nice pytest` still sees every child."""
        try:
            fields = (proc / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            return False
        # /proc/PID/stat field 19, nice (the fields after the name start at 3)
        return int(fields[16]) > os.nice(0)

    def wait_gone(self, timeout: float = 10.0) -> list[int]:
        deadline = time.monotonic() + timeout
        while self.processes() and time.monotonic() < deadline:
            time.sleep(0.1)
        return self.processes()


def stop_all(procs: list[subprocess.Popen], grace_s: float = 15.0) -> None:
    """SIGTERM every process still running, then wait for each (killed after `grace_s`)."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
