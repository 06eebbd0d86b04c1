"""Quadratic Lyapunov functions: exact Lyapunov equation, Lyapunov LMI, common LMI for linear modes.

The exact equation :math:`A^T P + P A = -Q` is solved in rationals (it is linear in :math:`P`). The
LMIs are solved numerically (cvxpy), rounded to rationals and turned into ``lyapunov`` /
``common_lyapunov`` claims that :mod:`proofs.checker` decides.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from proofs.certificate import Claim, SystemSpec
from proofs.claims import CommonLyapunovClaimData, LyapunovClaimData
from proofs.exact_psd import ldl_psd
from proofs.polynomial import Polynomial
from verify.solvers import SolverOptions, SolveStatus, solve
from verify.sos.certify import CertificationResult, certify_claim

__all__ = ["lyapunov_equation_exact", "quadratic_form", "jacobian_at", "lyapunov_lmi", "common_quadratic_lyapunov",
           "LmiResult", "linear_system"]

RationalMatrix = list[list[Fraction]]


def lyapunov_equation_exact(a: Sequence[Sequence[Fraction]], q: Sequence[Sequence[Fraction]] | None = None
                            ) -> RationalMatrix:
    """Solve :math:`A^T P + P A = -Q` (default :math:`Q = I`) exactly; raises ValueError if singular.

    Gauss-Jordan elimination in :class:`fractions.Fraction` over the entries of P's upper triangle (no sympy:
    this is ``verify roa``'s default V at start-up).
    """
    n = len(a)
    A = [[Fraction(a[i][j]) for j in range(n)] for i in range(n)]
    Q = [[Fraction(int(i == j)) if q is None else Fraction(q[i][j]) for j in range(n)] for i in range(n)]
    unknowns = [(i, j) for i in range(n) for j in range(i, n)]
    column = {u: k for k, u in enumerate(unknowns)}

    def var(i: int, j: int) -> int:
        return column[(min(i, j), max(i, j))]

    rows: list[list[Fraction]] = []
    for i in range(n):
        for j in range(i, n):  # (A^T P + P A + Q)_ij = sum_k A_ki P_kj + P_ik A_kj + Q_ij, symmetric in (i, j)
            row = [Fraction(0)] * (len(unknowns) + 1)
            for k in range(n):
                row[var(k, j)] += A[k][i]
                row[var(i, k)] += A[k][j]
            row[-1] = -Q[i][j]
            rows.append(row)
    m = len(unknowns)
    pivot_row = 0
    for col in range(m):
        pivot = next((r for r in range(pivot_row, len(rows)) if rows[r][col] != 0), None)
        if pivot is None:
            continue
        rows[pivot_row], rows[pivot] = rows[pivot], rows[pivot_row]
        lead = rows[pivot_row][col]
        rows[pivot_row] = [v / lead for v in rows[pivot_row]]
        for r in range(len(rows)):
            if r != pivot_row and rows[r][col] != 0:
                f = rows[r][col]
                rows[r] = [v - f * w for v, w in zip(rows[r], rows[pivot_row], strict=True)]
        pivot_row += 1
    if any(all(v == 0 for v in row[:-1]) and row[-1] != 0 for row in rows):
        raise ValueError("Lyapunov equation has no solution (A has eigenvalues summing to zero)")
    if pivot_row < m:
        raise ValueError("Lyapunov equation has no unique solution")
    out = [[Fraction(0)] * n for _ in range(n)]
    for k, (i, j) in enumerate(unknowns):
        out[i][j] = out[j][i] = rows[k][-1]
    return out


def quadratic_form(p: Sequence[Sequence[Fraction]], coords: Sequence[Polynomial]) -> Polynomial:
    """:math:`\\sum_{ij} P_{ij} \\xi_i \\xi_j` for polynomial coordinates :math:`\\xi`."""
    total = coords[0] * 0
    for i, xi in enumerate(coords):
        for j, xj in enumerate(coords):
            if p[i][j]:
                total = total + (xi * xj).scale(p[i][j])
    return total


def jacobian_at(system: SystemSpec, point: dict[str, Fraction]) -> RationalMatrix:
    """Exact Jacobian of a polynomial system at a rational point (states and parameters)."""
    return [[f.diff(x).evaluate(point) for x in system.states] for f in system.dynamics]


def linear_system(a: Sequence[Sequence[Fraction]], names: Sequence[str] | None = None) -> SystemSpec:
    n = len(a)
    names = tuple(names or [f"x{i + 1}" for i in range(n)])
    xs = [Polynomial.variable(names, v) for v in names]
    dyn = tuple(sum((xs[j].scale(Fraction(a[i][j])) for j in range(n)), Polynomial.zero(names)) for i in range(n))
    return SystemSpec(names, (), dyn, tuple(Fraction(0) for _ in names))


@dataclass(frozen=True)
class LmiResult:
    """A numeric LMI solution, its rational rounding, and the exact check of the resulting claim."""

    status: SolveStatus
    raw_status: str
    P: tuple[tuple[Fraction, ...], ...] | None
    certification: CertificationResult | None


def _round_sym(m: np.ndarray, den: int = 2**20) -> tuple[tuple[Fraction, ...], ...]:
    n = m.shape[0]
    return tuple(tuple(Fraction(round(0.5 * (m[i, j] + m[j, i]) * den), den) for j in range(n)) for i in range(n))


def _solve_lmi(matrices: Sequence[np.ndarray], solver: SolverOptions, margin: float = 1e-3):
    import cvxpy as cp

    n = matrices[0].shape[0]
    P = cp.Variable((n, n), symmetric=True)
    cons = [P >> np.eye(n)]
    cons += [-(A.T @ P + P @ A) >> margin * np.eye(n) for A in matrices]
    prob = cp.Problem(cp.Minimize(cp.trace(P)), cons)
    return solve(prob, solver), P


_DEFAULT_SOLVER = SolverOptions()


def lyapunov_lmi(a: Sequence[Sequence[Fraction]], solver: SolverOptions = _DEFAULT_SOLVER) -> LmiResult:
    """:math:`P \\succeq I`, :math:`A^TP + PA \\preceq -\\delta I`, minimise trace; then an exact ``lyapunov`` check."""
    return common_quadratic_lyapunov([a], solver)


def common_quadratic_lyapunov(modes: Sequence[Sequence[Sequence[Fraction]]],
                              solver: SolverOptions = _DEFAULT_SOLVER) -> LmiResult:
    """Common :math:`P` with :math:`A_i^T P + P A_i \\prec 0` for all modes, certified as a claim."""
    mats = [np.array([[float(v) for v in row] for row in a]) for a in modes]
    result, P = _solve_lmi(mats, solver)
    if result.status is not SolveStatus.SOLVED:
        return LmiResult(result.status, result.raw_status, None, None)
    p_rat = _round_sym(np.asarray(P.value))
    if not ldl_psd(p_rat).positive_definite:
        return LmiResult(result.status, result.raw_status, p_rat, None)
    system = linear_system(modes[0])
    xs = [Polynomial.variable(system.variables, v) for v in system.states]
    V = quadratic_form(p_rat, xs)
    if len(modes) == 1:
        claim = Claim("lyapunov", system, LyapunovClaimData(V))
    else:
        fields = tuple(linear_system(a, system.states).dynamics for a in modes)
        claim = Claim("common_lyapunov", system, CommonLyapunovClaimData(V, fields))
    return LmiResult(result.status, result.raw_status, p_rat, certify_claim(claim, solver))
