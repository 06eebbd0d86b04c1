"""The exact fast path of the one-angle claims: Descartes' rule after a Moebius map, against root counting."""

from __future__ import annotations

import random
from fractions import Fraction

import sympy as sp

from proofs.formation_claims import positive_by_descartes


def _truly_positive(coeffs, lo, hi) -> bool:
    t = sp.Symbol("t")
    p = sp.Poly(sum(c * t**k for k, c in enumerate(coeffs)), t)
    a, b = sp.Rational(lo.numerator, lo.denominator), sp.Rational(hi.numerator, hi.denominator)
    if p.degree() > 0 and p.count_roots(a, b):
        return False
    return p.eval((a + b) / 2) > 0


def test_descartes_never_claims_a_polynomial_positive_that_is_not():
    rng = random.Random(0)
    decided = 0
    for _ in range(1500):
        n = rng.randint(0, 8)
        coeffs = [rng.randint(-20, 20) for _ in range(n + 1)]
        coeffs[-1] = coeffs[-1] or 1
        lo = Fraction(rng.randint(-10, 10), 7)
        hi = lo + Fraction(rng.randint(1, 10), 5)
        if positive_by_descartes(coeffs, lo, hi):
            decided += 1
            assert _truly_positive(coeffs, lo, hi), (coeffs, lo, hi)
    assert decided > 300  # the fast path does decide a good share


def test_descartes_respects_the_closed_interval():
    # t^2 - 1 vanishes at t = 1: not positive on [1, 2] (closed), positive on [1 + 1/100, 2]
    assert not positive_by_descartes([-1, 0, 1], Fraction(1), Fraction(2))
    assert positive_by_descartes([-1, 0, 1], Fraction(101, 100), Fraction(2))
    # a double root inside: (t - 1/2)^2 + 0 is not positive on [0, 1]
    assert not positive_by_descartes([1, -4, 4], Fraction(0), Fraction(1))


def test_the_batched_interval_test_agrees_with_the_one_by_one_test():
    """``_positive_on_t_vertices`` (one fmpz_mat product, fixed width, trailing zeros kept) decides every vector
    exactly as ``_positive_on_t_interval`` does, positive or not, and never calls a non-positive one positive."""
    from proofs.formation_claims import _positive_on_t_interval, _positive_on_t_vertices

    rng = random.Random(3)
    positives = 0
    for _ in range(60):
        width = rng.randint(1, 8)
        lo = Fraction(rng.randint(-10, 10), 7)
        hi = lo + Fraction(rng.randint(1, 10), 5)
        vectors = []
        for _ in range(rng.randint(1, 30)):
            v = [rng.randint(-20, 20) for _ in range(width)]
            if rng.random() < 0.3:
                v[-1] = 0  # trailing zeros: the batch keeps the width, the one-by-one test trims
            if not any(v):
                v[0] = 1
            vectors.append(v)
        batched = _positive_on_t_vertices(vectors, lo, hi)
        for v, why in zip(vectors, batched, strict=True):
            assert (why is None) == (_positive_on_t_interval(list(v), lo, hi) is None), (v, lo, hi)
            if why is None:
                positives += 1
                assert _truly_positive(v, lo, hi), (v, lo, hi)
    assert positives > 50


def test_the_corner_walk_equals_evaluating_every_vertex():
    """``_HalfAngleForm.all_vertices`` (the checker's butterfly over the box's corners) gives, at every vertex
    and in the order of ``vertices``, the integer vector ``den * sum_pm c_pm * prod_k (p_k if pm_k else q_k)``
    evaluated directly, on random multilinear forms with huge coefficients and degenerate box sides."""
    import math

    from proofs.formation_claims import _HalfAngleForm, vertices
    from proofs.polynomial import Polynomial

    rng = random.Random(17)
    for trial in range(30):
        m = rng.randint(0, 6)
        params = tuple(f"p{i}" for i in range(m))
        terms = {}
        for _ in range(rng.randint(1, 12)):
            mono = (rng.randint(0, 2), rng.randint(0, 2), *(rng.randint(0, 1) for _ in params))
            terms[mono] = Fraction(rng.randint(-10**30, 10**30), rng.randint(1, 10**12))
        form = _HalfAngleForm(Polynomial(("s", "c", *params), terms), "s", "c", params)
        box = []
        for _ in params:
            lo = Fraction(rng.randint(-50, 50), rng.randint(1, 9))
            box.append((lo, lo) if rng.random() < 0.25 else (lo, lo + Fraction(rng.randint(1, 40), rng.randint(1, 9))))
        den = 1
        for coeffs in form.parts.values():
            for c in coeffs:
                den = den * c.denominator // math.gcd(den, c.denominator)
        walked = list(form.all_vertices(box))
        assert [v for v, _ in walked] == list(vertices(box)), trial
        for vertex, vector in walked:
            expected = [0] * (2 * form.n + 1)
            for pm, coeffs in form.parts.items():
                scale = math.prod(x.numerator if e else x.denominator for x, e in zip(vertex, pm, strict=True))
                for i, c in enumerate(coeffs):
                    expected[i] += int(c * den) * scale
            assert list(vector) == expected, (trial, vertex)
