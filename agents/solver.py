"""The solver pair every planner uses: IPOPT through CasADi, one instance for cold starts
and one for warm starts, compiled to C and cached when a compiler is there.

A solve never raises: an evaluation error inside CasADi comes back as a failed outcome
with the error as its status, so the caller decides the fallback.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca

from cloverleaf.agents.codegen import CompileJob, library_for

log = logging.getLogger(__name__)

COLD_MAX_ITER = 500  # a cold start is far from the answer: it may take more iterations than a replan


def ipopt_options(max_iter: int, max_wall_s: float) -> dict[str, Any]:
    return {
        "print_time": False,
        "calc_lam_p": False,  # parametric sensitivities: unused, and ~0.3 ms a solve
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": max_iter,
        "ipopt.max_wall_time": max_wall_s,
        "ipopt.tol": 1e-5,
        "ipopt.acceptable_tol": 1e-3,
        "ipopt.acceptable_iter": 3,
        "ipopt.mu_strategy": "adaptive",
    }


@dataclass(frozen=True)
class SolveOutcome:
    """What IPOPT returned: the raw solution (None after an evaluation error) and its stats."""

    sol: dict[str, Any] | None
    success: bool
    status: str
    iterations: int
    solve_time_s: float


class SolverPair:
    """Cold and warm IPOPT solvers of one NLP `{"x", "p", "f", "g"}`.

    `compiled`: load the functions from the compiled library; while it is being compiled
    (`background`) the SX functions solve, and the pair switches at the next solve after the
    library is ready (the log says when). `background=False` waits for the compiler."""

    def __init__(self, name: str, nlp: dict[str, Any], max_iter: int, max_wall_s: float, compiled: bool,
                 what: str = "", background: bool = True) -> None:
        opts = ipopt_options(max_iter, max_wall_s)
        # A warm start is close to the answer: reuse the previous multipliers too, which
        # roughly halves the iterations of a replan and keeps it near the last plan.
        self.name, self.what = name, what or name
        self.warm_opts = {**opts, "ipopt.warm_start_init_point": "yes"}
        self.cold_opts = {**opts, "ipopt.max_iter": max(max_iter, COLD_MAX_ITER)}
        self.cold = ca.nlpsol(name, "ipopt", nlp, self.cold_opts)
        self.warm = ca.nlpsol(name, "ipopt", nlp, self.warm_opts)
        self.compiled = False
        self.solves_before_compiled = 0  # solves flown with the SX functions while gcc ran
        self._job: CompileJob | None = None
        if compiled:
            job = library_for(self.cold, self.what, background)  # cold and warm share the functions
            if job is not None and job.finished:
                self._switch(job)
            elif job is not None:
                self._job = job

    def _switch(self, job: CompileJob) -> None:
        if not job.ok:
            log.warning("%s: no compiled library: solving with CasADi's SX virtual machine", self.what)
            return
        self.cold = ca.nlpsol(self.name, "ipopt", str(job.lib), self.cold_opts)
        self.warm = ca.nlpsol(self.name, "ipopt", str(job.lib), self.warm_opts)
        self.compiled = True
        if self.solves_before_compiled:
            log.warning("%s: compiled library %s ready after %.0f s: switched from the SX functions after %d "
                        "solve(s)", self.what, job.lib.name, time.monotonic() - job.started,
                        self.solves_before_compiled)

    def poll(self) -> None:
        """Switch to the compiled library if it has become ready."""
        if self._job is not None and self._job.finished:
            job, self._job = self._job, None
            self._switch(job)

    def wait_compiled(self, timeout_s: float | None = None) -> bool:
        """Wait for a background compile (for `cloverleaf prepare` and tests)."""
        if self._job is not None:
            self._job.wait(timeout_s)
        self.poll()
        return self.compiled

    def solve(self, warm: bool, **args: Any) -> SolveOutcome:
        """One solve; `warm` picks the warm-start solver (pass lam_x0/lam_g0 in `args`)."""
        self.poll()
        if self._job is not None:
            self.solves_before_compiled += 1
        solver = self.warm if warm else self.cold
        start = time.perf_counter()
        try:
            sol = solver(**args)
        except RuntimeError as exc:  # CasADi raises on evaluation errors (NaN in callbacks)
            return SolveOutcome(None, False, f"solver error: {exc}", 0, time.perf_counter() - start)
        elapsed = time.perf_counter() - start
        stats = solver.stats()
        return SolveOutcome(sol, bool(stats.get("success", False)), str(stats.get("return_status", "unknown")),
                            int(stats.get("iter_count", -1)), elapsed)
