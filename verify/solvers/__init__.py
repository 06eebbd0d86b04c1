"""Solver backends. ``solve(problem, options)`` dispatches on ``options.solver``."""

from __future__ import annotations

import cvxpy as cp

from verify.solvers.base import BackendResult, SolverOptions, SolveStatus

__all__ = ["BackendResult", "SolverOptions", "SolveStatus", "solve", "BACKENDS"]

BACKENDS = ("clarabel", "scs")


def solve(problem: cp.Problem, options: SolverOptions) -> BackendResult:
    if options.solver == "clarabel":
        from verify.solvers import clarabel_backend as backend
    elif options.solver == "scs":
        from verify.solvers import scs_backend as backend
    else:
        raise ValueError(f"unknown solver {options.solver!r}; choose one of {', '.join(BACKENDS)}")
    return backend.solve(problem, options)
