"""Search V: the V-s alternation (bilinear search) that enlarges the certified region of attraction.

Each round, for the current certified V (level :math:`\\gamma`, multiplier :math:`\\sigma` of
:math:`\\dot V \\ge 0` read from its certificate, distance power :math:`m^k` from its claim):

1. **V step** (one :class:`~verify.sos.sos_program.SosProgram`): with :math:`\\sigma` and :math:`\\gamma` fixed
   the decrease identity is *linear* in V, so a new V of the requested degree is found with

   .. math::
       m^k(V - \\gamma) - \\sigma\\,\\nabla V\\cdot f - \\textstyle\\sum_b s_b\\, g_b - \\sum_h \\lambda_h h
       \\in \\Sigma, \\qquad V - \\epsilon\\,\\|x-x^*\\|^2 - \\sum_h \\mu_h h \\in \\Sigma,

   minimising the mean of V over sample points around the current set (a volume surrogate: a smaller
   V there puts more of them below :math:`\\gamma`);
2. **level step**: the rounded rational V is certified from scratch by
   :func:`verify.roa.largest_roa_level` (SDP, rounding, exact checker), which also gives the next
   :math:`\\sigma`.

The certified sublevel set's volume is estimated by sampling a fixed box; the V whose certified set is
largest is returned with its certificate. Only step 2 is trusted, and only through the checker.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
from scipy.optimize import minimize

from proofs.certificate import SystemSpec
from proofs.claims import box_hypotheses, equality_constraints, state_distance
from proofs.exact_psd import gram_polynomial
from proofs.polynomial import Monomial, Polynomial
from proofs.verdict import Verdict
from verify.roa import RoaOptions, RoaResult, escalate_roa_level, largest_roa_level
from verify.sos.program import SosOptions, choose_bases
from verify.sos.reductions import PsatzData
from verify.sos.sos_program import AffinePolynomial, SosProgram

__all__ = ["VSearchOptions", "VSearchResult", "search_lyapunov", "sublevel_volume"]


@dataclass(frozen=True)
class VSearchOptions:
    """Options of :func:`search_lyapunov`.

    Attributes
    ----------
    roa : RoaOptions
        Options of every level certification (multiplier degree, solver, tolerances).
    iterations : int
        Maximum number of V steps.
    samples : int
        Points for the volume estimate (and, inside the enlarged current set, for the V step's objective).
    sample_scale : float
        The V step averages V over the points with :math:`V_k \\le` ``sample_scale`` :math:`\\gamma_k`.
    box_scale : float
        The volume box is the initial set's bounding box times this.
    stall : float
        A candidate counts as growth when it enlarges the best certified volume by more than this fraction;
        the search stops after a round without growth.
    patience : int
        SOS V steps per round (each from the last accepted V, with its certified multiplier), while they grow.
    growth : float
        The V step's hinge points lie this fraction outside the current certified set's boundary.
    time_budget : float
        Seconds for the whole search (checked between rounds).
    """

    roa: RoaOptions = field(default_factory=lambda: RoaOptions(sos=SosOptions(
        multiplier_degree=2, low_degree_multipliers=False, single_program=True, sign_symmetry=True,
        cap_low_degree=True)))
    iterations: int = 3
    samples: int = 20000
    sample_scale: float = 3.0
    box_scale: float = 3.0
    stall: float = 1e-3
    # SOS V steps per round (with the certified multiplier fixed), kept while they grow the set: on Van der Pol
    # (mu = 1) six small steps (hinge points 1.5 % outside the set) take degree 6 from 79 % to 98 % of the basin
    patience: int = 6
    simulation_points: int = 20000
    simulation_time: float = 20.0
    simulation_steps: int = 1000
    shape_evaluations: int = 2000
    restarts: int = 2
    directions: int = 240
    radial_points: int = 120
    hinge_points: int = 720
    growth: float = 0.015
    time_budget: float = 300.0
    seed: int = 0


@dataclass(frozen=True)
class VSearchResult:
    """The best certified V, its level search result and the history (level, volume) of accepted rounds."""

    V: Polynomial
    result: RoaResult
    history: tuple[tuple[float, float], ...]
    box: tuple[tuple[float, float], ...]
    reason: str = ""


def _template(system: SystemSpec, degree: int) -> list[Polynomial]:
    """:math:`\\prod_i (x_i - x_i^*)^{\\alpha_i}`, :math:`2 \\le |\\alpha| \\le` degree (no constant or linear term)."""
    v = system.variables
    shifted = [Polynomial.variable(v, x) - e for x, e in zip(system.states, system.equilibrium, strict=True)]
    out = []
    for d in range(2, degree + 1):
        for combo in itertools.combinations_with_replacement(range(len(shifted)), d):
            p = Polynomial.constant(v, 1)
            for i in combo:
                p = p * shifted[i]
            out.append(p)
    return out


def _coordinates(system: SystemSpec, points: dict[str, np.ndarray]) -> list[np.ndarray]:
    """Values of every ring variable at sample points given in original coordinates (angles -> s, c)."""
    cols = dict(points)
    for a in system.angles:
        th = points[a.angle]
        cols[a.sin_name], cols[a.cos_name] = np.sin(th), np.cos(th)
    for p, (lo, hi) in zip(system.parameters, system.parameter_box, strict=True):
        cols[p] = np.full(len(next(iter(points.values()))), float(lo + hi) / 2)
    return [cols[name] for name in system.variables]


def _original_names(system: SystemSpec) -> list[str]:
    recast = {a.sin_name for a in system.angles} | {a.cos_name for a in system.angles}
    return [a.angle for a in system.angles] + [x for x in system.states if x not in recast]


def _extent(system: SystemSpec, V: Polynomial, level: float, name: str) -> float:
    """Largest |t| with V(x* + t e) <= level along ``name``'s axis (both signs), by bisection."""
    eq = dict(zip(system.states, system.equilibrium, strict=True))
    names = _original_names(system)
    best = 0.0
    for sign in (1.0, -1.0):
        lo, hi = 0.0, 1.0

        def value(t: float, sign: float = sign) -> float:
            pts = {n: np.array([float(eq.get(n, 0)) + (sign * t if n == name else 0.0)]) for n in names}
            return float(np.asarray(V.evaluate_generic(_coordinates(system, pts), float))[0])
        while value(hi) <= level and hi < 1e6:
            lo, hi = hi, hi * 2
        for _ in range(50):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if value(mid) <= level else (lo, mid)
        best = max(best, lo)
    return best


def _box(system: SystemSpec, V: Polynomial, level: float, scale: float) -> tuple[tuple[float, float], ...]:
    eq = dict(zip(system.states, system.equilibrium, strict=True))
    out = []
    for name in _original_names(system):
        if any(a.angle == name for a in system.angles):
            out.append((-math.pi, math.pi))
            continue
        r = scale * _extent(system, V, level, name)
        c = float(eq[name])
        out.append((c - r, c + r))
    return tuple(out)


def _samples(system: SystemSpec, box, count: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    pts = {n: rng.uniform(lo, hi, count) for n, (lo, hi) in zip(_original_names(system), box, strict=True)}
    return _coordinates(system, pts)


def sublevel_volume(V: Polynomial, level: float, points: list[np.ndarray], box) -> float:
    """Monte Carlo volume of :math:`\\{V \\le \\gamma\\}` inside the box (box volume times the fraction)."""
    inside = float(np.mean(np.asarray(V.evaluate_generic(points, float)) <= level))
    return inside * float(np.prod([hi - lo for lo, hi in box]))


def _shell_points(system: SystemSpec, V: Polynomial, level: float, count: int, growth: float,
                  seed: int) -> list[np.ndarray]:
    """Points :math:`x^* + (1+\\delta) r(u) u` just outside :math:`\\{V \\le \\gamma\\}` along ``count`` directions u
    (:math:`r(u)` the boundary radius, by vectorised bisection; angles are coordinates like the others)."""
    names = _original_names(system)
    eq = dict(zip(system.states, system.equilibrium, strict=True))
    centre = np.array([float(eq.get(n, 0)) for n in names])
    rng = np.random.default_rng(seed)
    if len(names) == 2:
        t = np.linspace(0, 2 * np.pi, count, endpoint=False)
        u = np.stack([np.cos(t), np.sin(t)], axis=1)
    else:
        u = rng.normal(size=(count, len(names)))
        u /= np.linalg.norm(u, axis=1, keepdims=True)

    def values(r: np.ndarray) -> np.ndarray:
        pts = centre + r[:, None] * u
        return np.asarray(V.evaluate_generic(_coordinates(system, dict(zip(names, pts.T, strict=True))), float))

    lo, hi = np.zeros(count), np.ones(count)
    for _ in range(40):  # grow until outside (V is coercive), then bisect
        inside = values(hi) <= level
        if not inside.any():
            break
        lo, hi = np.where(inside, hi, lo), np.where(inside, hi * 2, hi)
    for _ in range(40):
        mid = (lo + hi) / 2
        inside = values(mid) <= level
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    pts = centre + ((1 + growth) * lo)[:, None] * u
    return _coordinates(system, dict(zip(names, pts.T, strict=True)))


def _multiplier(res: RoaResult) -> Polynomial | None:
    ident = res.certificate.identity("decrease")
    term = next((t for t in ident.sos if t.multiplies == "Vdot_nonneg"), None)
    if term is None:
        return None
    return gram_polynomial(res.certificate.claim.system.variables, term.basis, term.gram)


def _support(polys) -> Polynomial:
    mons: set[Monomial] = set()
    for p in polys:
        mons |= {m for m, c in p.items() if c != 0}
    return Polynomial(polys[0].variables, {m: Fraction(1) for m in mons})


def _v_step(system: SystemSpec, res: RoaResult, template: list[Polynomial], weights: list[float],
            positivity: Fraction, options: VSearchOptions) -> Polynomial | None:
    sigma = _multiplier(res)
    if sigma is None:
        return None
    data = res.certificate.claim.data
    v = system.variables
    mk = state_distance(system, data.weights, data.exponents) ** data.power
    level = data.level
    ns = len(system.states)
    prog = SosProgram(v)
    V, cols = prog.new_free(template)
    lie = [b.lie_derivative(system.dynamics, system.states) for b in template]
    lie_v = AffinePolynomial.linear(v, cols, lie)
    eps = max(level * options.roa.epsilon_relative, Fraction(1, 10**12))
    decrease = V.times(mk) - AffinePolynomial.constant(mk.scale(level + eps)) - lie_v.times(sigma)
    hyps = box_hypotheses(system)
    eqs = equality_constraints(system)
    probe = _support([mk * b for b in template] + [sigma * p for p in lie] + [mk])
    bases = choose_bases(PsatzData("v_step", v, probe, mk, hyps, eqs, n_states=ns), options.roa.sos)
    prog.add_psatz(decrease, bases, hyps, eqs)
    # V >= eps (|x - x*|^2 + sum_i (x_i - x*_i)^degree): a coercive top form keeps the next level step well posed
    degree = max(b.degree() for b in template)
    m1 = state_distance(system)
    if degree > 2:
        m1 = m1 + state_distance(system, None, tuple(degree // 2 for _ in system.states))
    pos = V - AffinePolynomial.constant(m1.scale(positivity))
    probe_pos = _support(template + [m1])
    pos_bases = choose_bases(PsatzData("v_positive", v, probe_pos, m1, (), eqs, n_states=ns), options.roa.sos)
    prog.add_psatz(pos, pos_bases, (), eqs)
    # hinge objective: sum over the sample points of max(0, V(y) - level) -- points already inside cost nothing,
    # so lowering V inside the set (which adds no volume) is not rewarded
    objective = {}
    for row in weights:
        t = prog.new_scalar()
        prog.add_bounds(t, lower=0.0)
        coeffs = {j: float(a) for j, a in zip(cols, row, strict=True)}
        coeffs[t] = -1.0
        prog.add_linear_le(coeffs, float(level))
        objective[t] = 1.0
    prog.set_objective(objective, "minimize")
    out = prog.solve(options.roa.solver)
    if out.values is None:
        return None
    coeffs = out.dyadic(cols, 30)  # 1e-9 resolution
    total = Polynomial.zero(v)
    for c, b in zip(coeffs, template, strict=True):
        if c:
            total = total + b.scale(c)
    return total


def _radial_derivative(system: SystemSpec, p: Polynomial, points: list[np.ndarray]) -> np.ndarray:
    """:math:`\\sum_i (x_i - x_i^*)\\,\\partial p/\\partial x_i` in original coordinates at the points (for
    an angle, :math:`\\theta\\,\\partial_\\theta p`, :math:`\\partial_\\theta = c\\,\\partial_s - s\\,\\partial_c`)."""
    v = system.variables
    eq = dict(zip(system.states, system.equilibrium, strict=True))
    col = {name: np.asarray(points[k], dtype=float) for k, name in enumerate(v)}
    recast = {a.sin_name for a in system.angles} | {a.cos_name for a in system.angles}
    total = np.zeros_like(col[v[0]])
    for x in system.states:
        if x not in recast:
            total = total + (col[x] - float(eq[x])) * np.asarray(p.diff(x).evaluate_generic(points, float))
    for a in system.angles:
        s_, c_ = col[a.sin_name], col[a.cos_name]
        d_theta = (c_ * np.asarray(p.diff(a.sin_name).evaluate_generic(points, float))
                   - s_ * np.asarray(p.diff(a.cos_name).evaluate_generic(points, float)))
        total = total + np.arctan2(s_, c_) * d_theta
    return total


def _directions(n: int, count: int, seed: int) -> np.ndarray:
    if n == 1:
        return np.array([[1.0], [-1.0]])
    if n == 2:
        t = np.linspace(0, 2 * np.pi, count, endpoint=False)
        return np.stack([np.cos(t), np.sin(t)], axis=1)
    u = np.random.default_rng(seed).normal(size=(count, n))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


class _RayModel:
    """V and dV/dt along rays :math:`x^* + r u` for a V in the template's span (no angles).

    Template terms are homogeneous of degree :math:`|\\alpha_j|` in :math:`x - x^*`, so
    :math:`V(x^*+ru) = \\sum_j \\theta_j r^{|\\alpha_j|} B_j(x^*+u)`; dV/dt is tabulated on a radial grid (the
    worst case over the parameter box's vertices).
    """

    def __init__(self, system: SystemSpec, template: list[Polynomial], radius: float, options: VSearchOptions):
        n = len(system.states)
        self.u = _directions(n, options.directions, options.seed)
        self.r = np.linspace(radius / options.radial_points, radius, options.radial_points)
        eq = np.array([float(e) for e in system.equilibrium])
        self.degrees = np.array([b.degree() for b in template])
        corners = list(itertools.product(*[(float(lo), float(hi)) for lo, hi in system.parameter_box])) or [()]

        def at(points: np.ndarray, corner) -> list[np.ndarray]:
            cols = [points[..., k] for k in range(n)]
            cols += [np.full(points.shape[:-1], c) for c in corner]
            return cols

        unit = eq + self.u
        unit_vals = np.stack([np.asarray(b.evaluate_generic(at(unit, corners[0]), float), dtype=float)
                              for b in template], axis=1)
        powers = self.r[None, :, None] ** self.degrees[None, None, :]
        d, m = len(self.u), len(self.r)
        # (direction, radius) x term matrices: V, dV/dr and dV/dt (per parameter corner) are matrix products
        self.value = (unit_vals[:, None, :] * powers).reshape(d * m, -1)
        self.slope = (unit_vals[:, None, :] * powers * (self.degrees / self.r[:, None])[None]).reshape(d * m, -1)
        top = self.degrees == self.degrees.max()
        self.top = unit_vals[:, top]
        grid = eq + self.r[None, :, None] * self.u[:, None, :]  # (directions, radii, n)
        lies = [b.lie_derivative(system.dynamics, system.states) for b in template]
        self.lie = [np.stack([np.asarray(p.evaluate_generic(at(grid, c), float), dtype=float) for p in lies],
                             axis=2).reshape(d * m, -1) for c in corners]
        self.shape = (d, m)
        self.top_mask = top

    def evaluate(self, theta: np.ndarray) -> tuple[float, float]:
        """(estimated largest level, volume proxy mean r(u)^n) of V = theta . template; (0, 0) if V is
        not radially increasing (star-shaped sublevel sets, no critical point, proper)."""
        v = (self.value @ theta).reshape(self.shape)
        if np.any(self.slope @ theta <= 0) or np.any(self.top @ theta[self.top_mask] < 0):
            return 0.0, 0.0
        vd = np.max(np.stack([lie @ theta for lie in self.lie]), axis=0).reshape(self.shape)
        bad = vd >= 0
        first = np.where(bad.any(axis=1), bad.argmax(axis=1), -1)
        rows = np.nonzero(first >= 0)[0]
        if rows.size == 0:
            level = float(v.max())
        else:
            level = float(np.min(v[rows, first[rows]]))
        # r(u): V increases along each ray, so interpolate the crossing of the level
        inside = v <= level
        k = inside.sum(axis=1)
        k = np.clip(k, 1, len(self.r) - 1)
        idx = np.arange(len(self.u))
        v0, v1 = v[idx, k - 1], v[idx, k]
        frac = np.clip((level - v0) / np.where(v1 > v0, v1 - v0, 1.0), 0.0, 1.0)
        r_u = self.r[k - 1] + frac * (self.r[k] - self.r[k - 1])
        return level, float(np.mean(r_u ** self.u.shape[1]))


def _coordinates_in(V: Polynomial, template: list[Polynomial]) -> np.ndarray:
    """Coefficients of V in the template's span (least squares on the exact coefficients)."""
    mons = sorted({m for b in template for m, _ in b.items()} | {m for m, _ in V.items()})
    index = {m: k for k, m in enumerate(mons)}
    a = np.zeros((len(mons), len(template)))
    for j, b in enumerate(template):
        for m, c in b.items():
            a[index[m], j] = float(c)
    rhs = np.zeros(len(mons))
    for m, c in V.items():
        rhs[index[m]] = float(c)
    theta, *_ = np.linalg.lstsq(a, rhs, rcond=None)
    theta[np.abs(theta) < 1e-12 * max(1.0, float(np.max(np.abs(theta))))] = 0.0
    return theta


def _converging(system: SystemSpec, points: np.ndarray, options: VSearchOptions) -> np.ndarray:
    """Which sample points (original coordinates, no angles) the nominal flow brings to x*: vectorised RK4."""
    eq = np.array([float(e) for e in system.equilibrium])
    nominal = [float(lo + hi) / 2 for lo, hi in system.parameter_box]
    z = points.copy()
    dt = options.simulation_time / options.simulation_steps

    def field(y: np.ndarray) -> np.ndarray:
        cols = [y[:, k] for k in range(y.shape[1])] + [np.full(len(y), p) for p in nominal]
        return np.stack([np.asarray(f.evaluate_generic(cols, float), dtype=float) for f in system.dynamics], axis=1)

    with np.errstate(all="ignore"):
        for _ in range(options.simulation_steps):
            k1 = field(z)
            k2 = field(z + dt / 2 * k1)
            k3 = field(z + dt / 2 * k2)
            k4 = field(z + dt * k3)
            z = np.clip(z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), -1e6, 1e6)
    scale = float(np.max(np.abs(points - eq))) or 1.0
    return np.all(np.isfinite(z), axis=1) & (np.linalg.norm(z - eq, axis=1) < 1e-3 * scale)


def _zubov_fit(system: SystemSpec, template: list[Polynomial], box, options: VSearchOptions) -> np.ndarray | None:
    """Least-squares V with :math:`\\dot V \\approx -\\|x-x^*\\|^2` on sample points that converge (the Lyapunov
    equation's nonlinear analogue: its level sets follow the basin's shape). A start for the shape step only."""
    rng = np.random.default_rng(options.seed)
    pts = rng.uniform([lo for lo, _ in box], [hi for _, hi in box], size=(options.simulation_points, len(box)))
    pts = pts[_converging(system, pts, options)]
    if len(pts) < 4 * len(template):
        return None
    nominal = [float(lo + hi) / 2 for lo, hi in system.parameter_box]
    cols = [pts[:, k] for k in range(pts.shape[1])] + [np.full(len(pts), p) for p in nominal]
    lie = np.stack([np.asarray(b.lie_derivative(system.dynamics, system.states).evaluate_generic(cols, float),
                               dtype=float) for b in template], axis=1)
    eq = np.array([float(e) for e in system.equilibrium])
    theta, *_ = np.linalg.lstsq(lie, -np.sum((pts - eq) ** 2, axis=1), rcond=None)
    return theta


def _shape_step(system: SystemSpec, V: Polynomial, template: list[Polynomial], points: list[np.ndarray],
                options: VSearchOptions, model: _RayModel | None = None,
                start: np.ndarray | None = None) -> Polynomial | None:
    """Derivative-free V step: maximise an estimate of the volume of the largest sublevel set inside
    :math:`\\{\\dot V < 0\\}` (on rays from :math:`x^*` without angles, else on the point cloud). An estimate
    only -- the level step certifies the truth."""
    basis = np.stack([np.asarray(b.evaluate_generic(points, float)) for b in template], axis=1)
    theta0 = _coordinates_in(V, template)
    norm0 = float(np.linalg.norm(theta0))
    if model is not None:
        def volume(theta: np.ndarray) -> float:
            return model.evaluate(theta / (np.linalg.norm(theta) or 1.0) * norm0)[1]
    else:
        volume = _cloud_volume(system, template, points, basis, norm0, options)
    best_theta, best = theta0, volume(theta0)
    if start is not None and volume(start) > best:
        best_theta, best = start, volume(start)
    for restart in range(options.restarts):
        step = 0.1 * norm0 / (1 + restart)
        simplex = best_theta + np.vstack([np.zeros(len(theta0)), step * np.eye(len(theta0))])
        out = minimize(lambda t: -volume(t), best_theta, method="Nelder-Mead",
                       options={"maxfev": options.shape_evaluations, "xatol": 1e-7, "fatol": 0.0,
                                "initial_simplex": simplex})
        if -out.fun > best:
            best_theta, best = out.x, -out.fun
    if best <= volume(theta0):
        return None
    theta = best_theta / np.linalg.norm(best_theta) * norm0
    total = Polynomial.zero(system.variables)
    for c, b in zip(theta, template, strict=True):
        q = Fraction(round(float(c) * 2**30), 2**30)
        if q:
            total = total + b.scale(q)
    return total


def _cloud_volume(system, template, points, basis, norm0, options):
    """Point-cloud volume estimate (systems with angles): fraction of points below the smallest V among the
    points where dV/dt >= 0; V must be positive, radially increasing and proper on the cloud."""
    lie = np.stack([np.asarray(b.lie_derivative(system.dynamics, system.states).evaluate_generic(points, float))
                    for b in template], axis=1)
    eq = dict(zip(system.states, system.equilibrium, strict=True))
    dist = sum((np.asarray(points[system.variables.index(x)]) - float(eq[x])) ** 2 for x in system.states)
    far = dist > 1e-6 * float(np.max(dist))
    spheres = [_shell_points(system, state_distance(system), (f * float(np.sqrt(np.max(dist)))) ** 2, 400, 0.0,
                             options.seed) for f in (1.5, 3.0, 10.0, 100.0)]
    top = np.vstack([np.stack([np.asarray(b.evaluate_generic(sp, float)) for b in template], axis=1)
                     for sp in spheres])
    radial = np.stack([_radial_derivative(system, b, points) for b in template], axis=1)

    def volume(theta: np.ndarray) -> float:
        theta = theta / (np.linalg.norm(theta) or 1.0) * norm0
        v = basis @ theta
        if np.any(v[far] <= 1e-9 * dist[far]) or np.any(top @ theta <= 0) or np.any((radial @ theta)[far] <= 0):
            return 0.0
        bad = (lie @ theta >= 0) & far
        level = float(np.min(v[bad])) if np.any(bad) else float(np.max(v))
        return float(np.mean(v < level))

    return volume


def _cloud_upper_bound(system: SystemSpec, V: Polynomial, points: list[np.ndarray]) -> float | None:
    """Smallest V among cloud points with dV/dt >= 0 off x*: an upper bound on every certifiable level."""
    v = np.asarray(V.evaluate_generic(points, float))
    vd = np.asarray(V.lie_derivative(system.dynamics, system.states).evaluate_generic(points, float))
    bad = (vd >= 0) & (v > 1e-9 * float(np.max(v)))
    return float(np.min(v[bad])) if np.any(bad) else None


def _certify(system: SystemSpec, V: Polynomial, points, options: VSearchOptions) -> RoaResult:
    res = largest_roa_level(system, V, options.roa)
    bound = _cloud_upper_bound(system, V, points)
    if bound is not None:
        res = escalate_roa_level(system, V, options.roa, bound, res)
    return res


def search_lyapunov(system: SystemSpec, V0: Polynomial, degree: int,
                    options: VSearchOptions = VSearchOptions()) -> VSearchResult:  # noqa: B008
    """Alternate V steps and certified level steps from ``V0``; return the V with the largest certified set.

    A round is a sampled shape step (:func:`_shape_step`) followed by SOS V steps with the certified
    multiplier (:func:`_v_step`) while they grow the set; every candidate is certified from scratch
    (multiplier degree raised while the level is more than 1 % below the cloud's upper bound). Every V in
    the history was certified by the exact checker; ``result`` holds the certificate of the returned ``V``.
    """
    start = time.perf_counter()
    best = largest_roa_level(system, V0, options.roa)
    if best.verdict is not Verdict.CERTIFIED:
        return VSearchResult(V0, best, (), (), f"the initial V is not certified: {best.reason}")
    box = _box(system, V0, float(best.level), options.box_scale)
    points = _samples(system, box, options.samples, options.seed)
    best_v, best_vol = V0, sublevel_volume(V0, float(best.level), points, box)
    history = [(float(best.level), best_vol)]
    template = _template(system, degree)
    positivity = Fraction(1, 10**6)
    model = None
    if not system.angles:
        radius = float(np.sqrt(sum((hi - lo) ** 2 for lo, hi in box))) / 2
        model = _RayModel(system, template, radius, options)
    reason = "iterations spent"
    first = True

    def accept(candidate: Polynomial | None) -> bool:
        nonlocal best, best_v, best_vol
        if candidate is None or time.perf_counter() - start > options.time_budget:
            return False
        res = _certify(system, candidate, points, options)
        if res.verdict is not Verdict.CERTIFIED:
            return False
        vol = sublevel_volume(candidate, float(res.level), points, box)
        history.append((float(res.level), vol))
        if vol <= best_vol * (1 + options.stall):
            return False
        best, best_v, best_vol = res, candidate, vol
        return True

    for _ in range(options.iterations):
        if time.perf_counter() - start > options.time_budget:
            reason = "time budget spent"
            break
        start_theta = _zubov_fit(system, template, box, options) if model is not None and first else None
        first = False
        grew = accept(_shape_step(system, best_v, template, points, options, model, start_theta))
        for _ in range(options.patience):
            shell = _shell_points(system, best_v, float(best.level), options.hinge_points, options.growth,
                                  options.seed)
            weights = np.stack([np.asarray(b.evaluate_generic(shell, float)) for b in template], axis=1)
            if not accept(_v_step(system, best, template, weights, positivity, options)):
                break
            grew = True
        if not grew:
            reason = "volume stalled"
            break
    return VSearchResult(best_v, best, tuple(history), box, reason)
