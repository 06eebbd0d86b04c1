"""Monomial bases for Gram matrices: half Newton polytope and diagonal-consistency pruning.

If :math:`\\sigma = z^T Q z` must equal a polynomial whose support lies in :math:`N`, only monomials
:math:`\\alpha` with :math:`2\\alpha \\in \\operatorname{conv}(N)` can appear in :math:`z` (Reznick).
Moreover if :math:`2\\alpha` can be produced by no other term, :math:`Q_{\\alpha\\alpha} = 0` forces the
whole row to vanish, so :math:`\\alpha` is dropped (diagonal inconsistency), iterated to a fixed point.
Pruning can only make the program infeasible, never make a certificate unsound.

Membership :math:`2\\alpha \\in \\operatorname{conv}(N)` is decided in exact integer arithmetic where it is
easy (:math:`2\\alpha \\in N`, or :math:`4\\alpha`, :math:`6\\alpha` a sum of two, three points of N: inside;
a coordinate, the degree or a pair of coordinates out of N's range: outside), the rest by a small LP
(Clarabel, an exactly re-checked Farkas functional for "outside"), and only what that leaves by Qhull or
HiGHS -- the same answers, without importing scipy.spatial/optimize on most programs (``verify roa``'s
start-up).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from fractions import Fraction

import numpy as np

from proofs.polynomial import Monomial, monomials_up_to_degree
from verify.solvers import SolverOptions, SolveStatus, clarabel_backend

__all__ = ["half_newton_basis", "prune_diagonal", "minkowski_support"]


def minkowski_support(a: Iterable[Monomial], b: Iterable[Monomial]) -> set[Monomial]:
    b = list(b)
    return {tuple(x + y for x, y in zip(m1, m2, strict=True)) for m1 in a for m2 in b}


def _in_hull_lp(points: np.ndarray, query: np.ndarray) -> bool:
    from scipy.optimize import linprog  # only for hulls the affine projection cannot settle (start-up time)

    k = points.shape[0]
    a_eq = np.vstack([points.T, np.ones((1, k))])
    b_eq = np.concatenate([query, [1.0]])
    res = linprog(np.zeros(k), A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    return bool(res.status == 0)


def half_newton_basis(support: Iterable[Monomial], nvars: int, max_half_degree: int) -> list[Monomial]:
    """Monomials :math:`\\alpha`, :math:`|\\alpha| \\le` ``max_half_degree``, with :math:`2\\alpha` in the hull."""
    pts = np.array(sorted(set(support)), dtype=float)
    candidates = monomials_up_to_degree(nvars, max_half_degree)
    if pts.size == 0:
        return []
    if nvars == 0:
        return candidates
    doubled = np.array(candidates, dtype=float) * 2.0
    inside = _decided(pts.astype(np.int64), doubled.astype(np.int64))
    for k in [k for k, v in enumerate(inside) if v is None]:
        inside[k] = _in_hull_clarabel(pts, doubled[k])
    rest = [k for k, v in enumerate(inside) if v is None]
    if rest:
        from scipy.spatial import QhullError  # only for what the exact tests and the LP left (start-up time)

        try:
            decided = _in_hull_projected(pts, doubled[rest])
        except (QhullError, ValueError):
            decided = [_in_hull_lp(pts, q) for q in doubled[rest]]
        for k, v in zip(rest, decided, strict=True):
            inside[k] = bool(v)
    return [m for m, ok in zip(candidates, inside, strict=True) if ok]


def _decided(pts: np.ndarray, queries: np.ndarray) -> list[bool | None]:
    """Exact integer decisions: True (a convex combination of one, two or three points), False (a linear
    functional -- a coordinate, the degree, a sum or difference of two coordinates -- separates), None."""
    n = pts.shape[1]
    points = {tuple(p) for p in pts}
    pairs = {tuple(p) for p in (pts[:, None, :] + pts[None, :, :]).reshape(-1, n)} if len(pts) <= 150 else set()
    triples = None
    rows = [np.eye(n, dtype=np.int64)[i] for i in range(n)] + [np.ones(n, dtype=np.int64)]
    for i, j in itertools.combinations(range(n), 2):
        for sign in (1, -1):
            e = np.zeros(n, dtype=np.int64)
            e[i], e[j] = 1, sign
            rows.append(e)
    functionals = np.array(rows)
    values = pts @ functionals.T
    lo, hi = values.min(axis=0), values.max(axis=0)
    out: list[bool | None] = []
    for q in queries:
        if tuple(q) in points or tuple(2 * q) in pairs:
            out.append(True)
            continue
        fq = functionals @ q
        if np.any(fq < lo) or np.any(fq > hi):
            out.append(False)
            continue
        if triples is None:
            triples = ({tuple(p) for p in (pts[:, None, None, :] + pts[None, :, None, :] + pts[None, None, :, :])
                        .reshape(-1, n)} if len(pts) <= 25 else set())
        out.append(True if tuple(3 * q) in triples else None)
    return out


def _in_hull_clarabel(points: np.ndarray, query: np.ndarray) -> bool | None:
    """LP :math:`\\lambda \\ge 0, \\sum \\lambda = 1, N^T \\lambda = q`: "outside" only with a Farkas functional
    (f >= 0 on N, f(q) < 0) re-checked in rationals; "inside" from a solution within 1e-7 (lattice points
    outside the hull are far farther); None when neither is clear."""
    import scipy.sparse as sps

    k, n = points.shape
    a_eq = np.vstack([points.T, np.ones((1, k))])
    a_mat = sps.csc_matrix(np.vstack([a_eq, -np.eye(k)]))
    b = np.concatenate([query, [1.0], np.zeros(k)])
    result, x, z = clarabel_backend.solve_conic_with_dual(np.zeros(k), a_mat, b, [("zero", n + 1), ("nonneg", k)],
                                                          SolverOptions(tolerance=1e-9))
    if result.status is SolveStatus.SOLVED and x is not None:
        if np.all(x >= -1e-9) and np.max(np.abs(a_eq @ x - np.concatenate([query, [1.0]]))) <= 1e-7:
            return True
        return None
    if result.status is SolveStatus.INFEASIBLE and z is not None:
        y = [Fraction(float(v)).limit_denominator(10**8) for v in z[:n + 1]]
        ints = [[int(v) for v in p] for p in points]
        if all(sum(c * v for c, v in zip(y[:n], p, strict=True)) + y[n] >= 0 for p in ints) and \
                sum(c * int(v) for c, v in zip(y[:n], query, strict=True)) + y[n] < 0:
            return False
    return None


def _in_hull_projected(pts: np.ndarray, queries: np.ndarray) -> list[bool]:
    """Membership in conv(pts) by the hull's facets within the points' affine hull (a support on a hyperplane,
    e.g. a form, is a lower-dimensional polytope): a query off that affine hull is outside; inside it, the
    facets of the hull of the projected points decide (intervals in one dimension, equality in zero)."""
    origin = pts[0]
    spread = pts - origin
    _, sing, vt = np.linalg.svd(spread, full_matrices=False)
    rank = int(np.sum(sing > 1e-9 * max(1.0, float(sing[0]) if sing.size else 1.0)))
    basis = vt[:rank].T  # orthonormal columns spanning the affine hull's directions
    rel = queries - origin
    coords = rel @ basis
    off = np.linalg.norm(rel - coords @ basis.T, axis=1) > 1e-9
    if rank == 0:
        return list(~off & np.all(np.abs(rel) <= 1e-9, axis=1))
    projected = spread @ basis
    if rank == 1:
        lo, hi = float(projected.min()), float(projected.max())
        return list(~off & (coords[:, 0] >= lo - 1e-9) & (coords[:, 0] <= hi + 1e-9))
    if projected.shape[0] <= rank:
        raise ValueError("too few points")
    from scipy.spatial import ConvexHull  # only for what the exact tests and the LP left (start-up time)

    hull = ConvexHull(projected)
    # facets: normal . x + offset <= 0 inside
    vals = coords @ hull.equations[:, :-1].T + hull.equations[:, -1]
    return list(~off & np.all(vals <= 1e-9, axis=1))


def prune_diagonal(basis: Sequence[Monomial], other_support: Iterable[Monomial]) -> list[Monomial]:
    """Drop :math:`\\alpha` whose square :math:`2\\alpha` no other term (off-diagonal or ``other_support``) hits."""
    other = set(other_support)
    current = list(basis)
    while True:
        cross: dict[Monomial, int] = {}
        for i, a in enumerate(current):
            for b in current[i + 1:]:
                m = tuple(x + y for x, y in zip(a, b, strict=True))
                cross[m] = cross.get(m, 0) + 1
        keep = [a for a in current if tuple(2 * x for x in a) in other or tuple(2 * x for x in a) in cross]
        if len(keep) == len(current):
            return keep
        current = keep
