"""The safe expression grammar: exact numbers, whitelisted names, clean errors, no eval."""

from __future__ import annotations

import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid.expr import ExpressionError, parse_expression, parse_guard

t, x, y = sp.symbols("t x y", real=True)


def test_numbers_are_exact_rationals():
    e = parse_expression("0.1*sin(0.2*t)", {"t": t})
    assert e == sp.Rational(1, 10) * sp.sin(sp.Rational(1, 5) * t)
    assert parse_expression("1e-3", {}) == sp.Rational(1, 1000)


def test_precedence_and_powers():
    assert parse_expression("-x^2", {"x": x}) == -(x**2)
    assert parse_expression("2*x**3 - x/2 + (y - 1)", {"x": x, "y": y}) == 2 * x**3 - x / 2 + y - 1
    assert parse_expression("2^3^2", {}) == 2**9  # right-associative


def test_guard_structure():
    g = parse_guard("x < y and not (y >= 1) or x == 2", {"x": x, "y": y})
    assert isinstance(g, sp.Or)
    assert g.subs({x: 0, y: sp.Rational(1, 2)}) == sp.true
    assert g.subs({x: 1, y: sp.Rational(1, 2)}) == sp.false


@pytest.mark.parametrize("text,fragment", [
    ("__import__('os').system('ls')", "syntax error"),
    ("x.__class__", "syntax error"),
    ("open(1)", "unknown function"),
    ("z + 1", "unknown name"),
    ("sin", "without arguments"),
    ("sin(1, 2)", "takes 1"),
    ("1/0", "division by zero"),
    ("", "empty"),
    ("(x + 1", "syntax error"),
    ("x < 1", "syntax error"),
])
def test_bad_expressions(text, fragment):
    with pytest.raises(ExpressionError, match=fragment):
        parse_expression(text, {"x": x})


def test_guard_must_compare():
    with pytest.raises(ExpressionError, match="comparison"):
        parse_guard("x + 1", {"x": x})


def test_deep_nesting_never_crashes():
    # LALR parsing is iterative: deep nesting parses; an over-long text is refused cleanly
    assert parse_expression("(" * 3000 + "x" + ")" * 3000, {"x": x}) == x
    with pytest.raises(ExpressionError, match="longer"):
        parse_expression("(" * 6000 + "x" + ")" * 6000, {"x": x})


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=40))
def test_fuzz_only_clean_errors(text):
    try:
        parse_expression(text, {"x": x, "t": t})
    except ExpressionError as exc:
        assert "\n" not in str(exc)
