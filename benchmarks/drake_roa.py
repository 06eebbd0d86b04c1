"""Drake's side of ``bench_roa_drake.py``: one region-of-attraction problem per process, run by a Python that
has ``pydrake`` (never by formcert's own; formcert does not depend on Drake).

Usage: ``DRAKE_PYTHON benchmarks/drake_roa.py SYSTEM``, SYSTEM one of ``parrilo``, ``vanderpol``, ``cubic3``,
``pendulum``. Prints one line ``level <rho> seconds <in-process CPU s>``.

What is computed (the same question ``verify roa`` answers on the same system and the same V):

* parrilo, vanderpol, cubic3: :func:`pydrake.systems.analysis.RegionOfAttraction` with its default options
  (V given for parrilo, ``x^2 + y^2``; otherwise Drake's default ``x' S x``, ``A' S + S A = -I``, which is
  formcert's default V). Drake solves one SDP, ``max rho`` s.t. ``(V - rho) (x'x)^d - lambda Vdot`` is SOS,
  ``lambda`` a free polynomial of Vdot's degree (plus one SOS program checking a given V, as Drake does).
* pendulum: RegionOfAttraction cannot take it (the recast state (s, c, w) has a zero linearisation eigenvalue
  and no s^2 + c^2 = 1), so the same program is written with Drake's ``MathematicalProgram``: Drake's
  formulation plus a free multiplier of ``s^2 + c^2 - 1``, V = 3(1 - c) + s w + w^2 (formcert's
  ``pendulum_nominal``), solved by the same ``Solve`` (Drake's default choice of solver).
"""

from __future__ import annotations

import sys
import time

START = time.process_time()

from pydrake.solvers import MathematicalProgram, Solve  # noqa: E402
from pydrake.symbolic import Polynomial, Variable, Variables  # noqa: E402
from pydrake.systems.analysis import RegionOfAttraction, RegionOfAttractionOptions  # noqa: E402
from pydrake.systems.primitives import SymbolicVectorSystem  # noqa: E402


def _roa(state, dynamics, V) -> float:
    """RegionOfAttraction for a given V (Drake first checks V SOS, then solves its level program)."""
    system = SymbolicVectorSystem(state=state, dynamics=dynamics)
    options = RegionOfAttractionOptions()
    options.lyapunov_candidate = V
    options.state_variables = state
    scaled = RegionOfAttraction(system=system, context=system.CreateDefaultContext(), options=options)
    # Drake returns V / rho: rho = V(e) / (V/rho)(e) at e = (1, 0, ...)
    env = {state[0]: 1.0}
    for v in state[1:]:
        env[v] = 0.0
    return float(V.Evaluate(env) / scaled.Evaluate(env))


def _roa_default(state, dynamics) -> float:
    """Drake's default V (Lyapunov equation); the level in V's own scale, read back from V/rho."""
    import numpy as np
    from pydrake.symbolic import Jacobian

    system = SymbolicVectorSystem(state=state, dynamics=dynamics)
    scaled = RegionOfAttraction(system=system, context=system.CreateDefaultContext(),
                                options=RegionOfAttractionOptions())
    # the same V, rebuilt: A' P + P A = -I at the origin (what Drake solved internally)
    from pydrake.math import RealContinuousLyapunovEquation
    from pydrake.symbolic import Evaluate

    zero = {v: 0.0 for v in state}
    A = Evaluate(Jacobian(np.array(dynamics), np.array(state)), zero)
    P = RealContinuousLyapunovEquation(A, np.eye(len(state)))
    xs = list(scaled.GetVariables())  # Drake's own state variables (it does not reuse ours)
    order = sorted(xs, key=lambda v: v.get_name())
    env = {v: (1.0 if i == 0 else 0.0) for i, v in enumerate(order)}
    return float(P[0, 0] / scaled.Evaluate(env))


def _pendulum() -> float:
    prog = MathematicalProgram()
    s, c, w = (prog.NewIndeterminates(1, n)[0] for n in ("s", "c", "w"))
    x = [s, c, w]
    cb = c - 1  # relative coordinate of c at the equilibrium (0, 1, 0)
    V = Polynomial(3 * (1 - c) + s * w + w * w, Variables(x))
    f = [c * w, -s * w, -s - w]
    Vdot = Polynomial(sum(V.ToExpression().Differentiate(v) * fv for v, fv in zip(x, f, strict=True)),
                      Variables(x))
    lam_degree = Vdot.TotalDegree()
    lam = prog.NewFreePolynomial(Variables(x), lam_degree)
    d = (lam_degree + Vdot.TotalDegree() - V.TotalDegree()) // 2
    mu = prog.NewFreePolynomial(Variables(x), 2 * d + V.TotalDegree() - 2)
    rho = prog.NewContinuousVariables(1, "rho")[0]
    dist = Polynomial(s * s + cb * cb + w * w, Variables(x))
    unit = Polynomial(s * s + c * c - 1, Variables(x))
    prog.AddSosConstraint((V - Polynomial(rho)) * dist**d - lam * Vdot + mu * unit)
    prog.AddCost(-rho)
    result = Solve(prog)
    if not result.is_success():
        raise SystemExit(f"pendulum: {result.get_solution_result()}")
    return float(result.GetSolution(rho))


def main() -> int:
    name = sys.argv[1]
    if name == "parrilo":
        x, y = Variable("x"), Variable("y")
        level = _roa([x, y], [-x + y, 0.1 * x - 2 * y - x * x - 0.1 * x**3], x * x + y * y)
    elif name == "vanderpol":
        x1, x2 = Variable("x1"), Variable("x2")
        level = _roa_default([x1, x2], [-x2, x1 + (x1 * x1 - 1) * x2])
    elif name == "cubic3":
        x, y, z = Variable("x"), Variable("y"), Variable("z")
        level = _roa_default([x, y, z], [-x + y, -y + z + x * x, -z - x + y**3])
    elif name == "pendulum":
        level = _pendulum()
    else:
        raise SystemExit(f"unknown system {name!r}")
    print(f"level {level:.9g} seconds {time.process_time() - START:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
