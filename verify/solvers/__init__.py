"""Solver backends. ``solve(problem, options)`` dispatches on ``options.solver``."""

from __future__ import annotations

from typing import TYPE_CHECKING

from verify.solvers.base import BackendResult, SolverOptions, SolveStatus

if TYPE_CHECKING:  # cvxpy is imported by the backends when a cvxpy problem is solved (start-up time)
    import cvxpy as cp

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
