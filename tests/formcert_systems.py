"""Known-answer systems for the certificate tests, and independent 'true level' computations.

The true level of a fixed V is :math:`\\inf\\{V(x) : \\dot V(x) \\ge 0, x \\ne x^*\\}`, computed here
without any SOS machinery: along rays from the equilibrium the first zero crossing of
:math:`\\dot V` (bracketed on a fine grid, refined by brentq), minimised over directions (fine grid,
then a bounded scalar minimisation); for the pendulum by multi-start SLSQP.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from scipy.optimize import brentq, minimize, minimize_scalar

from proofs.certificate import AngleRecast, OriginalSystem, SystemSpec
from proofs.polynomial import Polynomial

F = Fraction


def vanderpol():
    """Reversed-time Van der Pol; V = x^T P x with A^T P + P A = -I."""
    v = ("x1", "x2")
    x, y = (Polynomial.variable(v, n) for n in v)
    system = SystemSpec(v, (), (-y, x + (x * x - 1) * y), (F(0), F(0)))
    return system, x * x * F(3, 2) - x * y + y * y


def khalil():
    """x1' = -x1 + 2 x1^2 x2, x2' = -x2 (Khalil; Vannelli and Vidyasagar), V = (x1^2 + x2^2)/2."""
    v = ("x1", "x2")
    x, y = (Polynomial.variable(v, n) for n in v)
    system = SystemSpec(v, (), (-x + x * x * y * 2, -y), (F(0), F(0)))
    return system, (x * x + y * y).scale(F(1, 2))


def pendulum(b: Fraction = Fraction(1)):  # noqa: B008
    """Damped pendulum in (s, c, w); V = 3(1 - c) + s w + w^2 (lifted Lyapunov-equation V for b = 1)."""
    v = ("s", "c", "w")
    s, c, w = (Polynomial.variable(v, n) for n in v)
    system = SystemSpec(v, (), (c * w, -(s * w), -s - w.scale(b)), (F(0), F(1), F(0)),
                        angles=(AngleRecast("theta", "s", "c"),),
                        original=OriginalSystem(("theta", "w"), ("w", f"-sin(theta) - {b}*w")))
    return system, (1 - c).scale(3) + s * w + w * w


def true_level_planar(system: SystemSpec, V: Polynomial, radius: float = 8.0) -> float:
    vdot = V.lie_derivative(system.dynamics, system.states)

    def fv(p):
        return float(V.evaluate_generic(p))

    def fvd(p):
        return float(vdot.evaluate_generic(p))

    def first_crossing(t: float) -> float:
        d = np.array([math.cos(t), math.sin(t)])
        rs = np.linspace(1e-3, radius, 4000)
        values = vdot.evaluate_generic([rs * d[0], rs * d[1]], float)
        hits = np.nonzero(np.asarray(values) >= 0)[0]
        if hits.size == 0:
            return math.inf
        k = int(hits[0])
        root = brentq(lambda q: fvd(q * d), rs[k - 1], rs[k], xtol=1e-14)
        return fv(root * d)

    thetas = np.linspace(0, 2 * math.pi, 720, endpoint=False)
    values = [first_crossing(t) for t in thetas]
    i = int(np.argmin(values))
    refined = minimize_scalar(first_crossing, bounds=(thetas[i] - 0.01, thetas[i] + 0.01), method="bounded",
                              options={"xatol": 1e-12})
    return float(min(refined.fun, min(values)))


def true_level_pendulum(b: float = 1.0) -> float:
    def V(z):
        th, w = z
        return 3 * (1 - math.cos(th)) + math.sin(th) * w + w * w

    def vdot(z):
        th, w = z
        s, c = math.sin(th), math.cos(th)
        wd = -s - b * w
        return 3 * s * w + (c * w * w + s * wd) + 2 * w * wd  # d/dt of 3(1-c) + s w + w^2

    def away(z):  # distance from the equilibrium set (2 pi k, 0)
        return 2 * (1 - math.cos(z[0])) + z[1] ** 2 - 0.01

    best = math.inf
    rng = np.random.default_rng(1)
    for _ in range(60):
        z0 = rng.uniform([-2 * math.pi, -4], [2 * math.pi, 4])
        res = minimize(V, z0, method="SLSQP", constraints=[{"type": "ineq", "fun": vdot},
                                                           {"type": "ineq", "fun": away}],
                       options={"maxiter": 500, "ftol": 1e-12})
        if vdot(res.x) >= -1e-9 and away(res.x) >= 0:
            best = min(best, float(res.fun))
    return best
