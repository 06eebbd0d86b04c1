"""The trusted interval arithmetic: enclosures contain the exact values, and are as tight as mpmath.iv's."""

from __future__ import annotations

import math
import random
from fractions import Fraction

import mpmath
import pytest
import sympy as sp

from proofs import interval_arith as ia
from proofs.exceptions import ClaimError
from proofs.interval import Constraint, interval_eval, iv_precision, leaf_violation, point_violation

X, Y = sp.symbols("x y", real=True)


def _random_expr(rng: random.Random, depth: int) -> sp.Expr:
    if depth == 0:
        r = rng.random()
        return X if r < 0.4 else Y if r < 0.7 else sp.Rational(rng.randint(-20, 20), rng.randint(1, 9))
    a = _random_expr(rng, depth - 1)
    kind = rng.randrange(7)
    if kind == 0:
        return a + _random_expr(rng, depth - 1)
    if kind == 1:
        return a * _random_expr(rng, depth - 1)
    if kind == 2:
        return a ** rng.randint(2, 5)
    if kind == 3:
        return sp.sin(a)
    if kind == 4:
        return sp.cos(a)
    if kind == 5:
        return sp.sqrt(a**2 + 1)
    return 1 / (a**2 + sp.Rational(1, 3))


def _mp_iv(e: sp.Expr, box) -> mpmath.iv.mpf:
    """A direct walk in mpmath.iv (directed rounding at 53 bits): the reference for tightness."""
    iv = mpmath.iv
    if e.is_Symbol:
        lo, hi = box[str(e)]
        return iv.mpf([(iv.mpf(lo.numerator) / lo.denominator).a, (iv.mpf(hi.numerator) / hi.denominator).b])
    if e.is_Rational:
        return iv.mpf(int(e.p)) / int(e.q)
    if e.is_Add or e.is_Mul:
        total = _mp_iv(e.args[0], box)
        for a in e.args[1:]:
            total = total + _mp_iv(a, box) if e.is_Add else total * _mp_iv(a, box)
        return total
    if e.is_Pow:
        b = _mp_iv(e.base, box)
        if e.exp == sp.Rational(1, 2):
            return iv.sqrt(b)
        n = int(e.exp)
        return b**n if n >= 0 else 1 / b ** (-n)
    return (iv.sin if isinstance(e, sp.sin) else iv.cos)(_mp_iv(e.args[0], box))


def _width(lo, hi) -> float:
    return float(mpmath.mpf(hi) - mpmath.mpf(lo))


def test_random_expressions_are_enclosed_and_as_tight_as_mpmath():
    rng = random.Random(7)
    compared = 0
    for _ in range(400):
        e = _random_expr(rng, rng.randint(1, 4))
        w = Fraction(rng.choice([0, 1, 5, 50, 300]), 100)
        cx, cy = Fraction(rng.randint(-300, 300), 100), Fraction(rng.randint(-300, 300), 100)
        scale = rng.choice([1, 1, 1, Fraction(1, 10**150), 10**60, Fraction(1, 2**1070)])  # tiny, huge, subnormal
        w, cx, cy = w * scale, cx * scale, cy * scale
        box = {"x": (cx - w, cx + w), "y": (cy - w / 2, cy + w / 2)}
        try:
            got = interval_eval(e, box)
        except ClaimError:  # sympy may combine powers into x**(3/2): outside the grammar, not evaluated
            continue
        f = sp.lambdify((X, Y), e, "mpmath")
        with mpmath.workprec(200):
            for _ in range(8):
                px = box["x"][0] + (box["x"][1] - box["x"][0]) * Fraction(rng.randint(0, 100), 100)
                py = box["y"][0] + (box["y"][1] - box["y"][0]) * Fraction(rng.randint(0, 100), 100)
                v = f(mpmath.mpf(px.numerator) / px.denominator, mpmath.mpf(py.numerator) / py.denominator)
                assert got.a <= v <= got.b, (e, box, got, v)
        if scale != 1:  # tiny, huge, subnormal: enclosure only (above); tightness is compared on ordinary boxes
            continue
        with iv_precision(53):  # the reference at mpmath.iv's default, whatever an earlier test left it at
            ref = _mp_iv(e, box)
        wn, wo = _width(got.a, got.b), _width(ref.a, ref.b)
        if math.isfinite(wn) and math.isfinite(wo):
            scale = max(abs(float(mpmath.mpf(got.a))), abs(float(mpmath.mpf(got.b))), 1.0)
            # a few ulps per operation more than directed rounding (which sin/cos of a large argument
            # amplify), never a looser enclosure than that
            assert wn <= wo * 1.01 + 1e-9 * scale, (e, box, got, ref)
            compared += 1
    assert compared > 150


def test_trig_includes_extrema_inside_the_interval_and_only_those():
    assert ia.sin((1.5, 1.7))[1] == 1.0 and ia.sin((1.5, 1.7))[0] > 0.99
    assert ia.sin((4.6, 4.8))[0] == -1.0
    assert ia.cos((-0.1, 0.1))[1] == 1.0 and ia.cos((-0.1, 0.1))[0] < math.cos(0.1)
    assert ia.cos((3.1, 3.2))[0] == -1.0
    lo, hi = ia.sin((0.1, 0.2))
    assert lo <= math.sin(0.1) and hi >= math.sin(0.2) and hi < 0.2 and lo > 0.09
    # far from 0: the period is found from the ends
    k = 1000
    c = 2 * k * math.pi + math.pi / 2
    assert ia.sin((c - 0.01, c + 0.01))[1] == 1.0
    assert ia.sin((c + 0.1, c + 0.2))[1] < 1.0
    assert ia.sin((-math.inf, 0.0)) == (-1.0, 1.0)


def test_even_powers_keep_their_sign_and_nan_widens():
    assert ia.power((-1.0, 2.0), 2) == (0.0, ia.power((2.0, 2.0), 2)[1])
    lo, hi = ia.power((0.1, 0.3), 2)
    assert 0 < lo <= 0.01 <= 0.09 <= hi
    lo, hi = ia.power((-3.0, -2.0), 3)
    assert lo <= -27.0 < -8.0 <= hi < -7.99
    assert ia.add((math.inf, math.inf), (-math.inf, -math.inf)) == ia.WHOLE
    assert ia.mul((0.0, 0.0), (math.inf, math.inf)) == ia.WHOLE
    third = ia.from_rational(Fraction(1, 3))
    assert third[0] < Fraction(1, 3) < third[1] and ia.from_rational(Fraction(1, 4)) == (0.25, 0.25)
    huge, negative = ia.from_rational(Fraction(10**400)), ia.from_rational(Fraction(-(10**400)))
    assert huge[1] == math.inf and huge[0] > 1e308 and negative[0] == -math.inf and negative[1] < -1e308
    for q in (Fraction(1, 3), Fraction(-2, 3), Fraction(10**30 + 1, 7), Fraction(1, 10**320)):  # one ulp wide
        lo, hi = ia.from_rational(q)
        assert lo < q < hi and hi == math.nextafter(lo, math.inf)


def test_rational_bounds_are_compared_exactly():
    third = Fraction(1, 3)
    c = Constraint("c", "x", X, third, None, False)
    # x on [1/3, 1/2]: the float interval of 1/3 starts just below it, so ">= 1/3" is not proved
    assert leaf_violation([c], {"x": (third, Fraction(1, 2))}) is not None
    assert leaf_violation([Constraint("c", "x", X, Fraction(1, 4), None, False)],
                          {"x": (Fraction(1, 4), Fraction(1, 2))}) is None
    strict = Constraint("c", "x", X, Fraction(1, 4), None, True)
    assert leaf_violation([strict], {"x": (Fraction(1, 4), Fraction(1, 2))}) is not None
    assert point_violation([strict], {"x": Fraction(1, 4)}) is not None  # x > 1/4 fails at 1/4 itself
    assert point_violation([strict], {"x": Fraction(1, 3)}) is None
    # 1/3 is not a float: its interval straddles 1/3, so "x >= 1/3" is neither proved nor refuted there
    assert point_violation([c], {"x": third}) is None


@pytest.mark.parametrize("text,err", [("sqrt(x - 1)", "sqrt of a possibly negative"),
                                      ("1/x", "division by an interval containing 0"),
                                      ("1/sqrt(x)", "1/sqrt of a possibly nonpositive")])
def test_partial_operations_outside_their_domain_are_not_proved(text, err):
    e = sp.sympify(text, locals={"x": X})
    why = leaf_violation([Constraint("c", text, e, None, Fraction(10), False)], {"x": (Fraction(0), Fraction(2))})
    assert why is not None and err in why


def test_every_operation_rounds_outward_around_the_exact_result():
    a, b = 0.1, 0.2  # sums and products of these are not floats: round to nearest alone misses one side
    cases = [(ia.add((a, a), (b, b)), Fraction(a) + Fraction(b)), (ia.mul((a, a), (a, a)), Fraction(a) ** 2),
             (ia.mul((b, b), (-a, -a)), -Fraction(a) * Fraction(b)), (ia.power((a, a), 3), Fraction(a) ** 3),
             (ia.power((-a, -a), 3), -Fraction(a) ** 3), (ia.inverse((3.0, 3.0)), Fraction(1, 3))]
    for (lo, hi), exact in cases:
        assert lo < exact < hi, (lo, exact, hi)
    lo, hi = ia.sqrt((2.0, 2.0))
    assert Fraction(lo) ** 2 < 2 < Fraction(hi) ** 2
    lo, hi = ia.PI
    assert Fraction(lo) < Fraction("3.14159265358979323846264338") < Fraction(hi)  # pi to 27 digits


def test_interval_checks_do_not_depend_on_the_process_precision():
    """mpmath.iv's precision is process-global: a check pins its own and restores the caller's."""
    old = mpmath.iv.prec
    try:
        mpmath.iv.prec = 200  # what some other code may have left behind
        with iv_precision(53):
            assert mpmath.iv.prec == 53
        assert mpmath.iv.prec == 200
    finally:
        mpmath.iv.prec = old
