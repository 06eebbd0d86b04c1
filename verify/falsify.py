"""Counterexample search with CasADi + IPOPT (multi-start, seeded).

Solves :math:`\\min V(x)` subject to :math:`\\dot V(x, p) \\ge \\delta`, :math:`\\|x - x^*\\|^2 \\ge r^2`,
:math:`p` in its box, from many random starts. Any feasible point is an upper bound on every
certifiable ``roa`` level and becomes a :class:`proofs.verdict.Witness`, re-checked exactly (or with
interval arithmetic for angles) by :func:`proofs.verdict.check_witness` before it is reported.
Angles are optimised in the original coordinates (:math:`s = \\sin\\theta, c = \\cos\\theta`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from proofs.certificate import Claim, SystemSpec
from proofs.claims import LevelClaimData
from proofs.polynomial import Polynomial
from proofs.verdict import Witness, WitnessCheck, check_witness

__all__ = ["FalsifyOptions", "FalsifyResult", "falsify_roa"]


@dataclass(frozen=True)
class FalsifyOptions:
    starts: int = 24
    seed: int = 0
    radius: float = 3.0
    min_distance: float = 1e-2
    vdot_margin: float = 1e-7
    max_iterations: int = 200


@dataclass(frozen=True)
class FalsifyResult:
    """Best (smallest-V) re-checked witness, if any; ``upper_bound`` = its V value."""

    upper_bound: float | None
    witness: Witness | None
    witness_check: WitnessCheck | None
    feasible_points: int
    seconds: float
    seed: int


def _original_coordinates(system: SystemSpec) -> list[str]:
    by_sin = {a.sin_name: a for a in system.angles}
    by_cos = {a.cos_name for a in system.angles}
    names = []
    for x in system.states:
        if x in by_sin:
            names.append(by_sin[x].angle)
        elif x not in by_cos:
            names.append(x)
    return names


def falsify_roa(system: SystemSpec, V: Polynomial, options: FalsifyOptions = FalsifyOptions()) -> FalsifyResult:
    import casadi as ca

    start = time.perf_counter()
    rng = np.random.default_rng(options.seed)
    coords = _original_coordinates(system)
    z = ca.SX.sym("z", len(coords) + len(system.parameters))
    values: dict[str, object] = {}
    for k, name in enumerate(coords):
        angle = next((a for a in system.angles if a.angle == name), None)
        if angle is None:
            values[name] = z[k]
        else:
            values[angle.sin_name] = ca.sin(z[k])
            values[angle.cos_name] = ca.cos(z[k])
    for k, p in enumerate(system.parameters):
        values[p] = z[len(coords) + k]
    order = [values[v] for v in system.variables]
    vdot = V.lie_derivative(system.dynamics, system.states)
    v_expr = V.evaluate_generic(order, float)
    vd_expr = vdot.evaluate_generic(order, float)
    eq = dict(zip(system.states, system.equilibrium, strict=True))
    dist = 0
    for k, name in enumerate(coords):
        angle = next((a for a in system.angles if a.angle == name), None)
        centre = 0.0 if angle is not None else float(eq[name])
        dist = dist + (z[k] - centre) ** 2
    g = ca.vertcat(vd_expr, dist)
    nlp = {"x": z, "f": v_expr, "g": g}
    solver = ca.nlpsol("falsify", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": 0,
                                                    "ipopt.max_iter": options.max_iterations, "ipopt.sb": "yes"})
    lbx = [-ca.inf] * len(coords) + [float(lo) for lo, _ in system.parameter_box]
    ubx = [ca.inf] * len(coords) + [float(hi) for _, hi in system.parameter_box]
    for k, name in enumerate(coords):
        if any(a.angle == name for a in system.angles):
            lbx[k], ubx[k] = -2 * math.pi, 2 * math.pi  # the saddle at pi stays interior
    lbg = [options.vdot_margin, options.min_distance**2]
    ubg = [ca.inf, ca.inf]
    best: tuple[float, Witness, WitnessCheck] | None = None
    feasible = 0
    for _ in range(options.starts):
        x0 = list(rng.uniform(-options.radius, options.radius, len(coords)))
        for k, name in enumerate(coords):
            if name in eq:
                x0[k] += float(eq[name])
        x0 += [float(rng.uniform(float(lo), float(hi))) for lo, hi in system.parameter_box]
        try:
            sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        except RuntimeError:
            continue
        point = [float(v) for v in np.asarray(sol["x"]).ravel()]
        rational = tuple((n, Fraction(v).limit_denominator(10**9)) for n, v in
                         zip(coords + list(system.parameters), point, strict=True))
        vals = _float_values(system, dict(rational))
        v_val = float(V.evaluate_generic(vals, float))
        level = Fraction(v_val * (1 + 1e-9) + 1e-12).limit_denominator(10**9)
        witness = Witness(rational, level, "roa")
        claim = Claim("roa", system, LevelClaimData(V, max(level, Fraction(1, 10**9))))
        check = check_witness(witness, claim)
        if not check.valid:
            continue
        feasible += 1
        if best is None or check.V_upper < best[0]:
            best = (check.V_upper, witness, check)
    seconds = time.perf_counter() - start
    if best is None:
        return FalsifyResult(None, None, None, 0, seconds, options.seed)
    return FalsifyResult(best[0], best[1], best[2], feasible, seconds, options.seed)


def _float_values(system: SystemSpec, point: dict[str, Fraction]) -> list[float]:
    vals: dict[str, float] = {}
    for a in system.angles:
        vals[a.sin_name] = math.sin(float(point[a.angle]))
        vals[a.cos_name] = math.cos(float(point[a.angle]))
    for x in system.states:
        if x not in vals:
            vals[x] = float(point[x])
    for p in system.parameters:
        vals[p] = float(point[p])
    return [vals[v] for v in system.variables]
