"""Leader-following geometry on any arithmetic backend: unit vectors, edges, the derived laws lambdified.

A backend ``B`` has ``sin``, ``cos``, ``sqrt``, ``atan2`` and ``const`` (exact rational -> backend number);
:mod:`verify.formation.switched.backends` has the float, CasADi, interval and dual ones. The control laws are
the ones *derived* in :mod:`hybrid.kinematics` (:func:`derived_law`), so a kind's backend velocity
(:meth:`verify.formation.kinds.base.LeaderFollowingLaw.velocity`) evaluates its own law, not a copy of it.
This module sits below the kind certifiers and the switched analysis, which both build on it.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import sympy as sp

__all__ = ["unit_vector", "controlled_point", "edge_geometry", "derived_law"]


def unit_vector(B, a):
    """``(cos a, sin a)`` on backend ``B``."""
    return B.cos(a), B.sin(a)


def controlled_point(B, pose, d):
    """The point ``d`` ahead of the centre of ``pose = (x, y, theta)`` (the follower's camera)."""
    c, s = unit_vector(B, pose[2])
    return pose[0] + d * c, pose[1] + d * s


def edge_geometry(B, pose_i, point_k):
    """``(l, rx, ry, cos psi, sin psi)`` of the follower point seen from the leader centre."""
    rx, ry = point_k[0] - pose_i[0], point_k[1] - pose_i[1]
    l = B.sqrt(rx * rx + ry * ry)
    c, s = unit_vector(B, pose_i[2])
    return l, rx, ry, (rx * c + ry * s) / l, (-rx * s + ry * c) / l


@cache
def _symbols_and_law(linearization: Callable) -> tuple[tuple[str, ...], sp.Expr, sp.Expr]:
    lin = linearization()
    syms = sorted(lin.v.free_symbols | lin.w.free_symbols, key=str)
    return tuple(str(s) for s in syms), lin.v, lin.w


_LAMBDIFIED: dict[tuple[Callable, str], tuple[tuple[str, ...], Callable]] = {}


def derived_law(linearization: Callable, B) -> Callable:
    """The law ``(v, w)`` of ``linearization()`` (an :class:`hybrid.kinematics.IOLinearization` factory, e.g.
    :func:`hybrid.kinematics.sbc_linearization`) as a function of keyword symbols, evaluated on backend ``B``."""
    key = (linearization, type(B).__name__ if not isinstance(B, type) else B.__name__)
    if key not in _LAMBDIFIED:
        names, v, w = _symbols_and_law(linearization)
        ns = {"sin": B.sin, "cos": B.cos}
        _LAMBDIFIED[key] = (names, sp.lambdify([sp.Symbol(n, real=True) for n in names], [v, w], modules=[ns]))
    names, fn = _LAMBDIFIED[key]

    def call(**kw):
        return fn(*(kw[n] for n in names))

    return call
