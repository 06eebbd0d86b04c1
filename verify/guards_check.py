"""Decide, exactly, whether each robot's switching rules cover every configuration and never overlap.

The question is posed to z3 over the real measurement variables of the rules (``l_ij >= 0``,
``delta_j >= 0``) with the config's constants substituted as exact rationals. Every witness z3
returns is re-evaluated in exact rational arithmetic by sympy before it is reported, so a reported
gap or overlap never rests on the SMT solver alone.

Domain note: measurements are treated as independent nonnegative reals. Geometry couples some of
them (triangle inequalities between three robots); a gap whose witness violates them is
unreachable, which this check does not try to exclude, so it may over-report, never under-report.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from fractions import Fraction

import sympy as sp
import z3

from hybrid.automaton import HybridAutomaton
from hybrid.formation import Formation, Rule

__all__ = ["GuardIssue", "RobotGuardReport", "GuardReport", "check_guards", "to_z3"]


@dataclass(frozen=True)
class GuardIssue:
    kind: str  # "gap", "overlap", "undecided", "desired-mode"
    robot: str
    rules: tuple[int, ...]  # indices into the robot's rule list
    witness: dict[str, str]  # measurement name -> exact rational as text
    detail: str


@dataclass(frozen=True)
class RobotGuardReport:
    robot: str
    variables: tuple[str, ...]
    n_rules: int
    issues: tuple[GuardIssue, ...]


@dataclass(frozen=True)
class GuardReport:
    robots: tuple[RobotGuardReport, ...]
    issues: tuple[GuardIssue, ...]
    undeclared_modes: tuple[tuple[str, str, str], ...]
    elapsed: float
    z3_version: str = field(default_factory=z3.get_version_string)

    @property
    def ok(self) -> bool:
        return not self.issues


class NotPolynomial(ValueError):
    pass


def to_z3(expr: sp.Basic, env: dict[sp.Symbol, z3.ArithRef]):
    """Translate a polynomial sympy relational/Boolean into z3 (exact rationals)."""
    if isinstance(expr, sp.Symbol):
        return env[expr]
    if expr is sp.true:
        return z3.BoolVal(True)
    if expr is sp.false:
        return z3.BoolVal(False)
    if isinstance(expr, sp.Rational):
        return z3.RealVal(f"{expr.p}/{expr.q}")
    if isinstance(expr, sp.Float):
        f = Fraction(str(expr))
        return z3.RealVal(f"{f.numerator}/{f.denominator}")
    if isinstance(expr, sp.Add):
        return z3.Sum([to_z3(a, env) for a in expr.args])
    if isinstance(expr, sp.Mul):
        return z3.Product([to_z3(a, env) for a in expr.args])
    if isinstance(expr, sp.Pow) and expr.exp.is_Integer and expr.exp >= 0:
        base = to_z3(expr.base, env)
        out = z3.RealVal(1)
        for _ in range(int(expr.exp)):
            out = out * base
        return out
    rel = {sp.StrictLessThan: lambda a, b: a < b, sp.LessThan: lambda a, b: a <= b,
           sp.StrictGreaterThan: lambda a, b: a > b, sp.GreaterThan: lambda a, b: a >= b,
           sp.Eq: lambda a, b: a == b, sp.Ne: lambda a, b: a != b}
    for cls, fn in rel.items():
        if type(expr) is cls:
            return fn(to_z3(expr.lhs, env), to_z3(expr.rhs, env))
    if isinstance(expr, sp.And):
        return z3.And(*[to_z3(a, env) for a in expr.args])
    if isinstance(expr, sp.Or):
        return z3.Or(*[to_z3(a, env) for a in expr.args])
    if isinstance(expr, sp.Not):
        return z3.Not(to_z3(expr.args[0], env))
    raise NotPolynomial(f"cannot decide exactly: '{expr}' is not polynomial")


def _exact_constants(formation: Formation) -> dict[sp.Symbol, sp.Rational]:
    out = {}
    for name, value in formation.constant_values().items():
        f = Fraction(repr(float(value)))  # the decimal the user wrote, exactly
        out[sp.Symbol(name, real=True)] = sp.Rational(f.numerator, f.denominator)
    return out


def _model_value(model: z3.ModelRef, var) -> sp.Rational:
    val = model.eval(var, model_completion=True)
    if z3.is_rational_value(val):
        return sp.Rational(val.numerator_as_long(), val.denominator_as_long())
    # an algebraic number: take a close rational; the exact re-evaluation decides whether it still holds
    approx = val.approx(30)
    return sp.Rational(approx.numerator_as_long(), approx.denominator_as_long())


def _holds(guard: sp.Basic, point: dict[sp.Symbol, sp.Rational]) -> bool:
    value = guard.subs(point)
    if value not in (sp.true, sp.false):
        value = sp.simplify(value)
    if value not in (sp.true, sp.false):
        raise ValueError(f"guard did not evaluate to a truth value at the witness: {value}")
    return bool(value)


def _check_robot(robot: str, rules: tuple[Rule, ...], consts, timeout_ms: int,
                 max_gaps: int = 32) -> RobotGuardReport:
    guards = [r.guard.subs(consts) for r in rules]
    symbols = sorted(set().union(*(g.free_symbols for g in guards)), key=str)
    env = {s: z3.Real(str(s)) for s in symbols}
    domain = [env[s] >= 0 for s in symbols]
    issues: list[GuardIssue] = []

    def solve(formula):
        solver = z3.Solver()
        solver.set("timeout", timeout_ms)
        solver.add(*domain, formula)
        return solver.check(), solver

    try:
        zg = [to_z3(g, env) for g in guards]
    except NotPolynomial as exc:
        issues.append(GuardIssue("undecided", robot, (), {}, str(exc)))
        return RobotGuardReport(robot, tuple(map(str, symbols)), len(rules), tuple(issues))

    def witness_of(solver):
        model = solver.model()
        return {s: _model_value(model, env[s]) for s in symbols}

    # coverage: enumerate the gap cells (distinct truth patterns of the atomic comparisons) where no
    # rule fires, blocking each pattern found so that every kind of gap is reported once
    atoms = sorted({a for g in guards for a in g.atoms(sp.core.relational.Relational)}, key=str)
    z_atoms = [to_z3(a, env) for a in atoms]
    gap = z3.And(*[z3.Not(g) for g in zg]) if zg else z3.BoolVal(True)
    blocked = []
    for _ in range(max_gaps):
        status, solver = solve(z3.And(gap, *blocked))
        if status == z3.unknown:
            issues.append(GuardIssue("undecided", robot, (), {},
                                     f"coverage: z3 returned unknown ({solver.reason_unknown()})"))
        if status != z3.sat:
            break
        point = witness_of(solver)
        if any(_holds(g, point) for g in guards):
            issues.append(GuardIssue("undecided", robot, (), _fmt(point),
                                     "z3 reported a gap whose witness did not re-evaluate exactly"))
            break
        pattern = [_holds(a, point) for a in atoms]
        cell = _describe_cell(atoms, point)
        issues.append(GuardIssue("gap", robot, (), _fmt(point), f"no rule fires where {cell}"))
        blocked.append(z3.Not(z3.And(*[za if v else z3.Not(za) for za, v in zip(z_atoms, pattern, strict=True)])))

    # overlaps between rules that select different controllers
    for a, b in itertools.combinations(range(len(rules)), 2):
        if rules[a].controller == rules[b].controller:
            continue
        status, solver = solve(z3.And(zg[a], zg[b]))
        if status == z3.sat:
            point = witness_of(solver)
            if _holds(guards[a], point) and _holds(guards[b], point):
                both = f"rules {a} ({rules[a].controller}) and {b} ({rules[b].controller}) both fire"
                issues.append(GuardIssue("overlap", robot, (a, b), _fmt(point), both))
            else:
                issues.append(GuardIssue("undecided", robot, (a, b), _fmt(point),
                                         "z3 reported an overlap whose witness did not re-evaluate exactly"))
        elif status == z3.unknown:
            issues.append(GuardIssue("undecided", robot, (a, b), {},
                                     f"overlap: z3 returned unknown ({solver.reason_unknown()})"))
    return RobotGuardReport(robot, tuple(map(str, symbols)), len(rules), tuple(issues))


def _describe_cell(atoms, point) -> str:
    """The cell of a witness as ``lhs op rhs`` (op in <, =, >) for each compared pair, e.g. ``l13 = 3/2``."""
    parts = []
    for pair in dict.fromkeys((a.lhs, a.rhs) for a in atoms):
        diff = sp.nsimplify((pair[0] - pair[1]).subs(point))
        op = "=" if diff == 0 else ("<" if diff < 0 else ">")
        parts.append(f"{pair[0]} {op} {pair[1]}")
    return ", ".join(parts)


def _fmt(point: dict[sp.Symbol, sp.Rational]) -> dict[str, str]:
    return {str(k): str(v) for k, v in point.items()}


def desired_measurements(formation: Formation) -> dict[str, float]:
    """Guard measurements at the desired formation (straight motion, all headings equal, no obstacle)."""
    shape = formation.desired_shape()
    out: dict[str, float] = {}
    for a in formation.robots:
        for b in formation.robots:
            if a.name == b.name or a.name not in shape or b.name not in shape:
                continue
            ca, cb = shape[a.name], shape[b.name]
            pbx, pby = cb[0] + b.d, cb[1]
            out[f"l_{a.name}_{b.name}"] = float(sp.sqrt((pbx - ca[0]) ** 2 + (pby - ca[1]) ** 2))
        out[f"delta_{a.name}"] = float("inf")
    return out


def _check_desired(formation: Formation, consts) -> list[GuardIssue]:
    """At the desired formation each switching robot's rules must select the desired mode's controller."""
    issues = []
    values = desired_measurements(formation)
    desired = formation.mode(formation.desired_mode)
    for robot in dict.fromkeys(r.robot for r in formation.rules):
        rules = formation.rules_of(robot)
        want = desired.controller_of(robot)
        point = {}
        for g in (r.guard for r in rules):
            for s in g.free_symbols:
                if str(s) in values:
                    v = values[str(s)]
                    point[s] = sp.oo if v == float("inf") else _rational(v)
        missing = {str(s) for r in rules for s in r.guard.subs(consts).free_symbols} - {str(s) for s in point}
        if missing:
            continue  # a measurement of a robot without a formation-defined place
        firing = [i for i, r in enumerate(rules) if _holds(r.guard.subs(consts), point)]
        chosen = {rules[i].controller for i in firing}
        if chosen != {want}:
            got = ", ".join(sorted(chosen)) or "no rule"
            issues.append(GuardIssue(
                "desired-mode", robot, tuple(firing),
                {str(k): (str(float(v)) if v != sp.oo else "inf") for k, v in point.items()},
                f"at the desired formation the rules select {got}, not {want} of mode '{formation.desired_mode}'"))
    return issues


def check_guards(formation: Formation, timeout_ms: int = 20_000) -> GuardReport:
    """Check coverage and disjointness of every robot's rules, and the desired mode's consistency."""
    start = time.perf_counter()
    automaton = HybridAutomaton.from_formation(formation)
    consts = _exact_constants(formation)
    robots = tuple(_check_robot(r, automaton.rules_of(r), consts, timeout_ms) for r in automaton.switching_robots)
    issues = [i for r in robots for i in r.issues]
    issues.extend(_check_desired(formation, consts))
    return GuardReport(robots, tuple(issues), automaton.undeclared, time.perf_counter() - start)


def _rational(v: float) -> sp.Rational:
    f = Fraction(v)
    return sp.Rational(f.numerator, f.denominator)
