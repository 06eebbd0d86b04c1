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
from scipy.integrate import solve_ivp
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


def limit_cycle_area(mu: float = 1.0) -> float:
    """Area inside the Van der Pol limit cycle (forward time), one period by event detection."""

    def field(_t, z):
        return [z[1], mu * (1 - z[0] ** 2) * z[1] - z[0]]

    z0 = solve_ivp(field, (0, 100), [2.0, 0.0], rtol=1e-10, atol=1e-12).y[:, -1]

    def crossing(_t, z):
        return z[1]

    crossing.direction = -1
    sol = solve_ivp(field, (0, 50), z0, rtol=1e-11, atol=1e-12, events=crossing, dense_output=True)
    t0, t1 = sol.t_events[0][:2]
    x, y = sol.sol(np.linspace(t0, t1, 200001))
    return 0.5 * abs(float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1])))


def sublevel_area(V: Polynomial, level: float, half_width: float = 3.5, points: int = 1401) -> float:
    """Area of :math:`\\{V \\le \\gamma\\}` inside the square :math:`|x_1|, |x_2| \\le` ``half_width`` (grid count)."""
    xs = np.linspace(-half_width, half_width, points)
    X, Y = np.meshgrid(xs, xs)
    inside = np.asarray(V.evaluate_generic([X.ravel(), Y.ravel()], float)) <= level
    return float(np.sum(inside)) * (xs[1] - xs[0]) ** 2
