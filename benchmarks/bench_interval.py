"""Interval branch and bound: the compiled binary64 evaluator against a direct ``mpmath.iv`` walk, same process.

The workload is what ``check-composition`` and the run claim decide by interval inclusion: the prepares
relations of ``examples/three_robots_certified.yaml`` between its certified regions (taken as numbers from
``tests/formcert_regions.py``, so no controller is certified here) and the whole run claim's transition and
separation steps. The *baseline* is the evaluator as it was: the sympy tree walked at every leaf in
``mpmath.iv`` (53-bit ends, directed rounding), rationals converted at every occurrence. The *current* one is
:mod:`proofs.interval` (each expression compiled once into closures over :mod:`proofs.interval_arith`). Both
must give the same verdicts. Prints the times and the ratio; no assertions on time.

Run: ``.venv/bin/python benchmarks/bench_interval.py``.
"""

from __future__ import annotations

import sys
import time
from fractions import Fraction
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import mpmath  # noqa: E402
import sympy as sp  # noqa: E402
from formcert_regions import three_robot_results  # noqa: E402

import verify.inclusion as inclusion  # noqa: E402
import verify.run_claim as run_claim  # noqa: E402
import verify.transitions as transitions  # noqa: E402
from hybrid.config import load_config  # noqa: E402
from proofs.exceptions import ClaimError  # noqa: E402
from verify.formation.prepares import decide_prepares  # noqa: E402

CONFIG = ROOT / "examples" / "three_robots_certified.yaml"
iv = mpmath.iv


def _q(x) -> mpmath.iv.mpf:
    num, den = (x.numerator, x.denominator) if isinstance(x, Fraction) else (int(x.p), int(x.q))
    return iv.mpf(num) / iv.mpf(den)


def _walk(e, box):
    """The baseline: the evaluator before proofs/interval_arith.py (one sympy walk per evaluation)."""
    if isinstance(e, sp.Symbol):
        lo, hi = box[str(e)]
        return iv.mpf([_q(lo).a, _q(hi).b])
    if isinstance(e, sp.Rational):
        return _q(e)
    if e is sp.pi:
        return iv.pi
    if isinstance(e, sp.Add | sp.Mul):
        total = _walk(e.args[0], box)
        for a in e.args[1:]:
            total = total + _walk(a, box) if isinstance(e, sp.Add) else total * _walk(a, box)
        return total
    if isinstance(e, sp.Pow):
        base = _walk(e.base, box)
        if e.exp == sp.Rational(1, 2):
            if base.a < 0:
                raise ClaimError("sqrt of a possibly negative interval")
            return iv.sqrt(base)
        if e.exp == sp.Rational(-1, 2):
            if base.a <= 0:
                raise ClaimError("1/sqrt of a possibly nonpositive interval")
            return 1 / iv.sqrt(base)
        n = int(e.exp)
        if n >= 0:
            return base**n
        if base.a <= 0 <= base.b:
            raise ClaimError("division by an interval containing 0")
        return 1 / base ** (-n)
    return (iv.sin if isinstance(e, sp.sin) else iv.cos)(_walk(e.args[0], box))


def _inside(value, c) -> bool:
    if c.lower is not None and not (value.a > _q(c.lower).b if c.strict else value.a >= _q(c.lower).b):
        return False
    return c.upper is None or (value.b < _q(c.upper).a if c.strict else value.b <= _q(c.upper).a)


def baseline_leaf_violation(constraints, box):
    for c in constraints:
        try:
            value = _walk(c.expr, box)
        except (ClaimError, ZeroDivisionError, ValueError) as exc:
            return f"{c.name}: {exc}"
        if not _inside(value, c):
            return f"{c.name}: not inside"
    return None


def baseline_point_violation(constraints, point):
    box = {k: (v, v) for k, v in point.items()}
    for c in constraints:
        value = _walk(c.expr, box)
        below = c.lower is not None and (value.b <= _q(c.lower).a if c.strict else value.b < _q(c.lower).a)
        above = c.upper is not None and (value.a >= _q(c.upper).b if c.strict else value.a > _q(c.upper).b)
        if below or above:
            return f"{c.name}: violated"
    return None


def workload() -> list[str]:
    formation, results = load_config(CONFIG), three_robot_results()
    verdicts = []
    for source, target in (("SB13", "S13S23"), ("SB23", "S13S23"), ("S13S23", "SB13"), ("SB13", "SB23")):
        verdicts.append(decide_prepares(formation, "R3", source, target, results).verdict.name)
    paths = {"R3": {"SB13": ("SB13", "S13S23"), "SB23": ("SB23", "S13S23"), "S13S23": ("S13S23",), "NAV3": None,
                    "AVOID3": None}}
    prepares = tuple(decide_prepares(formation, "R3", a, "S13S23", results) for a in ("SB13", "SB23"))
    run = run_claim.decide_run(formation, results, prepares, paths)
    verdicts += [run.verdict.name] + [s.verdict.name for s in run.steps]
    return verdicts


def _timed(patch: dict) -> tuple[float, list[str]]:
    saved = {(m, n): getattr(m, n) for m, n in patch}
    for (m, n), f in patch.items():
        setattr(m, n, f)
    try:
        start = time.process_time()
        verdicts = workload()
        return time.process_time() - start, verdicts
    finally:
        for (m, n), f in saved.items():
            setattr(m, n, f)


def main() -> None:
    workload()  # warm the imports, the symbolic poses and the compiled expressions' cache misses alike
    old = {(inclusion, "leaf_violation"): baseline_leaf_violation, (inclusion, "point_violation"):
           baseline_point_violation, (transitions, "leaf_violation"): baseline_leaf_violation,
           (transitions, "point_violation"): baseline_point_violation,
           (run_claim, "leaf_violation"): baseline_leaf_violation}
    base, v0 = _timed(old)
    new, v1 = _timed({})
    print(f"{len(v1)} interval decisions (prepares and the run claim of {CONFIG.name})")
    if v0 != v1:
        print("verdicts differ:", [(i, a, b) for i, (a, b) in enumerate(zip(v0, v1, strict=True)) if a != b])
    print(f"baseline (mpmath.iv, sympy walk per leaf): {base:8.2f} s CPU")
    print(f"compiled binary64 intervals:               {new:8.2f} s CPU")
    print(f"ratio baseline / current: {base / new:.1f}x")


if __name__ == "__main__":
    main()
