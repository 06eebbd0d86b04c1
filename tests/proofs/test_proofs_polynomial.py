"""Exact polynomial arithmetic of the trusted core."""

from fractions import Fraction

import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from proofs.exceptions import CertificateFormatError, PolynomialError
from proofs.polynomial import Polynomial, monomials_up_to_degree, parse_rational

VARS = ("x", "y")
x = Polynomial.variable(VARS, "x")
y = Polynomial.variable(VARS, "y")

coeffs = st.fractions(min_value=-5, max_value=5, max_denominator=7)
polys = st.dictionaries(st.tuples(st.integers(0, 3), st.integers(0, 3)), coeffs, max_size=5).map(
    lambda d: Polynomial(VARS, d))
points = st.tuples(coeffs, coeffs)


def test_arithmetic_and_zero_terms_dropped():
    p = (x + y) * (x - y)
    assert p == x * x - y * y
    assert (p - p).is_zero()
    assert (x + 1) ** 3 == x**3 + x * x * 3 + x * 3 + 1
    assert p.degree() == 2 and (x + 1).min_degree() == 0
    assert len(Polynomial(VARS, {(1, 0): Fraction(0)})) == 0


def test_diff_and_lie_derivative():
    V = x * x * Fraction(3, 2) - x * y + y * y
    f = (-y, x + (x * x - 1) * y)
    vdot = V.lie_derivative(f, VARS)
    expected = sp.expand(sp.diff(V.to_sympy(), sp.Symbol("x", real=True)) * f[0].to_sympy()
                         + sp.diff(V.to_sympy(), sp.Symbol("y", real=True)) * f[1].to_sympy())
    assert vdot == Polynomial.from_sympy(expected, VARS)
    assert V.diff("x") == x * 3 - y


def test_sympy_roundtrip_and_errors():
    p = Polynomial.from_sympy("x**2/3 - 7*x*y + 1", VARS)
    assert p.coefficient((2, 0)) == Fraction(1, 3)
    assert Polynomial.from_sympy(p.to_sympy(), VARS) == p
    with pytest.raises(PolynomialError):
        Polynomial.from_sympy("sin(x)", VARS)
    with pytest.raises(PolynomialError):
        Polynomial.from_sympy("z + 1", VARS)


def test_json_roundtrip_and_format_errors():
    p = x * x * Fraction(-2, 7) + y + 3
    assert Polynomial.from_json(p.to_json(), VARS) == p
    assert [[0, 0], "3"] in p.to_json()
    with pytest.raises(CertificateFormatError):
        Polynomial.from_json([[[1], "1"]], VARS)
    with pytest.raises(CertificateFormatError):
        Polynomial.from_json([[[1, 0], 0.5]], VARS)  # floats are not exact
    with pytest.raises(CertificateFormatError):
        Polynomial.from_json([[[1, 0], "1"], [[1, 0], "2"]], VARS)
    assert parse_rational("-3/9") == Fraction(-1, 3)


def test_monomials_and_substitution():
    assert len(monomials_up_to_degree(3, 2)) == 10
    assert monomials_up_to_degree(2, 2, 2) == [(2, 0), (1, 1), (0, 2)]
    p = x * y + x
    assert p.substitute({"x": y + 1}) == (y + 1) * y + y + 1
    assert p.scale_variables({"x": Fraction(2)}) == x * y * 2 + x * 2


@settings(max_examples=60, deadline=None)
@given(polys, polys, points)
def test_evaluation_is_a_ring_homomorphism(p, q, pt):
    assert (p * q).evaluate(pt) == p.evaluate(pt) * q.evaluate(pt)
    assert (p + q).evaluate(pt) == p.evaluate(pt) + q.evaluate(pt)
    assert Polynomial.from_json(p.to_json(), VARS) == p
