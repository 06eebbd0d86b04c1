"""Exact positive-semidefiniteness tests and the Gram-matrix projection, in rational arithmetic.

The decision functions (:func:`ldl_psd`, :func:`project_gram`, :func:`gram_polynomial`) use only
:class:`fractions.Fraction`. :func:`round_matrix` is a non-trusted convenience that turns a numeric
(float / numpy) matrix into rationals; whatever it returns is re-checked exactly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

from proofs.polynomial import Monomial, Polynomial

__all__ = ["PsdResult", "ldl_psd", "is_symmetric", "gram_polynomial", "project_gram", "round_matrix",
           "ProjectionResult"]

RationalMatrix = tuple[tuple[Fraction, ...], ...]


@dataclass(frozen=True)
class PsdResult:
    """Outcome of the exact :math:`LDL^T` test.

    Attributes
    ----------
    psd : bool
        True iff the matrix is positive semidefinite (exactly).
    positive_definite : bool
        True iff all pivots are positive and the matrix has full rank.
    rank : int
        Number of non-zero pivots.
    min_pivot : Fraction or None
        Smallest non-zero pivot (a margin indicator; ``None`` for the zero matrix).
    reason : str
        Empty when PSD, else why not (a negative pivot, or a zero pivot with a non-zero row).
    """

    psd: bool
    positive_definite: bool
    rank: int
    min_pivot: Fraction | None
    reason: str = ""


def is_symmetric(matrix: Sequence[Sequence[Fraction]]) -> bool:
    n = len(matrix)
    return all(len(row) == n for row in matrix) and all(
        matrix[i][j] == matrix[j][i] for i in range(n) for j in range(i + 1, n))


def ldl_psd(matrix: Sequence[Sequence[Fraction | int]]) -> PsdResult:
    """Decide exactly whether a symmetric rational matrix is PSD by :math:`P A P^T = L D L^T`.

    Symmetric (diagonal) pivoting: at every step the largest remaining diagonal entry is the pivot.
    If it is negative the matrix is indefinite. If it is zero, every remaining diagonal entry is zero,
    and a PSD matrix with a zero diagonal entry has that whole row zero; so the rest must vanish,
    otherwise the matrix is not PSD (a :math:`2\\times 2` principal minor is negative).

    .. math:: A \\succeq 0 \\iff D \\ge 0 \\text{ in } PAP^T = LDL^T \\text{ with the above pivoting.}
    """
    a = [[Fraction(x) for x in row] for row in matrix]
    n = len(a)
    if not all(len(row) == n for row in a):
        return PsdResult(False, False, 0, None, "matrix is not square")
    if not is_symmetric(a):
        return PsdResult(False, False, 0, None, "matrix is not symmetric")
    active = list(range(n))
    rank = 0
    min_pivot: Fraction | None = None
    while active:
        k = max(active, key=lambda i: a[i][i])
        pivot = a[k][k]
        if pivot < 0:
            return PsdResult(False, False, rank, min_pivot, f"negative pivot {float(pivot):.3e} (exact {pivot})")
        if pivot == 0:
            for i in active:
                for j in active:
                    if a[i][j] != 0:
                        return PsdResult(False, False, rank, min_pivot,
                                         f"zero diagonal with non-zero off-diagonal entry ({i},{j})")
            break
        rank += 1
        min_pivot = pivot if min_pivot is None else min(min_pivot, pivot)
        active.remove(k)
        row_k = a[k]
        for i in active:
            if row_k[i] == 0:
                continue
            factor = row_k[i] / pivot
            row_i = a[i]
            for j in active:
                if row_k[j]:
                    row_i[j] -= factor * row_k[j]
    return PsdResult(True, rank == n, rank, min_pivot)


def _add(m1: Monomial, m2: Monomial) -> Monomial:
    return tuple(a + b for a, b in zip(m1, m2, strict=True))


def gram_polynomial(variables: Sequence[str], basis: Sequence[Monomial],
                    gram: Sequence[Sequence[Fraction]]) -> Polynomial:
    """:math:`z^T Q z` for the monomial vector :math:`z` given by ``basis``."""
    terms: dict[Monomial, Fraction] = {}
    for i, mi in enumerate(basis):
        row = gram[i]
        for j, mj in enumerate(basis):
            q = row[j]
            if q:
                m = _add(mi, mj)
                terms[m] = terms.get(m, Fraction(0)) + q
    return Polynomial(variables, terms)


@dataclass(frozen=True)
class ProjectionResult:
    """Outcome of :func:`project_gram`: the projected Gram matrix, or why none exists."""

    gram: RationalMatrix | None
    reason: str = ""
    max_correction: Fraction = Fraction(0)


def project_gram(variables: Sequence[str], basis: Sequence[Monomial], gram: Sequence[Sequence[Fraction]],
                 target: Polynomial) -> ProjectionResult:
    """Orthogonal projection (trace inner product) of ``gram`` onto :math:`\\{Q : z^T Q z = t\\}`.

    The affine constraints are one per monomial :math:`\\alpha`: :math:`\\sum_{(i,j): z_i z_j = x^\\alpha}
    Q_{ij} = t_\\alpha`. Different monomials involve disjoint sets of entries, so the projection is
    explicit (Peyrl and Parrilo, 2008): every entry of the class of :math:`\\alpha` moves by
    :math:`(t_\\alpha - \\sum_{\\text{class}} Q_{ij}) / |\\text{class}|`. The result is symmetric if the
    input is. If the residual has a monomial that no pair of basis monomials produces, there is no
    such :math:`Q` and the projection fails.
    """
    n = len(basis)
    classes: dict[Monomial, list[tuple[int, int]]] = {}
    for i in range(n):
        for j in range(n):
            classes.setdefault(_add(basis[i], basis[j]), []).append((i, j))
    current = gram_polynomial(variables, basis, gram)
    residual = target - current
    q = [[Fraction(x) for x in row] for row in gram]
    biggest = Fraction(0)
    for mono, r in residual.items():
        members = classes.get(mono)
        if not members:
            names = "*".join(f"{v}^{e}" for v, e in zip(variables, mono, strict=True) if e) or "1"
            return ProjectionResult(None, f"monomial {names} (coefficient {r}) is not in the span of the basis")
        delta = r / len(members)
        biggest = max(biggest, abs(delta))
        for i, j in members:
            q[i][j] += delta
    return ProjectionResult(tuple(tuple(row) for row in q), "", biggest)


def round_matrix(matrix: object, denominator: int = 2**40) -> RationalMatrix:
    """Round a numeric matrix to rationals with a fixed power-of-two denominator and symmetrise.

    Non-trusted helper: the result is only ever used as input to the exact checks.
    """
    rows = [list(map(float, row)) for row in matrix]  # type: ignore[union-attr]
    n = len(rows)
    out = [[Fraction(0)] * n for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            v = 0.5 * (rows[i][j] + rows[j][i])
            f = Fraction(round(v * denominator), denominator)
            out[i][j] = out[j][i] = f
    return tuple(tuple(r) for r in out)
