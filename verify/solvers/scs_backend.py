"""SCS through cvxpy's problem data, keeping SCS's raw status string.

The one status map below is the only place an SCS status becomes a formcert status;
``solved_inaccurate`` is not SOLVED.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from verify.solvers.base import BackendResult, SolverOptions, SolveStatus

if TYPE_CHECKING:
    import cvxpy as cp

__all__ = ["STATUS_MAP", "solve", "version"]

STATUS_MAP: dict[str, SolveStatus] = {
    "solved": SolveStatus.SOLVED,
    "solved_inaccurate": SolveStatus.INACCURATE,
    "infeasible": SolveStatus.INFEASIBLE,
    "infeasible_inaccurate": SolveStatus.INACCURATE,
    "unbounded": SolveStatus.UNBOUNDED,
    "unbounded_inaccurate": SolveStatus.INACCURATE,
    "unfinished": SolveStatus.TIME_LIMIT,
    "interrupted": SolveStatus.ERROR,
    "failure": SolveStatus.ERROR,
}


def version() -> str:
    import scs

    return str(getattr(scs, "__version__", "unknown"))


def solve(problem: cp.Problem, options: SolverOptions) -> BackendResult:
    import cvxpy as cp  # here, not at the top: `verify roa` never loads cvxpy unless it solves through it
    from cvxpy.reductions.solvers.conic_solvers.scs_conif import SCS

    start = time.perf_counter()
    try:
        data, chain, inverse = problem.get_problem_data(cp.SCS)
        opts = {"time_limit_secs": float(options.time_limit), "eps_abs": max(options.tolerance, 1e-9),
                "eps_rel": max(options.tolerance, 1e-9), "max_iters": 200_000}
        raw = SCS().solve_via_data(data, False, options.verbose, opts)
        raw_status = str(raw["info"]["status"]).lower()
        status = STATUS_MAP.get(raw_status, SolveStatus.ERROR)
        if status is SolveStatus.SOLVED:  # values of an unsolved program are never looked at
            if getattr(inverse[-1], "solver_options", {}) is None:
                inverse[-1].solver_options = opts
            problem.unpack_results(raw, chain, inverse)
        objective = float(raw["info"]["pobj"]) if status is SolveStatus.SOLVED else None
        iterations = int(raw["info"]["iter"])
        message = ""
    except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
        raw_status, status, objective, iterations, message = "exception", SolveStatus.ERROR, None, None, str(exc)
    return BackendResult("scs", version(), status, raw_status, time.perf_counter() - start, iterations,
                         objective, message)
