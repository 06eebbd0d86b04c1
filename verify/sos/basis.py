"""Monomial bases for Gram matrices: half Newton polytope and diagonal-consistency pruning.

If :math:`\\sigma = z^T Q z` must equal a polynomial whose support lies in :math:`N`, only monomials
:math:`\\alpha` with :math:`2\\alpha \\in \\operatorname{conv}(N)` can appear in :math:`z` (Reznick).
Moreover if :math:`2\\alpha` can be produced by no other term, :math:`Q_{\\alpha\\alpha} = 0` forces the
whole row to vanish, so :math:`\\alpha` is dropped (diagonal inconsistency), iterated to a fixed point.
Pruning can only make the program infeasible, never make a certificate unsound.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from proofs.polynomial import Monomial, monomials_up_to_degree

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
    inside: list[bool]
    try:
        inside = _in_hull_projected(pts, doubled)
    except (QhullError, ValueError):
        inside = [_in_hull_lp(pts, q) for q in doubled]
    return [m for m, ok in zip(candidates, inside, strict=True) if ok]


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
        raise QhullError("too few points")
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
