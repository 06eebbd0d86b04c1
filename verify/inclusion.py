"""Decide "every point of a box satisfies these constraints": an ``interval_inclusion`` certificate or a point.

The search half of the ``interval_inclusion`` claim of :mod:`proofs.interval`: branch and bound on the
widest (relative) side of the box until interval evaluation proves every constraint on every leaf
(the split tree is then the certificate, re-checked by :func:`proofs.checker.check_certificate`), or a
rational point is found at which interval evaluation proves a constraint violated (the witness), or
the budget runs out (INCONCLUSIVE).

Disjunctions (``a < 0 or b < 0``, needed when a guard is a premise: "guard false, or the target's domain
holds") are stated as one constraint through a smooth upper bound of the minimum,
:func:`min_upper_bound`, so that the trusted checker needs no new claim kind.
"""

from __future__ import annotations

import itertools
import random
from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

from proofs.certificate import Certificate, Claim, SystemSpec
from proofs.checker import check_certificate
from proofs.interval import (
    Constraint,
    IntervalInclusionData,
    SplitNode,
    leaf_violation,
    parse_constraint_expr,
    point_violation,
)
from proofs.polynomial import Polynomial
from proofs.verdict import Verdict

__all__ = ["InclusionOptions", "InclusionResult", "decide_inclusion", "bisect_box", "min_upper_bound", "MIN_SMOOTHING"]

#: ``eps`` of :func:`min_upper_bound` (its overestimate of the minimum is at most ``eps``)
MIN_SMOOTHING = sp.Rational(1, 10**6)


def min_upper_bound(terms: list[sp.Expr], eps: sp.Rational = MIN_SMOOTHING) -> sp.Expr:
    r"""An expression of the safe grammar that is :math:`\ge \min(\text{terms})` everywhere.

    .. math:: \min(a, b) = \tfrac12(a + b - |a - b|) \le \tfrac12(a + b + \varepsilon - \sqrt{(a-b)^2 + \varepsilon^2})

    since :math:`\sqrt{x^2 + \varepsilon^2} \le |x| + \varepsilon`. Proving the bound ``< 0`` therefore
    proves that some term is ``< 0`` (the grammar has no ``abs``; ``sqrt(x**2)`` would become one).
    """
    out = terms[0]
    for t in terms[1:]:
        out = (out + t + eps - sp.sqrt((out - t) ** 2 + eps**2)) / 2
    return out


@dataclass(frozen=True)
class InclusionOptions:
    """Budget of the branch and bound (and of the random witness search when it gives up)."""

    max_leaves: int = 4000
    max_depth: int = 24
    samples: int = 200
    seed: int = 0
    #: past the budget, try the box's corners as witnesses when it has at most this many variables (None: always)
    corner_limit: int | None = 12


@dataclass(frozen=True)
class InclusionResult:
    """CERTIFIED (``certificate``), REFUTED (``witness``: the point and the violated constraint) or INCONCLUSIVE."""

    verdict: Verdict
    reason: str
    certificate: Certificate | None
    witness: dict | None
    leaves: int
    constraints: tuple[Constraint, ...]


def _constraint(raw) -> Constraint:
    name, text, expr, lo, hi, strict = raw
    return Constraint(name, text, expr, lo, hi, strict)


def decide_inclusion(variables: tuple[str, ...], box: tuple[tuple[Fraction, Fraction], ...], raw_constraints,
                     options: InclusionOptions = InclusionOptions()) -> InclusionResult:
    """Prove or refute that every point of ``box`` satisfies every constraint.

    ``raw_constraints``: ``(name, text, sympy expr, lower, upper, strict)`` over the symbols ``variables``.
    The expressions are round-tripped through the safe grammar first, exactly as the checker reads them.
    """
    constraints = tuple(_constraint(c) for c in raw_constraints)
    constraints = tuple(Constraint(c.name, sp.sstr(c.expr), parse_constraint_expr(sp.sstr(c.expr), variables),
                                   c.lower, c.upper, c.strict) for c in constraints)
    root = dict(zip(variables, box, strict=True))
    tree, n_leaves = bisect_box(constraints, root, options.max_leaves, options.max_depth, options.corner_limit)
    leaves = [n_leaves]
    if isinstance(tree, dict) and "undecided" in tree:
        point = _random_witness(constraints, root, options)
        if point is not None:
            tree = point
    if isinstance(tree, dict):
        if "point" in tree:
            wit = {"point": {k: str(v) for k, v in tree["point"].items()}, "violated": tree["violated"]}
            return InclusionResult(Verdict.REFUTED, f"a point of the box violates {tree['violated']}", None, wit,
                                   leaves[0], constraints)
        return InclusionResult(Verdict.INCONCLUSIVE, f"interval bisection did not close within "
                                                     f"{options.max_leaves} leaves", None, None, leaves[0],
                               constraints)
    data = IntervalInclusionData(variables, tuple(box), constraints, tree)
    system = SystemSpec(states=variables, parameters=(), dynamics=tuple(Polynomial.zero(variables) for _ in variables),
                        equilibrium=tuple(Fraction(0) for _ in variables))
    cert = Certificate(Claim("interval_inclusion", system, data), ())
    check = check_certificate(cert)
    if not check.valid:
        return InclusionResult(Verdict.INCONCLUSIVE, f"checker rejected the cover: {check.reason}", None, None,
                               leaves[0], constraints)
    return InclusionResult(Verdict.CERTIFIED, "", cert, None, leaves[0], constraints)


def bisect_box(constraints, root: dict, max_leaves: int, max_depth: int,
               corner_limit: int | None = None) -> tuple[SplitNode | dict, int]:
    """Branch and bound on the widest (relative) side of ``root`` until every leaf is proved or a point refutes.

    Parameters
    ----------
    constraints : sequence of Constraint
        Over the names of ``root`` (parsed from the safe grammar, as the checker reads them).
    root : dict
        Variable -> ``(lower, upper)`` rationals.
    max_leaves, max_depth : int
        The budget; past it the box's corners are tried as witnesses, then the search gives up.
    corner_limit : int or None
        Try the corners only for boxes of at most this many variables (None: always).

    Returns
    -------
    tree : SplitNode or dict
        The split tree (every leaf proved by interval evaluation: the certificate's cover), or
        ``{"point": ..., "violated": ...}`` (a rational point proved to violate a constraint), or
        ``{"undecided": True}``.
    leaves : int
        Proved leaves.
    """
    leaves = [0]

    def width(b, k):
        return (b[k][1] - b[k][0]) / max(abs(root[k][1] - root[k][0]), Fraction(1, 10**12))

    def split(b: dict, depth: int):
        if leaf_violation(constraints, b) is None:
            leaves[0] += 1
            return SplitNode()
        centre = {k: (lo + hi) / 2 for k, (lo, hi) in b.items()}
        bad = _violation(constraints, centre)
        if bad is not None:
            return {"point": centre, "violated": bad}
        if depth >= max_depth or leaves[0] >= max_leaves:
            if corner_limit is None or len(b) <= corner_limit:
                for corner in itertools.product(*[(lo, hi) for lo, hi in b.values()]):
                    point = dict(zip(b, corner, strict=True))
                    bad = _violation(constraints, point)
                    if bad is not None:
                        return {"point": point, "violated": bad}
            return {"undecided": True}
        name = max(b, key=lambda k: width(b, k))
        if b[name][1] <= b[name][0]:  # every side has zero width: nothing left to split
            return {"undecided": True}
        lo, hi = b[name]
        mid = (lo + hi) / 2
        low = split({**b, name: (lo, mid)}, depth + 1)
        if isinstance(low, dict):
            return low
        high = split({**b, name: (mid, hi)}, depth + 1)
        if isinstance(high, dict):
            return high
        return SplitNode(name, mid, low, high)

    return split(root, 0), leaves[0]


def _violation(constraints, point) -> str | None:
    try:
        return point_violation(constraints, point)
    except (ValueError, ZeroDivisionError, ArithmeticError):
        return None
    except Exception as exc:  # ClaimError (e.g. sqrt of a negative interval): not a proof of violation
        if type(exc).__name__ == "ClaimError":
            return None
        raise


def _random_witness(constraints, root: dict, options: InclusionOptions) -> dict | None:
    rng = random.Random(options.seed)
    grid = 10**6
    for _ in range(options.samples):
        point = {}
        for k, (lo, hi) in root.items():
            u = Fraction(rng.randrange(grid + 1), grid)
            point[k] = lo + (hi - lo) * u
        bad = _violation(constraints, point)
        if bad is not None:
            return {"point": point, "violated": bad}
    return None
