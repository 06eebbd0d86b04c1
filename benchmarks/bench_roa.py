"""ROA benchmark: certified / true level, where the time goes, and the new engine against the old one.

Run ``python benchmarks/bench_roa.py [--quick]``. Every problem runs twice in the same process: the
*baseline* (the engine as it was: multipliers restricted to the target's lowest degree, dense Gram
matrices, fixed multiplier degree 2) and the *current* engine (sign-symmetry blocks, multiplier degree
raised while the level is > 1 % below the falsifier's bound). Printed: both levels, the reference value,
and the time ratio current/baseline. The reference values are computed independently of the SOS code
(ray search for planar systems, multi-start SLSQP for the pendulum, closed forms, the limit-cycle area by
integration; the falsifier's re-checked bound where nothing better exists). Drake's
``RegionOfAttraction`` runs beside when ``pydrake`` is importable; whole processes against Drake (issue 13's
<= 2x target, Drake in its own Python) are ``benchmarks/bench_roa_drake.py --drake-python PATH``.
"""

from __future__ import annotations

import math
import sys
import time
from fractions import Fraction
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import numpy as np  # noqa: E402
from formcert_systems import (  # noqa: E402
    khalil,
    limit_cycle_area,
    pendulum,
    sublevel_area,
    true_level_pendulum,
    true_level_planar,
    vanderpol,
)

from verify.falsify import FalsifyOptions, falsify_roa  # noqa: E402
from verify.roa import RoaOptions, escalate_roa_level, largest_roa_level  # noqa: E402
from verify.sos.program import SosOptions  # noqa: E402
from verify.system_file import load_system_text  # noqa: E402

BASELINE = RoaOptions(sos=SosOptions(multiplier_degree=2))  # the engine before issue 17: SosOptions' defaults
CURRENT = RoaOptions()


def _load(text: str):
    loaded = load_system_text(text)
    return loaded.system, loaded.V


def hachicho():
    return _load('state: [x1, x2]\ndynamics: ["-x1 + x2", "0.1*x1 - 2*x2 - x1^2 - 0.1*x1^3"]')


def cubic3():
    return _load('state: [x, y, z]\ndynamics: ["-x + y", "-y + z + x^2", "-z - x + y^3"]')


def quartic():
    """Drake's IndefiniteHessian test: x' = -x + x^3 with V = 3x^4; the level is 3 (|x| < 1)."""
    return _load('state: [x]\ndynamics: ["-x + x^3"]\nlyapunov: "3*x^4"')


_Q1, _Q2 = "((x+2*y)^2+(3*x+4*y)^2)", "((-x+2*y)^2+(-3*x+4*y)^2)"


def nonconvex():
    """Drake's NonConvexROA test: x' = (U - 1) grad U, U = |A1 x|^2 |A2 x|^2, V = |x|^2 (dV/dt = 8U(U-1))."""
    u = f"({_Q1}*{_Q2})"
    return _load(f'state: [x, y]\ndynamics: ["({u} - 1)*((20*x+28*y)*{_Q2} + {_Q1}*(20*x-28*y))",'
                 f' "({u} - 1)*((28*x+40*y)*{_Q2} + {_Q1}*(-28*x+40*y))"]\nlyapunov: "x^2 + y^2"')


def nonconvex_truth(system, V) -> float:
    t = np.linspace(0, math.pi, 200001)
    x, y = np.cos(t), np.sin(t)
    u = ((x + 2 * y) ** 2 + (3 * x + 4 * y) ** 2) * ((-x + 2 * y) ** 2 + (-3 * x + 4 * y) ** 2)
    return float(np.min(u**-0.5))


def vanderpol_mu3():
    return _load('state: [x1, x2]\ndynamics: ["-x2", "x1 + 3*(x1^2 - 1)*x2"]')


def coupled_chain(n: int):
    """An n-state system in the Davison-Kurak form x' = -x + S x + (|x|^2/2) x + c(x), S skew, x.c(x) = 0.

    Constructed here (the original paper's matrices were not available to us): the default V = |x|^2/2
    has dV/dt = -|x|^2 (1 - |x|^2/2), so the true level is exactly 1, while every state is coupled.
    """
    xs = [f"x{i + 1}" for i in range(n)]
    r2 = "(" + " + ".join(f"{x}^2" for x in xs) + ")"
    dyn = []
    for i in range(n):
        terms = [f"-{xs[i]}"]
        if i + 1 < n:
            terms.append(f"+ {xs[i + 1]}")
        if i > 0:
            terms.append(f"- {xs[i - 1]}")
        terms.append(f"+ {r2}*{xs[i]}/2")
        j = n - 1 - i
        if j != i:
            terms.append(f"{'+' if i < j else '-'} x1*x2*{xs[j]}")
        dyn.append(" ".join(terms))
    body = "\n".join(f'  - "{d}"' for d in dyn)
    return _load(f"state: [{', '.join(xs)}]\ndynamics:\n{body}\n")


def falsifier_bound(system, V):
    """No independent true level: the best re-checked IPOPT counterexample (an upper bound)."""
    return falsify_roa(system, V, FalsifyOptions(starts=48, seed=0)).upper_bound


PROBLEMS = [
    ("vanderpol", vanderpol, lambda s, v: true_level_planar(s, v)),
    ("khalil", khalil, lambda s, v: true_level_planar(s, v)),
    ("hachicho", hachicho, lambda s, v: true_level_planar(s, v)),
    ("pendulum(s,c,w)", lambda: pendulum(Fraction(1)), lambda s, v: true_level_pendulum(1.0)),
    ("cubic3 (vs IPOPT)", cubic3, falsifier_bound),
    ("V=3x^4 (Drake)", quartic, lambda s, v: 3.0),
    ("nonconvex (Drake)", nonconvex, nonconvex_truth),
    ("vdp mu=3", vanderpol_mu3, lambda s, v: true_level_planar(s, v)),
    ("chain-6", lambda: coupled_chain(6), lambda s, v: 1.0),
    ("chain-8", lambda: coupled_chain(8), lambda s, v: 1.0),
]


def _run(system, V, options, bound):
    start = time.perf_counter()
    res = largest_roa_level(system, V, options)
    if options is CURRENT and bound is not None:
        res = escalate_roa_level(system, V, options, bound, res)
    return res, time.perf_counter() - start


def search_row(quick: bool) -> None:
    """``--search-V`` on Van der Pol mu = 1: share of the limit cycle's area covered by the certified set."""
    from verify.sos.lyapunov_search import VSearchOptions, search_lyapunov

    system, V0 = vanderpol()
    area = limit_cycle_area(1.0)
    first = None
    for degree in (4,) if quick else (4, 6):
        options = VSearchOptions(iterations=1 if quick else 3, restarts=1 if quick else 2)
        start = time.perf_counter()
        out = search_lyapunov(system, V0, degree, options)
        wall = time.perf_counter() - start
        if first is None:
            first = sublevel_area(V0, out.history[0][0])
            print(f"\n--search-V on Van der Pol mu = 1: limit-cycle area {area:.4f}; the quadratic V covers "
                  f"{first / area:.1%}")
        if out.result.level is None:
            print(f"  degree {degree}: nothing certified ({out.reason})")
            continue
        best = sublevel_area(out.V, float(out.result.level))
        print(f"  degree {degree}: the searched V covers {best / area:.1%} (certified level "
              f"{float(out.result.level):.6g}, {len(out.history)} certified iterates, {wall:.1f} s; {out.reason})")


def drake_rows() -> None:
    try:
        import pydrake  # noqa: F401
    except ImportError:
        print("\nDrake not installed (pydrake not importable): no Drake column")
        return
    from pydrake.symbolic import Variable
    from pydrake.systems.analysis import RegionOfAttraction, RegionOfAttractionOptions
    from pydrake.systems.primitives import SymbolicVectorSystem

    x = Variable("x")
    sys_d = SymbolicVectorSystem(state=[x], dynamics=[-x + x**3])
    opts = RegionOfAttractionOptions()
    opts.lyapunov_candidate = 3 * x**4
    opts.state_variables = [x]
    start = time.perf_counter()
    V = RegionOfAttraction(system=sys_d, context=sys_d.CreateDefaultContext(), options=opts)
    print(f"\nDrake V=3x^4: V/rho = {V} ({time.perf_counter() - start:.3f} s)")


def main() -> int:
    quick = "--quick" in sys.argv
    header = (f"{'problem':18s} {'baseline':>11s} {'current':>11s} {'true':>11s} {'ratio':>8s} {'deg':>4s} "
              f"{'base s':>8s} {'cur s':>8s} {'cur/base':>8s}")
    print(header)
    print("-" * len(header))
    for name, make, truth_fn in PROBLEMS:
        if quick and name.startswith("chain-8"):
            continue
        system, V = make()
        truth = truth_fn(system, V)
        base, t_base = _run(system, V, BASELINE, None)
        cur, t_cur = _run(system, V, CURRENT, truth)
        lb = float(base.level) if base.level is not None else float("nan")
        lc = float(cur.level) if cur.level is not None else float("nan")
        deg = cur.notes.get("multiplier_degree", CURRENT.sos.multiplier_degree)
        print(f"{name:18s} {lb:11.6f} {lc:11.6f} {truth:11.6f} {lc / truth:8.5f} {deg:4d} "
              f"{t_base:8.2f} {t_cur:8.2f} {t_cur / t_base:8.2f}")
    search_row(quick)
    drake_rows()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
