"""kit.exact_min_on_vertices: the exact vertex minimum, found with a float pre-filter."""

from __future__ import annotations

import random
from fractions import Fraction

from proofs.formation_claims import vertices
from proofs.polynomial import Polynomial
from verify.formation.kit import exact_min_on_vertices

NAMES = ("s_e", "c_e", "a", "b", "c", "d")


def _brute(p, params, box, fixed):
    return min(p.evaluate({**dict(zip(params, v, strict=True)), **fixed}) for v in vertices(box))


def test_matches_exhaustive_evaluation_on_random_multilinear_polynomials():
    rng = random.Random(5)
    params = NAMES[2:]
    for _ in range(40):
        var = {n: Polynomial.variable(NAMES, n) for n in NAMES}
        p = Polynomial.constant(NAMES, Fraction(rng.randint(-9, 9), rng.randint(1, 9)))
        for _ in range(6):
            term = Polynomial.constant(NAMES, Fraction(rng.randint(-9, 9), rng.randint(1, 7)))
            for n in rng.sample(params, rng.randint(1, 3)):
                term = term * var[n]
            p = p + term * var["c_e"] ** rng.randint(0, 2)
        box = [(Fraction(rng.randint(-5, 0), 3), Fraction(rng.randint(0, 5), 3)) for _ in params]
        box[1] = (box[1][0], box[1][0])  # a degenerate side
        fixed = {"s_e": Fraction(0), "c_e": Fraction(rng.randint(1, 3), 3)}
        assert exact_min_on_vertices(p, params, box, fixed) == _brute(p, params, box, fixed)


def test_exact_among_vertices_that_floats_cannot_tell_apart():
    # a + b on [1, 1 + 1e-20] x [0, 0]: every vertex rounds to the same float; the exact minimum is a's lower end
    var = {n: Polynomial.variable(NAMES, n) for n in NAMES}
    p = var["a"] + var["b"] - var["c"] * Fraction(1, 10**30)
    box = [(Fraction(1), Fraction(1) + Fraction(1, 10**20)), (Fraction(0), Fraction(0)),
           (Fraction(0), Fraction(1)), (Fraction(2), Fraction(3))]
    fixed = {"s_e": Fraction(0), "c_e": Fraction(1)}
    got = exact_min_on_vertices(p, NAMES[2:], box, fixed)
    assert got == 1 - Fraction(1, 10**30) == _brute(p, NAMES[2:], box, fixed)
