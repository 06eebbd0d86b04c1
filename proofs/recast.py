"""Exact trigonometric recast: :math:`\\theta \\mapsto (s, c) = (\\sin\\theta, \\cos\\theta)`, :math:`s^2+c^2=1`.

For an angle state :math:`\\theta` with :math:`\\dot\\theta = g`, the recast states obey
:math:`\\dot s = c\\, g`, :math:`\\dot c = -s\\, g`; every other state keeps its equation with
:math:`\\sin\\theta, \\cos\\theta` replaced by :math:`s, c`. The checker re-derives these polynomials from
the original strings (parsed by the safe grammar) and compares them exactly with the claim's dynamics,
so a certificate about the recast system is a statement about the true system.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from proofs.exceptions import PolynomialError
from proofs.expr import ExpressionError, parse_expression, parse_polynomial
from proofs.polynomial import Polynomial
from proofs.system import AngleRecast, SystemSpec

if TYPE_CHECKING:
    import sympy as sp

__all__ = ["trig_to_polynomial", "recast_dynamics", "check_recast", "DIRECT"]

#: read ``original`` straight into exact polynomials (:func:`proofs.expr.parse_polynomial`) when it is of that
#: form (True) or always through sympy as before (False: the baseline of ``benchmarks/bench_checker.py``)
DIRECT = True


def trig_to_polynomial(expr: sp.Expr, angles: Sequence[AngleRecast], symbols: Mapping[str, sp.Symbol],
                       variables: Sequence[str]) -> Polynomial:
    """Replace :math:`\\sin\\theta, \\cos\\theta` by their recast names; the angle may appear nowhere else."""
    import sympy as sp  # here: polynomial text is read without sympy (check_recast's direct path, verify roa)

    expr = sp.expand_trig(sp.expand(expr))
    subs = {}
    for a in angles:
        th = symbols[a.angle]
        subs[sp.sin(th)] = sp.Symbol(a.sin_name, real=True)
        subs[sp.cos(th)] = sp.Symbol(a.cos_name, real=True)
    out = sp.expand(expr.subs(subs))
    left = {str(s) for s in out.free_symbols} & {a.angle for a in angles}
    if left:
        raise PolynomialError(f"angle {sorted(left)[0]} appears outside sin/cos; cannot recast exactly")
    return Polynomial.from_sympy(out, variables)


def recast_dynamics(original_states: Sequence[str], original_dynamics: Sequence[sp.Expr],
                    angles: Sequence[AngleRecast], parameters: Sequence[str],
                    symbols: Mapping[str, sp.Symbol]) -> tuple[tuple[str, ...], tuple[Polynomial, ...]]:
    """Recast states (angles replaced by sin, cos in place) and their exact polynomial dynamics."""
    by_angle = {a.angle: a for a in angles}
    states: list[str] = []
    for x in original_states:
        if x in by_angle:
            states += [by_angle[x].sin_name, by_angle[x].cos_name]
        else:
            states.append(x)
    variables = tuple(states) + tuple(parameters)
    dyn: list[Polynomial] = []
    for x, fx in zip(original_states, original_dynamics, strict=True):
        g = trig_to_polynomial(fx, angles, symbols, variables)
        if x in by_angle:
            s = Polynomial.variable(variables, by_angle[x].sin_name)
            c = Polynomial.variable(variables, by_angle[x].cos_name)
            dyn += [c * g, -(s * g)]
        else:
            dyn.append(g)
    return tuple(states), tuple(dyn)


def check_recast(system: SystemSpec) -> list[str]:
    """Failures (empty if the claim's polynomial dynamics are exactly the recast of ``system.original``)."""
    original = system.original
    if original is None:
        return []
    fast = _direct_recast(system) if DIRECT else None
    if fast is not None:
        return _compare(system, *fast)
    import sympy as sp  # only text the direct path cannot read (e.g. sin(2*theta)) needs sympy

    names = list(original.states) + list(system.parameters)
    symbols = {n: sp.Symbol(n, real=True) for n in names}
    try:
        exprs = [parse_expression(text, symbols) for text in original.dynamics]
        states, dyn = recast_dynamics(original.states, exprs, system.angles, system.parameters, symbols)
    except (ExpressionError, PolynomialError) as exc:
        return [f"original system cannot be recast: {exc}"]
    return _compare(system, states, dyn)


def _direct_recast(system: SystemSpec):
    """The recast by :func:`proofs.expr.parse_polynomial` (no sympy), or None when some equation needs sympy."""
    original = system.original
    by_angle = {a.angle: a for a in system.angles}
    states: list[str] = []
    for x in original.states:
        states += [by_angle[x].sin_name, by_angle[x].cos_name] if x in by_angle else [x]
    if len(set(states)) != len(states):
        return None
    variables = tuple(states) + tuple(system.parameters)
    angles = {a.angle: (a.sin_name, a.cos_name) for a in system.angles}
    allowed = {x for x in original.states if x not in by_angle} | set(system.parameters)  # as the sympy path
    dyn: list[Polynomial] = []
    for x, text in zip(original.states, original.dynamics, strict=True):
        g = parse_polynomial(text, variables, angles, allowed)
        if g is None:
            return None
        if x in by_angle:
            s = Polynomial.variable(variables, by_angle[x].sin_name)
            c = Polynomial.variable(variables, by_angle[x].cos_name)
            dyn += [c * g, -(s * g)]
        else:
            dyn.append(g)
    return tuple(states), tuple(dyn)


def _compare(system: SystemSpec, states, dyn) -> list[str]:
    if set(states) != set(system.states) or len(states) != len(system.states):
        return [f"recast states {states} differ from the claim's states {system.states}"]
    failures = []
    for name, poly in zip(states, dyn, strict=True):
        mine = system.dynamics[system.states.index(name)]
        if poly.rename(system.variables) != mine:
            failures.append(f"recast dynamics of {name} differ from the claim's (recast gives {poly})")
    return failures
