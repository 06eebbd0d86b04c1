"""Solver-independent result types of the numeric search (never trusted: the checker decides)."""

from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = ["SolveStatus", "SolverOptions", "BackendResult"]


class SolveStatus(enum.Enum):
    """formcert's view of a solve. Only ``SOLVED`` (an optimal, accurate answer) is usable."""

    SOLVED = "solved"
    INACCURATE = "inaccurate"
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    TIME_LIMIT = "time_limit"
    ITERATION_LIMIT = "iteration_limit"
    ERROR = "error"


@dataclass(frozen=True)
class SolverOptions:
    """Per-program options. ``time_limit`` is in seconds for one program."""


    solver: str = "clarabel"
    time_limit: float = 60.0
    verbose: bool = False
    tolerance: float = 1e-8
    retry_other: bool = True  # after an INACCURATE status, retry once with the other backend
    # "cvxpy": the problem goes through cvxpy's reductions; "direct": an SOS program hands its conic data
    # (zero, nonnegative and PSD-triangle cones) straight to Clarabel (no cvxpy import, no canonicalisation;
    # the roa search uses it; other programs fall back to cvxpy)
    interface: str = "cvxpy"


@dataclass(frozen=True)
class BackendResult:
    """What a backend returns; ``raw_status`` is the solver's own status string, kept verbatim."""

    solver: str
    solver_version: str
    status: SolveStatus
    raw_status: str
    solve_seconds: float
    iterations: int | None = None
    objective: float | None = None
    message: str = ""
