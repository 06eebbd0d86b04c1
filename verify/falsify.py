"""Counterexample search: rays sampled in numpy (:func:`sampled_roa_bound`, milliseconds) and CasADi + IPOPT
(:func:`falsify_roa`, multi-start, seeded).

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

__all__ = ["FalsifyOptions", "FalsifyResult", "falsify_roa", "SampleOptions", "sampled_roa_bound"]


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


@dataclass(frozen=True)
class SampleOptions:
    """Rays of :func:`sampled_roa_bound`: ``directions`` random unit directions (plus the axes; default 128 in
    the plane, doubling per state to 512), ``steps``
    points per ray out to ``reach`` times the radius where V would reach ``level`` were it quadratic, then
    ``rounds`` rounds of directions around the best one and a bisection of its crossing."""

    directions: int | None = None
    steps: int = 192
    reach: float = 3.0
    rounds: int = 3
    seed: int = 0
    min_distance: float = 1e-2
    max_parameter_vertices: int = 16


def _scales(system: SystemSpec, V: Polynomial, coords: list[str]) -> np.ndarray:
    """Per original coordinate, the length where V's curvature there gives V = 1 (1 for angles)."""
    point = dict(zip(system.states, system.equilibrium, strict=True)) | {
        p: (lo + hi) / 2 for p, (lo, hi) in zip(system.parameters, system.parameter_box, strict=True)}
    angles = {a.angle for a in system.angles}
    out = []
    for name in coords:
        if name in angles:
            out.append(1.0)
            continue
        curvature = float(V.diff(name).diff(name).evaluate(point)) / 2
        out.append(curvature**-0.5 if curvature > 0 else 1.0)
    return np.asarray(out)


def _parameter_samples(system: SystemSpec, limit: int) -> np.ndarray:
    """Parameter vectors: the box's vertices (the first ``limit``) and its centre."""
    box = [(float(lo), float(hi)) for lo, hi in system.parameter_box]
    rows = [[(lo + hi) / 2 for lo, hi in box]]
    for k in range(min(2 ** len(box), limit) if box else 0):
        rows.append([hi if (k >> i) & 1 else lo for i, (lo, hi) in enumerate(box)])
    return np.asarray(rows, dtype=float).reshape(len(rows), len(box))


def sampled_roa_bound(system: SystemSpec, V: Polynomial, level: float,
                      options: SampleOptions = SampleOptions()) -> FalsifyResult:  # noqa: B008
    """Upper bound on every certifiable ``roa`` level from points on rays through :math:`x^*`, re-checked.

    Along each ray the first point with :math:`\\dot V \\ge 0` (for some sampled parameter vector, at least
    ``min_distance`` from :math:`x^*`) is bisected towards the crossing; the smallest V over the rays, refined
    over nearby directions, becomes a :class:`~proofs.verdict.Witness` accepted by
    :func:`~proofs.verdict.check_witness` (exact rationals, or intervals for angles) before it is returned.
    Rays reach ``options.reach`` times the radius of :math:`\\{V \\le` ``level`` :math:`\\}` of V's quadratic
    part. A result without a witness says only that no such point was sampled.
    """
    start = time.perf_counter()
    rng = np.random.default_rng(options.seed)
    coords = _original_coordinates(system)
    n = len(coords)
    eq = dict(zip(system.states, system.equilibrium, strict=True))
    angle_of = {a.angle: a for a in system.angles}
    centre = np.asarray([0.0 if c in angle_of else float(eq[c]) for c in coords])
    scale = _scales(system, V, coords)
    params = _parameter_samples(system, options.max_parameter_vertices)
    vdot = V.lie_derivative(system.dynamics, system.states)
    radius = options.reach * max(level, 1e-12) ** 0.5

    def columns(points: np.ndarray, prow: np.ndarray) -> list[np.ndarray]:
        cols: dict[str, np.ndarray] = {}
        for k, name in enumerate(coords):
            if name in angle_of:
                cols[angle_of[name].sin_name] = np.sin(points[:, k])
                cols[angle_of[name].cos_name] = np.cos(points[:, k])
            else:
                cols[name] = points[:, k]
        for k, p in enumerate(system.parameters):
            cols[p] = np.full(points.shape[0], prow[k])
        return [cols[v] for v in system.variables]

    def evaluate(points: np.ndarray):
        """V and the largest dV/dt over the parameter samples (with the maximising sample's index)."""
        v_val = np.asarray(V.evaluate_generic(columns(points, params[0]), float), dtype=float)
        vd = np.stack([np.asarray(vdot.evaluate_generic(columns(points, row), float), dtype=float)
                       * np.ones(points.shape[0]) for row in params])
        return v_val * np.ones(points.shape[0]), vd.max(axis=0), vd.argmax(axis=0)

    def crossings(dirs: np.ndarray, r_lo: float, r_hi: float):
        """Per direction: (V at the first sampled point with dV/dt >= 0, its radius, the radius before)."""
        t = np.linspace(r_lo, r_hi, options.steps)
        pts = centre + (dirs[:, None, :] * t[None, :, None] * scale).reshape(-1, n)
        v_val, vd, _ = evaluate(pts)
        dist = np.sqrt(np.sum((pts - centre) ** 2, axis=1)).reshape(len(dirs), -1)
        hit = (vd.reshape(len(dirs), -1) >= 0) & (dist >= options.min_distance)
        first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
        vals = np.where(first >= 0, v_val.reshape(len(dirs), -1)[np.arange(len(dirs)), first], np.inf)
        return vals, np.where(first >= 0, t[np.maximum(first, 0)], np.inf), t[np.maximum(first - 1, 0)] * (first > 0)

    count = options.directions if options.directions is not None else min(512, 64 * 2 ** max(n - 1, 0))
    dirs = rng.normal(size=(count, n))
    dirs = np.vstack([dirs, np.eye(n), -np.eye(n)])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    vals, hi_r, lo_r = crossings(dirs, radius / options.steps, radius)
    best = int(np.argmin(vals))
    spread = 2.0 / max(count, 1) ** (1.0 / max(n - 1, 1)) if n > 1 else 0.0
    for _ in range(options.rounds if n > 1 and np.isfinite(vals[best]) else 0):
        near = dirs[best] + spread * rng.normal(size=(max(count // 4, 16), n))
        near /= np.linalg.norm(near, axis=1, keepdims=True)
        v2, h2, l2 = crossings(near, 0.5 * float(hi_r[best]), float(hi_r[best]))
        k = int(np.argmin(v2))
        if v2[k] < vals[best]:
            dirs, vals, hi_r, lo_r, best = near, v2, h2, l2, k
        spread /= 3
    if not np.isfinite(vals[best]):
        return FalsifyResult(None, None, None, 0, time.perf_counter() - start, options.seed)
    direction, lo, hi = dirs[best], float(lo_r[best]), float(hi_r[best])
    for _ in range(40):  # bisect the crossing: hi keeps dV/dt >= 0
        mid = (lo + hi) / 2
        _, vd, _ = evaluate((centre + direction * mid * scale)[None, :])
        lo, hi = (lo, mid) if vd[0] >= 0 and mid * np.linalg.norm(direction * scale) >= options.min_distance \
            else (mid, hi)
    found = None
    for r in (hi, hi * (1 + 1e-9), hi * (1 + 1e-6), hi * (1 + 1e-3)):
        x = centre + direction * r * scale
        _, _, which = evaluate(x[None, :])
        prow = params[int(which[0])]
        point = tuple((c, Fraction(float(v)).limit_denominator(10**12)) for c, v in zip(coords, x, strict=True))
        point += tuple((p, _in_box(Fraction(float(v)).limit_denominator(10**12), lo_p, hi_p))
                       for p, v, (lo_p, hi_p) in zip(system.parameters, prow, system.parameter_box, strict=True))
        v_val = float(V.evaluate_generic(_float_values(system, dict(point)), float))
        witness = Witness(point, Fraction(v_val * (1 + 1e-9) + 1e-12).limit_denominator(10**12), "roa")
        check = check_witness(witness, Claim("roa", system, LevelClaimData(V, max(witness.level, Fraction(1, 10**12)))))
        if check.valid:
            found = (check.V_upper, witness, check)
            break
    seconds = time.perf_counter() - start
    if found is None:
        return FalsifyResult(None, None, None, 0, seconds, options.seed)
    return FalsifyResult(found[0], found[1], found[2], 1, seconds, options.seed)


def _in_box(value: Fraction, lo: Fraction, hi: Fraction) -> Fraction:
    return min(max(value, lo), hi)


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
