"""Clarabel through cvxpy's problem data, keeping Clarabel's raw status.

The one status map below is the only place a Clarabel status becomes a formcert status; anything
not listed (including ``AlmostSolved``) is not SOLVED.
"""

from __future__ import annotations

import time

import cvxpy as cp

from verify.solvers.base import BackendResult, SolverOptions, SolveStatus

__all__ = ["STATUS_MAP", "solve", "version"]

STATUS_MAP: dict[str, SolveStatus] = {
    "Solved": SolveStatus.SOLVED,
    "AlmostSolved": SolveStatus.INACCURATE,
    "PrimalInfeasible": SolveStatus.INFEASIBLE,
    "AlmostPrimalInfeasible": SolveStatus.INACCURATE,
    "DualInfeasible": SolveStatus.UNBOUNDED,
    "AlmostDualInfeasible": SolveStatus.INACCURATE,
    "MaxIterations": SolveStatus.ITERATION_LIMIT,
    "MaxTime": SolveStatus.TIME_LIMIT,
    "NumericalError": SolveStatus.ERROR,
    "InsufficientProgress": SolveStatus.INACCURATE,
    "CallbackTerminated": SolveStatus.ERROR,
    "Unsolved": SolveStatus.ERROR,
}


def version() -> str:
    import clarabel

    return str(getattr(clarabel, "__version__", "unknown"))


def solve(problem: cp.Problem, options: SolverOptions) -> BackendResult:
    """Solve ``problem`` with Clarabel; variable values are set only when a solution is present."""
    from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL

    start = time.perf_counter()
    try:
        data, chain, inverse = problem.get_problem_data(cp.CLARABEL)
        opts = {"time_limit": float(options.time_limit), "tol_gap_abs": options.tolerance,
                "tol_gap_rel": options.tolerance, "tol_feas": options.tolerance}
        raw = CLARABEL().solve_via_data(data, False, options.verbose, opts)
        raw_status = str(raw.status).split(".")[-1]
        status = STATUS_MAP.get(raw_status, SolveStatus.ERROR)
        if status is SolveStatus.SOLVED:  # values of an unsolved program are never looked at
            if getattr(inverse[-1], "solver_options", {}) is None:
                inverse[-1].solver_options = opts
            problem.unpack_results(raw, chain, inverse)
        objective = float(raw.obj_val) if status is SolveStatus.SOLVED else None
        iterations = int(getattr(raw, "iterations", 0))
        message = ""
    except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
        raw_status, status, objective, iterations, message = "exception", SolveStatus.ERROR, None, None, str(exc)
    return BackendResult("clarabel", version(), status, raw_status, time.perf_counter() - start, iterations,
                         objective, message)
