"""Rigorous interval evaluation of expressions of the safe grammar, and the ``interval_inclusion`` claim.

Evaluation uses the outward-rounded interval arithmetic of :mod:`proofs.interval_arith` (binary64
ends moved outward at every operation; ``sin``/``cos`` ends from Arb balls), on the sympy tree produced
by :func:`proofs.expr.parse_expression` — never ``eval``. The tree is compiled once into closures
(cached per expression), so a split tree's thousands of leaves do not re-walk it. Interval ends are
compared with the rational bounds exactly. Supported: rationals, + - * /, integer powers, ``sqrt``,
``sin``, ``cos``, ``pi``.

``interval_inclusion``
    For every point of a rational box :math:`B \\subset \\mathbb{R}^n`, each constraint
    :math:`\\mathrm{lo}_k \\le f_k(x) \\le \\mathrm{hi}_k` (or strict) holds. The proof is a *split tree*:
    a binary tree whose internal nodes split one variable of their box at a rational point and whose
    leaves are boxes on which interval evaluation of every :math:`f_k` lands inside its bounds. The
    leaves of a split tree cover the root box by construction, so the checker only re-evaluates them.
"""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import mpmath

from proofs import interval_arith as ia
from proofs.claims import ClaimKind, register_claim_kind
from proofs.exceptions import CertificateFormatError, ClaimError
from proofs.expr import ExpressionError, parse_expression
from proofs.polynomial import format_rational, parse_rational

if TYPE_CHECKING:
    import sympy as sp

__all__ = ["interval_eval", "Constraint", "SplitNode", "IntervalInclusionData", "IntervalInclusionClaim",
           "leaf_violation", "point_violation", "PRECISION_BITS", "iv_precision"]

#: binary64 ends (the arithmetic of :mod:`proofs.interval_arith`); kept as a name for the JSON readers
PRECISION_BITS = 53
iv = mpmath.iv


@contextlib.contextmanager
def iv_precision(bits: int):
    """``mpmath.iv`` at ``bits`` for the block, restored after (``mpmath.workprec`` does not reach ``iv``,
    and other code in the process may have moved ``iv.prec``: a check must not depend on what ran before)."""
    old = iv.prec
    iv.prec = bits
    try:
        yield
    finally:
        iv.prec = old


def _box(box: Mapping[str, tuple[Fraction, Fraction]]) -> dict[str, ia.Interval]:
    """Each rational side as an outward float interval, converted once per box."""
    return {k: ia.hull(lo, hi) for k, (lo, hi) in box.items()}


def interval_eval(expr: sp.Basic, box: Mapping[str, tuple[Fraction, Fraction]]):
    """An interval (:class:`mpmath.iv.mpf`, exact float ends) containing ``expr`` over ``box``."""
    lo, hi = _compiled(expr)(_box(box))
    return iv.mpf([lo, hi])


@functools.lru_cache(maxsize=8192)
def _compiled(e: sp.Basic) -> Callable[[dict], ia.Interval]:
    """``e`` as a tree of closures over an interval box: the sympy tree is walked once, not at every leaf."""
    return _compile(e)


def _compile(e: sp.Basic) -> Callable[[dict], ia.Interval]:  # noqa: C901 - one branch per node of the grammar
    import sympy as sp  # the expressions are sympy trees: sympy is loaded by whoever built them

    if isinstance(e, sp.Symbol):
        name = str(e)
        return lambda box: box[name]
    if isinstance(e, sp.Rational):
        const = ia.from_rational(Fraction(int(e.p), int(e.q)))
        return lambda box: const
    if e is sp.pi:
        return lambda box: ia.PI
    if isinstance(e, sp.Add | sp.Mul):
        first, *rest = (_compile(a) for a in e.args)
        op = ia.add if isinstance(e, sp.Add) else ia.mul

        def fold(box):
            total = first(box)
            for f in rest:
                total = op(total, f(box))
            return total
        return fold
    if isinstance(e, sp.Pow):
        return _compile_power(e, _compile(e.base))
    if isinstance(e, sp.sin | sp.cos):
        arg, fn = _compile(e.args[0]), ia.sin if isinstance(e, sp.sin) else ia.cos
        return lambda box: fn(arg(box))
    name = type(e).__name__

    def unsupported(box):
        raise ClaimError(f"unsupported function in interval evaluation: {name}")
    return unsupported


def _compile_power(e: sp.Pow, base: Callable[[dict], ia.Interval]) -> Callable[[dict], ia.Interval]:
    import sympy as sp  # the expressions are sympy trees: sympy is loaded by whoever built them

    if e.exp == sp.Rational(1, 2):
        def square_root(box):
            b = base(box)
            if b[0] < 0:
                raise ClaimError(f"sqrt of a possibly negative interval in {e}")
            return ia.sqrt(b)
        return square_root
    if e.exp == sp.Rational(-1, 2):
        def inverse_square_root(box):
            b = base(box)
            if b[0] <= 0:
                raise ClaimError(f"1/sqrt of a possibly nonpositive interval in {e}")
            return ia.inverse(ia.sqrt(b))
        return inverse_square_root
    if e.exp.is_Integer:
        n = int(e.exp)
        if n >= 0:
            return lambda box: ia.power(base(box), n)

        def inverse_power(box):
            b = base(box)
            if b[0] <= 0 <= b[1]:
                raise ClaimError(f"division by an interval containing 0 in {e}")
            return ia.inverse(ia.power(b, -n))
        return inverse_power

    def unsupported_power(box):
        raise ClaimError(f"unsupported power {e.exp}")
    return unsupported_power


@dataclass(frozen=True)
class Constraint:
    """``lower <= expr <= upper`` (None: unbounded side); ``strict`` makes both sides strict."""

    name: str
    text: str
    expr: sp.Basic
    lower: Fraction | None
    upper: Fraction | None
    strict: bool = False


@dataclass(frozen=True)
class SplitNode:
    """A node of the split tree: a leaf (``var`` None) or a split of ``var`` at ``at``."""

    var: str | None = None
    at: Fraction | None = None
    low: SplitNode | None = None
    high: SplitNode | None = None

    def count_leaves(self) -> int:
        return 1 if self.var is None else self.low.count_leaves() + self.high.count_leaves()


@dataclass(frozen=True)
class IntervalInclusionData:
    variables: tuple[str, ...]
    box: tuple[tuple[Fraction, Fraction], ...]
    constraints: tuple[Constraint, ...]
    tree: SplitNode


def _inside(value: ia.Interval, c: Constraint) -> bool:
    """Whether every point of ``value`` meets ``c`` (float ends against rationals: exact comparisons)."""
    lo, hi = value
    if c.lower is not None and not (lo > c.lower if c.strict else lo >= c.lower):
        return False
    if c.upper is not None and not (hi < c.upper if c.strict else hi <= c.upper):
        return False
    return not (math.isnan(lo) or math.isnan(hi))


def leaf_violation(constraints: Sequence[Constraint], box: Mapping[str, tuple[Fraction, Fraction]]) -> str | None:
    """None when interval evaluation proves every constraint on ``box``; else the first that is not proved."""
    fbox = _box(box)
    for c in constraints:
        try:
            value = _compiled(c.expr)(fbox)
        except (ClaimError, ZeroDivisionError, ValueError, OverflowError) as exc:
            return f"{c.name}: {exc}"
        if not _inside(value, c):
            return f"{c.name}: {c.text} in [{mpmath.nstr(value[0], 8)}, {mpmath.nstr(value[1], 8)}]"
    return None


def point_violation(constraints: Sequence[Constraint], point: Mapping[str, Fraction]) -> str | None:
    """A constraint *proved violated* at the rational ``point`` (interval evaluation lands fully outside)."""
    fbox = _box({k: (v, v) for k, v in point.items()})
    for c in constraints:
        lo, hi = _compiled(c.expr)(fbox)
        below = c.lower is not None and (hi <= c.lower if c.strict else hi < c.lower)
        above = c.upper is not None and (lo >= c.upper if c.strict else lo > c.upper)
        if below or above:
            return f"{c.name}: {c.text} = [{mpmath.nstr(lo, 10)}, {mpmath.nstr(hi, 10)}]"
    return None


# ---------------------------------------------------------------------------------------------- JSON
def split_tree_from_json(data: Any, depth: int = 0) -> SplitNode:
    if depth > 64:
        raise CertificateFormatError("claim.tree: deeper than 64")
    if data == "leaf":
        return SplitNode()
    if not isinstance(data, list) or len(data) != 4:
        raise CertificateFormatError("claim.tree: expected 'leaf' or [var, at, low, high]")
    var, at, low, high = data
    if not isinstance(var, str):
        raise CertificateFormatError("claim.tree: split variable must be a name")
    return SplitNode(var, parse_rational(at, "claim.tree.at"), split_tree_from_json(low, depth + 1),
                     split_tree_from_json(high, depth + 1))


def split_tree_to_json(node: SplitNode) -> Any:
    if node.var is None:
        return "leaf"
    return [node.var, format_rational(node.at), split_tree_to_json(node.low), split_tree_to_json(node.high)]


def parse_constraint_expr(text: str, variables: Sequence[str]) -> sp.Basic:
    import sympy as sp  # here, not at the top: importing the claim registry must not load sympy (verify roa)

    try:
        return parse_expression(text, {v: sp.Symbol(v, real=True) for v in variables})
    except ExpressionError as exc:
        raise CertificateFormatError(f"claim.constraints: {exc}") from None


@register_claim_kind
class IntervalInclusionClaim(ClaimKind):
    """Every point of a box satisfies every constraint; proved by a split tree of interval evaluations."""

    name = "interval_inclusion"

    def parse(self, data, system):
        raw = data.get("variables", ())
        variables = tuple(raw) if isinstance(raw, list) else ()
        if not variables or not all(isinstance(v, str) and v.isidentifier() for v in variables):
            raise CertificateFormatError("claim.variables: expected a list of names")
        if len(set(variables)) != len(variables):  # a repeated name would keep only its last interval
            raise CertificateFormatError("claim.variables: repeated name")
        box_raw = data.get("box")
        if not isinstance(box_raw, list) or len(box_raw) != len(variables):
            raise CertificateFormatError("claim.box: one [lo, hi] per variable")
        box = []
        for i, b in enumerate(box_raw):
            if not isinstance(b, list) or len(b) != 2:
                raise CertificateFormatError(f"claim.box[{i}]: expected [lo, hi]")
            lo, hi = parse_rational(b[0], f"claim.box[{i}]"), parse_rational(b[1], f"claim.box[{i}]")
            if lo > hi:
                raise ClaimError(f"claim.box[{i}]: empty interval")
            box.append((lo, hi))
        constraints = []
        for i, c in enumerate(data.get("constraints", [])):
            if (not isinstance(c, Mapping) or "expr" not in c or "name" not in c
                    or set(c) - {"name", "expr", "lower", "upper", "strict"}):
                raise CertificateFormatError(f"claim.constraints[{i}]: expected {{name, expr, lower?, upper?, "
                                             "strict?}} and no other key")
            if not isinstance(c.get("strict", False), bool) or not isinstance(c["expr"], str):
                raise CertificateFormatError(f"claim.constraints[{i}]: expr must be a string, strict a boolean")
            lower = None if c.get("lower") is None else parse_rational(c["lower"], f"claim.constraints[{i}].lower")
            upper = None if c.get("upper") is None else parse_rational(c["upper"], f"claim.constraints[{i}].upper")
            constraints.append(Constraint(str(c["name"]), str(c["expr"]), parse_constraint_expr(c["expr"], variables),
                                          lower, upper, bool(c.get("strict", False))))
        if not constraints:
            raise ClaimError("claim.constraints: at least one constraint")
        return IntervalInclusionData(variables, tuple(box), tuple(constraints),
                                     split_tree_from_json(data.get("tree", "leaf")))

    def encode(self, data):
        return {
            "variables": list(data.variables),
            "box": [[format_rational(lo), format_rational(hi)] for lo, hi in data.box],
            "constraints": [{"name": c.name, "expr": c.text, "strict": bool(c.strict),
                             "lower": None if c.lower is None else format_rational(c.lower),
                             "upper": None if c.upper is None else format_rational(c.upper)}
                            for c in data.constraints],
            "tree": split_tree_to_json(data.tree),
        }

    def obligations(self, system, data):
        return ()

    def preconditions(self, system, data):
        box = dict(zip(data.variables, data.box, strict=True))
        stack = [(data.tree, box)]
        while stack:
            node, b = stack.pop()
            if node.var is None:
                why = leaf_violation(data.constraints, b)
                if why:
                    where = ", ".join(f"{k} in [{format_rational(lo)}, {format_rational(hi)}]"
                                      for k, (lo, hi) in b.items())
                    return [f"leaf not proved: {why} (box {where})"]
                continue
            if node.var not in b:
                return [f"split on unknown variable {node.var}"]
            lo, hi = b[node.var]
            if not lo < node.at < hi:
                return [f"split point {node.at} of {node.var} outside ({lo}, {hi})"]
            stack.append((node.low, {**b, node.var: (lo, node.at)}))
            stack.append((node.high, {**b, node.var: (node.at, hi)}))
        return []

    def meaning(self, system, data):
        names = ", ".join(c.name for c in data.constraints)
        return f"every point of the box satisfies {names}"
