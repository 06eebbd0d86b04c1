"""Exact polynomial recast of a mode's closed loop for the SOS stage.

Every angle variable :math:`a` (``e_theta``, ``e_psi``, auxiliary bearings, ``gamma0``) becomes a pair
:math:`(s_a, c_a) = (\\sin a, \\cos a)` with :math:`s_a^2 + c_a^2 = 1`; sines and cosines of sums are
expanded exactly (constant angles such as :math:`\\psi^d = 5\\pi/6` give exact algebraic numbers), and
for an angle state :math:`\\dot s_a = c_a \\dot a`, :math:`\\dot c_a = -s_a \\dot a`. An angle that also
appears polynomially (``e_psi`` in :math:`\\dot e_\\psi = -k_2 e_\\psi`) keeps its raw state beside the
pair. Denominators :math:`D` are cleared by auxiliary variables :math:`r = 1/D` (equality
:math:`r D - 1 = 0`) and kept as sign conditions (:math:`D > 0` on the component of the nominal point,
e.g. :math:`l > 0`, :math:`\\sin(\\gamma_{jk} - \\gamma_{ik}) \\ne 0`). Leaders' inputs are bounded
parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import sympy as sp

from .derivation import V_REF, W_REF, ModeClosedLoop
from .formation import Formation
from .kinematics import real

__all__ = ["PolynomialSystem", "recast_mode", "recast_follower", "recast_system", "original_to_recast",
           "recast_residual", "nominal_point"]


@dataclass(frozen=True)
class PolynomialSystem:
    """A polynomial ODE equivalent to a trigonometric one on the manifold ``equalities = 0``.

    Attributes
    ----------
    states
        Polynomial state variables (raw non-angle states, kept raw angles, then ``s_a, c_a`` pairs).
    params
        Parameters (leader/reference inputs, ``s, c`` of angle parameters).
    dynamics
        ``d(state)/dt`` as sympy polynomials in ``states``, ``params`` and the ``auxiliaries``.
    equalities
        Polynomials equal to zero on the recast manifold: ``s^2 + c^2 - 1`` and ``r D - 1``.
    positivity_conditions
        Polynomials ``D`` that must be positive where the original dynamics are defined (oriented so
        that they are positive at the nominal point); ``nonzero_conditions`` lists the ones whose sign
        could not be oriented.
    angle_map
        ``((angle, s, c), ...)``.
    auxiliaries
        ``((r, D), ...)``: ``r = 1/D``.
    param_bounds
        ``((param, low, high), ...)`` for the bounded inputs.
    original_states, original_dynamics
        The trig system this recast came from (for checks).
    """

    states: tuple[sp.Symbol, ...]
    params: tuple[sp.Symbol, ...]
    dynamics: tuple[sp.Expr, ...]
    equalities: tuple[sp.Expr, ...]
    positivity_conditions: tuple[sp.Expr, ...]
    angle_map: tuple[tuple[sp.Symbol, sp.Symbol, sp.Symbol], ...]
    auxiliaries: tuple[tuple[sp.Symbol, sp.Expr], ...] = ()
    nonzero_conditions: tuple[sp.Expr, ...] = ()
    param_bounds: tuple[tuple[sp.Symbol, float, float], ...] = ()
    original_states: tuple[sp.Symbol, ...] = ()
    original_params: tuple[sp.Symbol, ...] = ()
    original_dynamics: tuple[sp.Expr, ...] = ()

    @property
    def variables(self) -> tuple[sp.Symbol, ...]:
        return (*self.states, *self.params, *(r for r, _ in self.auxiliaries))

    def is_polynomial(self) -> bool:
        gens = self.variables
        return all(sp.sympify(e).is_polynomial(*gens) for e in (*self.dynamics, *self.equalities))


def _is_angle(sym: sp.Symbol) -> bool:
    return str(sym).startswith(("e_theta", "e_psi", "psi_", "gamma0"))


def recast_system(states, dynamics, params=(), angle_states=None, angle_params=None,
                  nominal: dict | None = None, param_bounds=()) -> PolynomialSystem:
    """Recast ``d(states)/dt = dynamics`` (trig, rational) into a :class:`PolynomialSystem`.

    Parameters
    ----------
    angle_states, angle_params
        Which states/params are angles (default: by name, ``e_theta*``, ``e_psi*``, ``psi_*``, ``gamma0*``).
    nominal
        A point (original variables) where every denominator is non-zero; orients the positivity
        conditions.
    """
    states, params = tuple(states), tuple(params)
    angle_states = tuple(s for s in states if _is_angle(s)) if angle_states is None else tuple(angle_states)
    angle_params = tuple(p for p in params if _is_angle(p)) if angle_params is None else tuple(angle_params)
    pairs = {a: (real(f"s_{a}"), real(f"c_{a}")) for a in (*angle_states, *angle_params)}
    trig_subs = {}
    for a, (s, c) in pairs.items():
        trig_subs[sp.sin(a)], trig_subs[sp.cos(a)] = s, c

    def to_poly_rational(expr):
        e = sp.expand_trig(sp.expand(sp.sympify(expr), trig=False))
        return sp.expand(e).xreplace(trig_subs) if e.has(sp.sin, sp.cos) else e

    converted = [to_poly_rational(e) for e in dynamics]
    for e in converted:
        # trig of constants (sin(7 pi/18) for psi^d = 200 deg) are exact coefficients; of variables, errors
        bad = {t for t in e.atoms(sp.sin, sp.cos, sp.tan) if t.free_symbols}
        if bad:
            raise ValueError(f"trigonometric terms left after the recast: {sorted(map(str, bad))[:3]}")
    # raw angles still present (polynomially) stay as states
    keep_raw = [a for a in angle_states if any(e.has(a) for e in converted)]
    rate = dict(zip(states, converted, strict=True))
    poly_states = [s for s in states if s not in angle_states] + keep_raw
    new_dyn = [rate[s] for s in poly_states]
    for a in angle_states:
        s, c = pairs[a]
        poly_states += [s, c]
        new_dyn += [c * rate[a], -s * rate[a]]
    poly_params = [p for p in params if p not in angle_params]
    for a in angle_params:
        poly_params += list(pairs[a])
    equalities = [s**2 + c**2 - 1 for s, c in pairs.values()]
    # clear denominators with auxiliary inverses
    nominal_recast = original_to_recast(nominal, pairs) if nominal else None
    aux: dict[sp.Expr, sp.Symbol] = {}
    positivity, nonzero = [], []
    final = []
    for e in new_dyn:
        # denominators structurally: every base of a negative integer power becomes an inverse variable
        e = sp.expand(e)
        replace = {}
        for pw in e.atoms(sp.Pow):
            base, ex = pw.args
            if not (ex.is_Integer and ex < 0) or not base.free_symbols:
                continue
            const, factors = sp.factor_list(sp.expand(base))
            value = sp.Integer(1) / const ** (-ex)
            for fac, mult in factors:
                if not fac.free_symbols:
                    value = value / fac ** (mult * -ex)
                    continue
                key = sp.expand(fac)
                if -key in aux:  # keep one orientation of each factor
                    key, value = -key, value * (-1) ** (mult * -ex)
                if key not in aux:
                    r = real(f"r{len(aux)}")
                    aux[key] = r
                    equalities.append(sp.expand(r * key - 1))
                    sign = _sign_at(key, nominal_recast)
                    if sign > 0:
                        positivity.append(key)
                    elif sign < 0:
                        positivity.append(sp.expand(-key))
                    else:
                        nonzero.append(key)
                value = value * aux[key] ** (mult * -ex)
            replace[pw] = value
        final.append(sp.expand(e.xreplace(replace)) if replace else e)
    return PolynomialSystem(
        tuple(poly_states), tuple(poly_params), tuple(final), tuple(equalities), tuple(positivity),
        tuple((a, *pairs[a]) for a in pairs), tuple((r, d) for d, r in aux.items()), tuple(nonzero),
        tuple(param_bounds), states, params, tuple(sp.sympify(e) for e in dynamics),
    )


def _sign_at(expr, point) -> int:
    if not point:
        return 0
    try:
        val = float(expr.xreplace(point))
    except (TypeError, ValueError):
        return 0
    return 0 if abs(val) < 1e-12 or math.isnan(val) else (1 if val > 0 else -1)


def original_to_recast(point: dict, pairs: dict) -> dict:
    """Values of the recast variables (``s_a = sin a`` etc., raw ones unchanged) at an original point."""
    out = dict(point)
    for a, (s, c) in pairs.items():
        if a in point:
            out[s], out[c] = sp.sin(point[a]), sp.cos(point[a])
    return out


def nominal_point(formation: Formation | None, loop: ModeClosedLoop) -> dict:
    """The nominal point of a mode: errors zero, auxiliary bearings at the desired shape, ``v_ref = V_min``,
    ``omega_ref = 0`` (an equilibrium of the closed loop when the reference goes straight)."""
    point = {s: sp.Integer(0) for s in loop.states}
    if formation is not None:
        shape = formation.desired_shape(loop.mode)
        for f in loop.followers:
            for aux in f.auxiliary:
                leader = str(aux).split("_")[1]
                if leader in shape and f.robot in shape:
                    cx, cy = shape[f.robot]
                    lx, ly = shape[leader]
                    d = formation.robot(f.robot).d
                    point[aux] = sp.Float(math.atan2(cy - ly, cx + d - lx))
                else:
                    point[aux] = sp.Float(0.3)
        point[V_REF] = sp.Float(formation.assumptions.V_min)
    else:
        point[V_REF] = sp.Float(0.5)
    point[W_REF] = sp.Integer(0)
    for p in loop.params:
        point[p] = sp.Float(0.3)
    return point


def recast_mode(loop: ModeClosedLoop, formation: Formation | None = None) -> PolynomialSystem:
    """The whole cascaded mode: reference inputs ``v_ref, omega_ref`` are the bounded parameters."""
    bounds = ()
    if formation is not None:
        a = formation.assumptions
        bounds = ((V_REF, a.V_min, a.V_max), (W_REF, -a.W_max, a.W_max))
    return recast_system(loop.states, loop.dynamics, (V_REF, W_REF, *loop.params),
                         nominal=nominal_point(formation, loop), param_bounds=bounds)


def recast_follower(loop: ModeClosedLoop, robot: str, formation: Formation | None = None) -> PolynomialSystem:
    """One follower's subsystem; its leaders' inputs ``v_i, omega_i`` (and headings) are parameters.

    The leaders' orientation errors that enter an SSC's geometry stay as angle parameters.
    """
    fl = loop.follower(robot)
    inputs = [s for pair in fl.leader_inputs for s in pair]
    others = set()
    for e in fl.rates:
        others |= e.free_symbols
    extra = sorted(others - set(fl.states) - set(inputs) - set(fl.params), key=str)
    params = (*inputs, *fl.params, *extra)
    bounds = []
    if formation is not None:
        a = formation.assumptions
        for leader, (v, w) in zip(fl.leaders, fl.leader_inputs, strict=True):
            r = formation.robot(leader)
            vmax = r.v_max if r.v_max is not None else a.V_max
            wmax = r.w_max if r.w_max is not None else a.W_max
            if leader == formation.reference.robot:
                vmin, vmax, wmax = a.V_min, a.V_max, a.W_max
            else:
                vmin = -vmax
            bounds += [(v, vmin, vmax), (w, -wmax, wmax)]
    nominal = nominal_point(formation, loop)
    for p in params:
        nominal.setdefault(p, sp.Float(0.4) if str(p).startswith("v_") else sp.Integer(0))
    return recast_system(fl.states, fl.rates, params, nominal=nominal, param_bounds=tuple(bounds))


def recast_residual(system: PolynomialSystem, samples: int = 20, seed: int = 0, scale: float = 0.5) -> float:
    """Largest relative mismatch between the recast and the original dynamics at random points.

    Original states are drawn in ``[-scale, scale]`` (angles in ``[-pi, pi]``), parameters in
    ``[0.2, 0.6]``; the recast variables are evaluated from them (``s = sin a``, ``c = cos a``,
    ``r = 1/D``) and every recast rate is compared with the chain rule applied to the original ones.
    """
    import random

    import numpy as np

    if not system.states:
        return 0.0
    rng = random.Random(seed)
    pairs = {a: (s, c) for a, s, c in system.angle_map}
    orig_vars = (*system.original_states, *system.original_params)
    f_orig = sp.lambdify(orig_vars, list(system.original_dynamics), "numpy", cse=True)
    f_new = sp.lambdify(system.variables, list(system.dynamics), "numpy", cse=True)
    dens = [sp.lambdify([*system.states, *system.params], d, "numpy") for _, d in system.auxiliaries]
    rate_index = {s: i for i, s in enumerate(system.original_states)}
    worst = 0.0
    for _ in range(samples):
        point = {}
        for v in system.original_states:
            point[v] = rng.uniform(-math.pi, math.pi) if v in pairs else rng.uniform(-scale, scale)
        for v in system.original_params:
            point[v] = rng.uniform(-math.pi, math.pi) if v in pairs else rng.uniform(0.2, 0.6)
        orig = np.asarray(f_orig(*(point[v] for v in orig_vars)), dtype=float)
        values = dict(point)
        for a, (s, c) in pairs.items():
            values[s], values[c] = math.sin(point[a]), math.cos(point[a])
        base = [values[v] for v in (*system.states, *system.params)]
        for (r, _), den in zip(system.auxiliaries, dens, strict=True):
            values[r] = 1.0 / float(den(*base))
        new = np.asarray(f_new(*(values[v] for v in system.variables)), dtype=float)
        expected = []
        for s in system.states:
            hit = next(((a, k) for a, (ss, cc) in pairs.items() for k, x in ((0, ss), (1, cc)) if x == s), None)
            if hit is None:
                expected.append(orig[rate_index[s]])
            else:
                a, k = hit
                rate = orig[rate_index[a]]
                expected.append(math.cos(point[a]) * rate if k == 0 else -math.sin(point[a]) * rate)
        expected = np.asarray(expected)
        worst = max(worst, float(np.max(np.abs(new - expected) / (1.0 + np.abs(expected)))))
    return worst
