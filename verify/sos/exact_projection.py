"""Exact minimum-norm correction of (sigma_0's Gram, free multipliers) so a rounded identity holds exactly.

Rounding the free multipliers :math:`\\lambda_k` can create monomials that :math:`z_0 z_0^T` cannot produce
(e.g. low-degree terms after a translation), which the checker's Gram-only projection cannot absorb.
Here the unknowns are the upper-triangular entries of :math:`Q_0` and the coefficients of the
:math:`\\lambda_k`; the coefficient-matching system :math:`A u = b` is solved for the correction
:math:`\\delta = A^T y`, :math:`A A^T y = b - A u` in exact rationals (python-flint). This is search-side
code: its output is re-checked by :mod:`proofs.checker`.
"""

from __future__ import annotations

from dataclasses import replace
from fractions import Fraction

import flint

from proofs.exact_psd import gram_polynomial
from proofs.polynomial import Monomial, Polynomial, monomials_up_to_degree
from verify.sos.reductions import PsatzData, RawSolution

__all__ = ["exact_correction"]


def _fq(x: Fraction) -> flint.fmpq:
    return flint.fmpq(x.numerator, x.denominator)


def exact_correction(data: PsatzData, sol: RawSolution) -> RawSolution | None:
    """Return ``sol`` with :math:`Q_0` and :math:`\\lambda` corrected so the identity is exact, or None."""
    variables = data.variables
    hyps, eqs = dict(data.hypotheses), dict(data.equalities)
    fixed = data.target - data.margin.scale(sol.epsilon)
    if data.level_direction is not None and sol.level is not None:
        fixed = fixed + data.level_direction.scale(sol.level)
    sigma0 = next(((b, g) for n, b, g in sol.sos if n == "1"), ((), ()))
    for name, basis, gram in sol.sos:
        if name != "1":
            fixed = fixed - gram_polynomial(variables, basis, gram) * hyps[name]
    # unknown columns: Q0 (i <= j) and lambda coefficients
    basis0, gram0 = sigma0
    columns: list[dict[Monomial, Fraction]] = []
    current: list[Fraction] = []
    n0 = len(basis0)
    for i in range(n0):
        for j in range(i, n0):
            m = tuple(a + b for a, b in zip(basis0[i], basis0[j], strict=True))
            columns.append({m: Fraction(1 if i == j else 2)})
            current.append(gram0[i][j])
    lam_index = []
    for name, p in sol.free:
        h = eqs[name]
        # all monomials of the lambda's own degree range are free to move (a dense lambda basis)
        deg = max(p.degree(), 0)
        for mono in monomials_up_to_degree(len(variables), deg):
            col: dict[Monomial, Fraction] = {}
            for beta, c in h.items():
                mm = tuple(a + b for a, b in zip(mono, beta, strict=True))
                col[mm] = col.get(mm, Fraction(0)) + c
            columns.append(col)
            current.append(p.coefficient(mono))
            lam_index.append((name, mono))
    # residual d = fixed - A u
    achieved: dict[Monomial, Fraction] = {}
    for col, u in zip(columns, current, strict=True):
        if u:
            for m, c in col.items():
                achieved[m] = achieved.get(m, Fraction(0)) + c * u
    rows: dict[Monomial, int] = {}
    for col in columns:
        for m in col:
            rows.setdefault(m, len(rows))
    d: dict[Monomial, Fraction] = {}
    for m, c in fixed.items():
        d[m] = d.get(m, Fraction(0)) + c
    for m, c in achieved.items():
        d[m] = d.get(m, Fraction(0)) - c
    for m, v in d.items():
        if v and m not in rows:
            return None
    nr, nc = len(rows), len(columns)
    if nr == 0:
        return sol if all(v == 0 for v in d.values()) else None
    a = flint.fmpq_mat(nr, nc)
    for k, col in enumerate(columns):
        for m, c in col.items():
            a[rows[m], k] = _fq(c)
    aat = a * a.transpose()
    rhs = flint.fmpq_mat(nr, 1)
    for m, r in rows.items():
        rhs[r, 0] = _fq(d.get(m, Fraction(0)))
    aug = flint.fmpq_mat(nr, nr + 1)
    for i in range(nr):
        for j in range(nr):
            aug[i, j] = aat[i, j]
        aug[i, nr] = rhs[i, 0]
    red, rank = aug.rref()
    y = flint.fmpq_mat(nr, 1)
    for i in range(rank):
        lead = next(j for j in range(nr + 1) if red[i, j] != 0)
        if lead == nr:
            return None  # inconsistent
        y[lead, 0] = red[i, nr]
    delta = a.transpose() * y
    new_u = [u + Fraction(int(delta[k, 0].p), int(delta[k, 0].q)) for k, u in enumerate(current)]
    q = [[Fraction(0)] * n0 for _ in range(n0)]
    k = 0
    for i in range(n0):
        for j in range(i, n0):
            q[i][j] = q[j][i] = new_u[k]
            k += 1
    lam_terms: dict[str, dict[Monomial, Fraction]] = {name: {} for name, _ in sol.free}
    for (name, mono), u in zip(lam_index, new_u[k:], strict=True):
        lam_terms[name][mono] = u
    sos = tuple((n, b, tuple(tuple(r) for r in q) if n == "1" else g) for n, b, g in sol.sos)
    free = tuple((name, Polynomial(variables, lam_terms[name])) for name, _ in sol.free)
    return replace(sol, sos=sos, free=free)
