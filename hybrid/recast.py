"""The exact polynomial recast of a one-angle internal dynamics: :math:`\\sin e, \\cos e \\to s_e, c_e`.

An internal dynamics :math:`\\dot e = f(e, p)` whose ``e`` enters only through sine and cosine becomes the
polynomial system

.. math::
    \\dot s_e = c_e\\, g(s_e, c_e, p), \\qquad \\dot c_e = -s_e\\, g(s_e, c_e, p), \\qquad s_e^2 + c_e^2 = 1,

with :math:`g(\\sin e, \\cos e, p) = f(e, p)` exactly (rational coefficients). Parameters that are themselves a
sine/cosine pair (bearings) are reduced modulo :math:`s^2 + c^2 = 1` (:func:`reduce_circles`), which keeps the
dynamics multilinear in them. The certificate records the original ``e' = f`` so that the checker can redo the
recast (:mod:`proofs.recast`). This is the recast every formation certificate is searched for.
"""

from __future__ import annotations

from fractions import Fraction
from functools import lru_cache

import sympy as sp

from proofs.certificate import AngleRecast, OriginalSystem, SystemSpec
from proofs.polynomial import Polynomial

from .disk_cache import disk_cached

__all__ = ["E", "S_E", "C_E", "STATES", "reduce_circles", "recast_polynomial", "polynomial_system"]

#: the angle and its recast pair
E = sp.Symbol("e", real=True)
S_E, C_E = sp.Symbol("s_e", real=True), sp.Symbol("c_e", real=True)
STATES = ("s_e", "c_e")


def reduce_circles(expr: sp.Expr, pairs) -> sp.Expr:
    """Reduce modulo :math:`s^2 + c^2 - 1` for each parameter pair ``(s, c)`` (exact on the circle).

    The bearing parameters live on the unit circle; reducing there (``s^2 -> 1 - c^2``) gives the same
    function on the circle and removes the squares that would make the dynamics non-multilinear.
    """
    expr = sp.expand(expr)
    for s_sym, c_sym in pairs:
        expr = sp.expand(expr.subs({s_sym**2: 1 - c_sym**2}))
        poly = sp.Poly(expr, s_sym)
        out = 0
        for (k,), coeff in poly.terms():
            q, r = divmod(k, 2)
            out += coeff * (1 - c_sym**2) ** q * s_sym**r
        expr = sp.expand(out)
    return expr


def _recast(expr: sp.Expr, params: tuple[str, ...]) -> Polynomial:
    trig = sp.expand(sp.expand_trig(sp.expand(expr)))
    poly = sp.expand(trig.subs({sp.sin(E): S_E, sp.cos(E): C_E}))
    if E in poly.free_symbols:
        raise ValueError("internal dynamics depend on e outside sin/cos")
    return Polynomial.from_sympy(poly, STATES + params)


@lru_cache(maxsize=512)
@disk_cached
def recast_polynomial(expr: sp.Expr, params: tuple[str, ...]) -> Polynomial:
    """``expr`` (in ``e`` through sin/cos and the parameters) as an exact polynomial in ``(s_e, c_e, *params)``.

    Cached: the recast is a sympy expansion, and the numeric scans of :mod:`verify.formation.domains` and
    the certificates ask for the same expressions many times.
    """
    return _recast(expr, params)


@lru_cache(maxsize=256)
def _recast_dynamics(e_dot: sp.Expr, params: tuple[str, ...]):
    variables = STATES + params
    g = recast_polynomial(e_dot, params)
    s, c = Polynomial.variable(variables, "s_e"), Polynomial.variable(variables, "c_e")
    return (c * g, -(s * g)), OriginalSystem(("e",), (sp.sstr(e_dot),))


def polynomial_system(e_dot: sp.Expr, params: tuple[str, ...], box) -> SystemSpec:
    """Recast ``e' = e_dot`` exactly into ``(s_e, c_e)`` and wrap it as a SystemSpec (box-independent part cached)."""
    dynamics, original = _recast_dynamics(e_dot, params)
    return SystemSpec(
        states=STATES, parameters=params, dynamics=dynamics, equilibrium=(Fraction(0), Fraction(1)),
        parameter_box=tuple(box), angles=(AngleRecast("e", "s_e", "c_e"),), original=original,
    )
