"""ROA benchmark: certified / true level, and where the time goes (build, solve, exact check).

Run ``python benchmarks/bench_roa.py``. The true levels are computed independently of the SOS code
(ray search for planar systems, multi-start SLSQP for the pendulum; see tests/formcert_systems.py).
"""

from __future__ import annotations

import sys
import time
from fractions import Fraction
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from formcert_systems import (  # noqa: E402
    khalil,
    pendulum,
    true_level_pendulum,
    true_level_planar,
    vanderpol,
)

from verify.roa import RoaOptions, largest_roa_level  # noqa: E402
from verify.solvers import SolverOptions  # noqa: E402
from verify.system_file import load_system_text  # noqa: E402


def hachicho():
    loaded = load_system_text('state: [x1, x2]\ndynamics: ["-x1 + x2", "0.1*x1 - 2*x2 - x1^2 - 0.1*x1^3"]')
    return loaded.system, loaded.V


def cubic3():
    loaded = load_system_text('state: [x, y, z]\ndynamics: ["-x + y", "-y + z + x^2", "-z - x + y^3"]')
    return loaded.system, loaded.V


def falsifier_bound(system, V):
    """No independent true level for this one: the best re-checked IPOPT counterexample (an upper bound)."""
    from verify.falsify import FalsifyOptions, falsify_roa

    return falsify_roa(system, V, FalsifyOptions(starts=48, seed=0)).upper_bound


PROBLEMS = [
    ("vanderpol", vanderpol, lambda s, v: true_level_planar(s, v)),
    ("khalil", khalil, lambda s, v: true_level_planar(s, v)),
    ("hachicho", hachicho, lambda s, v: true_level_planar(s, v)),
    ("pendulum(s,c,w)", lambda: pendulum(Fraction(1)), lambda s, v: true_level_pendulum(1.0)),
    ("cubic3 (vs IPOPT)", cubic3, falsifier_bound),
]


def main() -> int:
    header = f"{'problem':18s} {'solver':8s} {'certified':>11s} {'true':>11s} {'ratio':>8s} " \
             f"{'build s':>8s} {'solve s':>8s} {'check s':>8s} {'total s':>8s} {'outside':>8s}"
    print(header)
    print("-" * len(header))
    for name, make, truth_fn in PROBLEMS:
        system, V = make()
        truth = truth_fn(system, V)
        for solver in ("clarabel", "scs"):
            start = time.perf_counter()
            res = largest_roa_level(system, V, RoaOptions(solver=SolverOptions(solver=solver)))
            wall = time.perf_counter() - start
            t = res.timings
            level = float(res.level) if res.level is not None else float("nan")
            outside = (wall - t.solve) / wall if wall else float("nan")
            print(f"{name:18s} {solver:8s} {level:11.6f} {truth:11.6f} {level / truth:8.5f} "
                  f"{t.build:8.3f} {t.solve:8.3f} {t.check:8.3f} {wall:8.3f} {outside:8.1%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
