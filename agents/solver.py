"""The solver pair every planner uses: IPOPT through CasADi, one instance for cold starts
and one for warm starts, compiled to C and cached when a compiler is there.

A solve never raises: an evaluation error inside CasADi comes back as a failed outcome
with the error as its status, so the caller decides the fallback.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca

from cloverleaf.agents.codegen import compiled_solver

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
    """Cold and warm IPOPT solvers of one NLP `{"x", "p", "f", "g"}`."""

    def __init__(self, name: str, nlp: dict[str, Any], max_iter: int, max_wall_s: float, compiled: bool,
                 what: str = "") -> None:
        opts = ipopt_options(max_iter, max_wall_s)
        # A warm start is close to the answer: reuse the previous multipliers too, which
        # roughly halves the iterations of a replan and keeps it near the last plan.
        warm_opts = {**opts, "ipopt.warm_start_init_point": "yes"}
        cold_opts = {**opts, "ipopt.max_iter": max(max_iter, COLD_MAX_ITER)}
        cold = ca.nlpsol(name, "ipopt", nlp, cold_opts)
        warm = ca.nlpsol(name, "ipopt", nlp, warm_opts)
        if compiled:
            cold, warm = compiled_solver(cold, cold_opts, what), compiled_solver(warm, warm_opts, what)
        self.cold, self.warm = cold, warm

    def solve(self, warm: bool, **args: Any) -> SolveOutcome:
        """One solve; `warm` picks the warm-start solver (pass lam_x0/lam_g0 in `args`)."""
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
