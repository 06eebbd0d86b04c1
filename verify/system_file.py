"""SYSTEM.yaml loader for ``verify roa``.

Format::

    name: vanderpol                  # optional
    state: [x1, x2]
    dynamics: ["-x2", "x1 + (x1^2 - 1)*x2"]
    lyapunov: "1.5*x1^2 - x1*x2 + x2^2"   # optional; default: quadratic from the linearisation
    parameters: {b: [0.5, 1.5]}           # optional boxes
    angles: [theta]                       # optional: recast sin/cos of these states exactly
    equilibrium: [0, 0]                   # optional, default the origin (angles must be 0 there)
    level: 2.3                            # optional: certify (or refute) this level instead of searching
    degrees: {multiplier: 2}              # optional: degree of the SOS multiplier of dV/dt (default 2)
    algebraic_tolerance: 1e-9             # optional: irrational constants (sqrt(3), pi, ...) become parameters
                                          # in a proved rational interval of about this relative half-width

Strings are parsed by :func:`hybrid.expr.parse_expression`; numbers become exact rationals. Errors are
:class:`SystemFileError` (a ValueError) naming the file, the key path and the reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, ConfigDict, ValidationError, field_validator

from hybrid.errors import ConfigError
from hybrid.expr import ExpressionError, parse_expression
from hybrid.yaml_io import parse_yaml_mapping
from proofs.certificate import AngleRecast, OriginalSystem, SystemSpec
from proofs.exact_psd import ldl_psd
from proofs.exceptions import PolynomialError
from proofs.expr import FUNCTION_NAMES, parse_polynomial
from proofs.polynomial import Polynomial
from proofs.recast import recast_dynamics, trig_to_polynomial

if TYPE_CHECKING:
    import sympy as sp

__all__ = ["SystemFileError", "LoadedSystem", "load_system_file", "load_system_text", "lifted_quadratic", "DIRECT"]


#: read polynomial text straight into exact polynomials (:func:`_build_direct`, no sympy) when it is of that form
#: (True), or always through sympy (False: the reference the tests compare the direct path with)
DIRECT = True


class SystemFileError(ValueError):
    """A SYSTEM.yaml is unreadable or invalid; the message is ``FILE: key.path: reason``."""


Number = int | float | str


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str | None = None
    state: list[str]
    dynamics: list[Number]
    lyapunov: Number | None = None
    parameters: dict[str, tuple[Number, Number]] = {}
    angles: list[str] = []
    equilibrium: list[Number] | None = None
    level: Number | None = None
    degrees: dict[str, int] = {}
    algebraic_tolerance: float = 1e-9

    @field_validator("state")
    @classmethod
    def _names(cls, v: list[str]) -> list[str]:
        if not v:
            raise ValueError("at least one state is needed")
        for n in v:
            if not n.isidentifier():
                raise ValueError(f"{n!r} is not a valid name")
        if len(set(v)) != len(v):
            raise ValueError("repeated state name")
        return v

    @field_validator("degrees")
    @classmethod
    def _degrees(cls, v: dict[str, int]) -> dict[str, int]:
        unknown = set(v) - {"multiplier"}
        if unknown:
            raise ValueError(f"unknown degree key {sorted(unknown)[0]!r} (known: multiplier)")
        if any(d < 0 or d > 8 or d % 2 for d in v.values()):
            raise ValueError("degrees must be even integers in 0..8")
        return v


@dataclass(frozen=True)
class LoadedSystem:
    """A parsed system: the recast polynomial :class:`SystemSpec`, ``V`` and options."""

    path: str
    name: str
    system: SystemSpec
    V: Polynomial
    V_source: str
    level: Fraction | None
    multiplier_degree: int
    assumptions: tuple[str, ...] = ()  # e.g. algebraic constants replaced by parameter intervals


def _rational(value: Any, where: str) -> Fraction:
    try:
        if isinstance(value, bool):
            raise ValueError
        if isinstance(value, float):
            return Fraction(repr(value))  # '0.1' -> 1/10, the number the user wrote
        return Fraction(str(value).strip())
    except (ValueError, ZeroDivisionError):
        raise ValueError(f"{where}: {value!r} is not a number") from None


def lifted_quadratic(p: list[list[Fraction]], original_states: list[str], system: SystemSpec,
                     angles: dict[str, AngleRecast], equilibrium: dict[str, Fraction]) -> Polynomial:
    """:math:`\\xi^T P \\xi` with :math:`\\xi_\\theta \\to \\sin\\theta`, :math:`\\xi_\\theta^2 \\to 2(1-\\cos\\theta)`.

    Both agree with :math:`\\theta^2`, :math:`\\theta \\xi_j` to second order at the equilibrium.
    """
    v = system.variables
    total = Polynomial.zero(v)
    for i, xi in enumerate(original_states):
        for j, xj in enumerate(original_states):
            if not p[i][j]:
                continue
            if i == j and xi in angles:
                term = (1 - Polynomial.variable(v, angles[xi].cos_name)).scale(2)
            else:
                def coord(name: str) -> Polynomial:
                    if name in angles:
                        return Polynomial.variable(v, angles[name].sin_name)
                    return Polynomial.variable(v, name) - equilibrium[name]

                term = coord(xi) * coord(xj)
            total = total + term.scale(p[i][j])
    return total


def _check_scope(expr: sp.Expr, angles: set[str], where: str) -> None:
    """One-line refusal, in formcert's words, of what the exact recast cannot express."""
    import sympy as sp  # the sympy path only (text that is not directly polynomial)

    for f in expr.atoms(sp.Function):
        if f.is_number:
            continue  # a constant such as sin(1): handled as an algebraic/transcendental constant
        if not isinstance(f, sp.sin | sp.cos):
            raise ValueError(f"{where}: {f} is outside what formcert certifies (polynomials in the states and "
                             "parameters, sin/cos of declared angles, constants); recast it with extra states or "
                             "replace it by a polynomial bound")
        if not angles:
            raise ValueError(f"{where}: {f}: declare its argument under 'angles' (sin/cos are recast exactly "
                             "only for declared angle states)")
    for p in expr.atoms(sp.Pow):
        if not p.is_number and not (p.exp.is_Integer and p.exp >= 0):
            raise ValueError(f"{where}: {p} is outside what formcert certifies (only non-negative integer powers "
                             "of states and parameters)")


def _rational_outer(exprs: list[sp.Expr], names: set[str], tolerance: float):
    """Replace each irrational constant (sqrt(3), pi, sin(1), ...) by a parameter whose rational interval
    contains it (width about ``2*tolerance*max(1, |c|)``, containment proved by sympy); sin/cos of an angle
    plus a constant are expanded first. Returns the new expressions and (name, text, lo, hi) per constant."""
    import sympy as sp  # the sympy path only

    out = [sp.expand(sp.expand_trig(e)) for e in exprs]
    consts: dict[sp.Expr, str] = {}
    found: list[tuple[str, str, Fraction, Fraction]] = []
    for e in out:
        for a in sorted(e.atoms(sp.Pow, sp.NumberSymbol, sp.Function), key=sp.default_sort_key):
            if not a.is_number or a.is_Rational or a in consts:
                continue
            value = sp.N(a, 40)
            if not value.is_real:
                raise ValueError(f"constant {a} is not real")
            k = 1
            while f"alg{k}" in names:
                k += 1
            name = f"alg{k}"
            names.add(name)
            width = Fraction(tolerance) * max(1, abs(Fraction(str(sp.N(a, 20)))))
            centre = Fraction(str(value))
            lo, hi = (centre - width).limit_denominator(10**15), (centre + width).limit_denominator(10**15)
            if not (bool((a - sp.Rational(lo.numerator, lo.denominator)).is_positive)
                    and bool((sp.Rational(hi.numerator, hi.denominator) - a).is_positive)):
                raise ValueError(f"constant {a}: cannot prove a rational interval around it")
            consts[a] = name
            found.append((name, str(a), lo, hi))
    if consts:
        subs = {a: sp.Symbol(n, real=True) for a, n in consts.items()}
        out = [sp.expand(e.xreplace(subs)) for e in out]
    return out, found


def _header(model: _Model):
    """Parameters with their boxes and the angle recasts, validated (both paths)."""
    states = model.state
    if len(model.dynamics) != len(states):
        raise ValueError(f"dynamics: expected {len(states)} expressions (one per state), got {len(model.dynamics)}")
    params = list(model.parameters)
    for p in params:
        if not p.isidentifier() or p in states:
            raise ValueError(f"parameters.{p}: invalid or clashes with a state")
    box = []
    for p in params:
        lo = _rational(model.parameters[p][0], f"parameters.{p}[0]")
        hi = _rational(model.parameters[p][1], f"parameters.{p}[1]")
        if lo > hi:
            raise ValueError(f"parameters.{p}: empty interval [{lo}, {hi}]")
        box.append((lo, hi))
    for a in model.angles:
        if a not in states:
            raise ValueError(f"angles: {a!r} is not a state")
    angles = {a: AngleRecast(a, f"sin_{a}", f"cos_{a}") for a in model.angles}
    clash = [n for rec in angles.values() for n in (rec.sin_name, rec.cos_name) if n in states or n in params]
    if clash:
        raise ValueError(f"angles: recast name {clash[0]!r} clashes with a state or parameter")
    return params, box, angles


def _equilibrium(model: _Model, rec_states, angles) -> tuple[dict[str, Fraction], list[Fraction]]:
    """The equilibrium in the original states and in the recast ones (sin 0, cos 1 for angles)."""
    states = model.state
    eq_orig = [Fraction(0)] * len(states)
    if model.equilibrium is not None:
        if len(model.equilibrium) != len(states):
            raise ValueError(f"equilibrium: expected {len(states)} numbers")
        eq_orig = [_rational(v, f"equilibrium[{k}]") for k, v in enumerate(model.equilibrium)]
    eq_map = dict(zip(states, eq_orig, strict=True))
    for a in angles:
        if eq_map[a] != 0:
            raise ValueError(f"equilibrium: angle {a} must be 0 at the equilibrium")
    rec_eq = []
    for x in rec_states:
        if any(x == r.sin_name for r in angles.values()):
            rec_eq.append(Fraction(0))
        elif any(x == r.cos_name for r in angles.values()):
            rec_eq.append(Fraction(1))
        else:
            rec_eq.append(eq_map[x])
    return eq_map, rec_eq


def _finish(model: _Model, where: str, system: SystemSpec, V: Polynomial | None, jacobian, eq_map, angles,
            algebraic) -> LoadedSystem:
    """Equilibrium check, V (given, or from the Lyapunov equation of ``jacobian()``), level, notes."""
    from verify.lmi import lyapunov_equation_exact

    params, box = system.parameters, system.parameter_box
    nominal = {p: (lo + hi) / 2 for p, (lo, hi) in zip(params, box, strict=True)}
    point = dict(zip(system.states, system.equilibrium, strict=True)) | nominal
    for k, f in enumerate(system.dynamics):
        if f.evaluate(point) != 0:
            raise ValueError(f"equilibrium: not an equilibrium (component {k} of the dynamics is non-zero there)")
    if V is not None:
        if any(V.depends_on(p) for p in params):
            raise ValueError("lyapunov: must not depend on parameters")
        source = "file"
    else:
        a = jacobian(nominal)
        try:
            P = lyapunov_equation_exact(a)
        except ValueError as exc:
            raise ValueError(f"lyapunov: {exc}") from None
        if not ldl_psd(P).positive_definite:
            raise ValueError("lyapunov: the linearisation is not Hurwitz (A^T P + P A = -I has no P > 0)")
        V = lifted_quadratic(P, model.state, system, angles, eq_map)
        source = "lyapunov-equation"
    level = None if model.level is None else _rational(model.level, "level")
    if level is not None and level <= 0:
        raise ValueError("level: must be positive")
    notes = tuple(f"{text} -> parameter {name} in [{lo}, {hi}] (rational outer approximation, width {hi - lo})"
                  for name, text, lo, hi in algebraic)
    return LoadedSystem(where, model.name or Path(where).stem, system, V, source, level,
                        model.degrees.get("multiplier", 2), notes)


def _build_direct(model: _Model, where: str) -> LoadedSystem | None:
    """The system read straight into exact polynomials (:func:`proofs.expr.parse_polynomial`: no sympy), or
    None when some text is not directly a polynomial in the states, parameters and sin/cos of declared angles
    (then :func:`_build`'s sympy path decides, and words the refusals). Both paths give the same system."""
    states = model.state
    if len(model.dynamics) != len(states):
        return None
    params, box, angles = _header(model)
    if any(n in FUNCTION_NAMES or n in ("and", "or", "not") for n in list(states) + params):
        return None  # a reserved word as a name: the sympy path refuses it in the grammar's words
    rec_states: list[str] = []
    for x in states:
        rec_states += [angles[x].sin_name, angles[x].cos_name] if x in angles else [x]
    if len(set(rec_states) | set(params)) != len(rec_states) + len(params):
        return None
    variables = tuple(rec_states) + tuple(params)
    pairs = {a: (r.sin_name, r.cos_name) for a, r in angles.items()}
    allowed = {x for x in states if x not in angles} | set(params)
    g = [parse_polynomial(text, variables, pairs, allowed) for text in model.dynamics]
    if any(p is None for p in g):
        return None
    V = None
    if model.lyapunov is not None:
        V = parse_polynomial(model.lyapunov, variables, pairs, allowed)
        if V is None:
            return None
    dyn: list[Polynomial] = []
    for x, gx in zip(states, g, strict=True):
        if x in angles:
            s, c = (Polynomial.variable(variables, n) for n in pairs[x])
            dyn += [c * gx, -(s * gx)]
        else:
            dyn.append(gx)
    eq_map, rec_eq = _equilibrium(model, rec_states, angles)
    original = OriginalSystem(tuple(states), tuple(str(t) for t in model.dynamics)) if angles else None
    system = SystemSpec(tuple(rec_states), tuple(params), tuple(dyn), tuple(rec_eq), tuple(box),
                        tuple(angles.values()), (), original)

    def jacobian(nominal):
        # d/dtheta of g(sin theta, cos theta) at theta = 0 is dg/ds at (s, c) = (0, 1)
        at = dict(zip(system.states, system.equilibrium, strict=True)) | nominal
        return [[gi.diff(pairs[x][0] if x in angles else x).evaluate(at) for x in states] for gi in g]

    return _finish(model, where, system, V, jacobian, eq_map, angles, ())


def _build(model: _Model, where: str) -> LoadedSystem:
    import sympy as sp  # the general path (trigonometric identities, algebraic constants, refusals)

    states = model.state
    if len(model.dynamics) != len(states):
        raise ValueError(f"dynamics: expected {len(states)} expressions (one per state), got {len(model.dynamics)}")
    params, box, angles = _header(model)
    symbols = {n: sp.Symbol(n, real=True) for n in states + params}
    exprs = []
    for k, text in enumerate(model.dynamics):
        try:
            exprs.append(parse_expression(text, symbols))
        except ExpressionError as exc:
            raise ValueError(f"dynamics[{k}]: {exc}") from None
    for k, e in enumerate(exprs):
        _check_scope(e, set(model.angles), f"dynamics[{k}]")
    exprs, algebraic = _rational_outer(exprs, set(states) | set(params), model.algebraic_tolerance)
    for name, _, lo, hi in algebraic:
        params.append(name)
        box.append((lo, hi))
        symbols[name] = sp.Symbol(name, real=True)
    try:
        rec_states, dyn = recast_dynamics(states, exprs, list(angles.values()), params, symbols)
    except PolynomialError as exc:
        raise ValueError(f"dynamics: {exc}") from None
    eq_map, rec_eq = _equilibrium(model, rec_states, angles)
    # with algebraic constants the checker recasts the dynamics as rewritten (constants -> parameters)
    texts = tuple(str(e) for e in exprs) if algebraic else tuple(str(t) for t in model.dynamics)
    original = OriginalSystem(tuple(states), texts) if angles else None
    system = SystemSpec(tuple(rec_states), tuple(params), dyn, tuple(rec_eq), tuple(box),
                        tuple(angles.values()), (), original)
    V = None
    if model.lyapunov is not None:
        try:
            vexpr = parse_expression(model.lyapunov, symbols)
            V = trig_to_polynomial(vexpr, list(angles.values()), symbols, system.variables)
        except (ExpressionError, PolynomialError) as exc:
            raise ValueError(f"lyapunov: {exc}") from None

    def jacobian(nominal):
        # Jacobian of the original dynamics at the equilibrium (nominal parameters), exactly
        subs = {symbols[x]: sp.Rational(str(eq_map[x])) for x in states}
        subs |= {symbols[p]: sp.Rational(str(v)) for p, v in nominal.items()}
        a = []
        for f in exprs:
            row = []
            for x in states:
                d = sp.expand(sp.diff(f, symbols[x]).subs(subs))  # exact (no nsimplify: it would
                # turn the midpoint of an algebraic constant's interval back into the constant)
                if not d.is_Rational:
                    raise ValueError(f"lyapunov: linearisation entry {d} is not rational; give 'lyapunov' explicitly")
                row.append(Fraction(int(d.p), int(d.q)))
            a.append(row)
        return a

    return _finish(model, where, system, V, jacobian, eq_map, angles, algebraic)


def load_system_text(text: str, where: str = "<string>") -> LoadedSystem:
    try:
        data = parse_yaml_mapping(text, where, "system file")
    except ConfigError as exc:
        raise SystemFileError(f"{where}: {exc.reason}") from None
    try:
        model = _Model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        path = ".".join(str(p) for p in err["loc"]) or "(top)"
        raise SystemFileError(f"{where}: {path}: {err['msg']}") from None
    try:
        return (_build_direct(model, where) if DIRECT else None) or _build(model, where)
    except ValueError as exc:
        raise SystemFileError(f"{where}: {exc}") from None


def load_system_file(path: str | Path) -> LoadedSystem:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SystemFileError(f"{path}: cannot read: {exc.strerror if isinstance(exc, OSError) else exc}") from None
    return load_system_text(text, str(path))
