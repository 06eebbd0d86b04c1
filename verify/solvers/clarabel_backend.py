"""Clarabel, through cvxpy's problem data (:func:`solve`) or given its conic data directly
(:func:`solve_conic`), keeping Clarabel's raw status.

The one status map below is the only place a Clarabel status becomes a formcert status; anything
not listed (including ``AlmostSolved``) is not SOLVED.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from verify.solvers.base import BackendResult, SolverOptions, SolveStatus

if TYPE_CHECKING:
    import cvxpy as cp

__all__ = ["STATUS_MAP", "solve", "solve_conic", "solve_conic_with_dual", "version"]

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


def _settings(options: SolverOptions) -> dict[str, float]:
    return {"time_limit": float(options.time_limit), "tol_gap_abs": options.tolerance,
            "tol_gap_rel": options.tolerance, "tol_feas": options.tolerance}


def solve_conic(q, a_matrix, b, cones: list[tuple[str, int]],
                options: SolverOptions) -> tuple[BackendResult, object | None]:
    result, x, _ = solve_conic_with_dual(q, a_matrix, b, cones, options)
    return result, x


def solve_conic_with_dual(q, a_matrix, b, cones: list[tuple[str, int]],
                          options: SolverOptions) -> tuple[BackendResult, object | None, object | None]:
    """Minimise :math:`q^T x` subject to :math:`A x + s = b`, :math:`s \\in K`, with Clarabel directly.

    Parameters
    ----------
    q : numpy.ndarray
    a_matrix : scipy.sparse.csc_matrix
    b : numpy.ndarray
    cones : list of (kind, size)
        In row order: ``("zero", m)``, ``("nonneg", m)`` or ``("psd", n)`` (Clarabel's scaled upper
        triangle of an n x n matrix, column by column, off-diagonal entries times sqrt(2)).

    Returns
    -------
    (BackendResult, numpy.ndarray or None, numpy.ndarray or None)
        The primal solution only when the status is SOLVED; the dual vector z when SOLVED or infeasible (then
        a certificate: :math:`A^T z = 0`, :math:`b^T z < 0`, :math:`z \\in K^*`; :func:`solve_conic` drops it).
    """
    import clarabel
    import numpy as np
    import scipy.sparse as sps

    start = time.perf_counter()
    kinds = {"zero": clarabel.ZeroConeT, "nonneg": clarabel.NonnegativeConeT, "psd": clarabel.PSDTriangleConeT}
    settings = clarabel.DefaultSettings()
    settings.verbose = bool(options.verbose)
    for key, value in _settings(options).items():
        setattr(settings, key, value)
    n = a_matrix.shape[1]
    try:
        solver = clarabel.DefaultSolver(sps.csc_matrix((n, n)), np.asarray(q, dtype=float), a_matrix,
                                        np.asarray(b, dtype=float), [kinds[k](m) for k, m in cones if m], settings)
        raw = solver.solve()
        raw_status = str(raw.status).split(".")[-1]
        status = STATUS_MAP.get(raw_status, SolveStatus.ERROR)
        x = np.asarray(raw.x, dtype=float) if status is SolveStatus.SOLVED else None
        z = np.asarray(raw.z, dtype=float) if status in (SolveStatus.SOLVED, SolveStatus.INFEASIBLE) else None
        objective = float(raw.obj_val) if status is SolveStatus.SOLVED else None
        iterations, message = int(getattr(raw, "iterations", 0)), ""
    except (ValueError, ArithmeticError, RuntimeError, TypeError) as exc:
        raw_status, status, objective, iterations, message = "exception", SolveStatus.ERROR, None, None, str(exc)
        x = z = None
    return BackendResult("clarabel", version(), status, raw_status, time.perf_counter() - start, iterations,
                         objective, message), x, z


def solve(problem: cp.Problem, options: SolverOptions) -> BackendResult:
    """Solve ``problem`` with Clarabel; variable values are set only when a solution is present."""
    import cvxpy as cp  # here, not at the top: `verify roa` never loads cvxpy unless it solves through it
    from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL

    start = time.perf_counter()
    try:
        data, chain, inverse = problem.get_problem_data(cp.CLARABEL)
        opts = _settings(options)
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
