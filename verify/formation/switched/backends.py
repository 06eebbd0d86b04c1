"""Arithmetic backends: one geometry code path evaluated in floats, CasADi symbols, intervals or duals.

The follower geometry (:mod:`.geometry`) is written against a backend ``B`` with ``sin``, ``cos``,
``sqrt``, ``atan2`` and ``const`` (exact rational -> backend number):

* :class:`FloatBackend` -- plain floats (spot checks);
* :class:`CasadiBackend` -- CasADi SX symbols (the multi-start search of :mod:`.candidate18`);
* :class:`IntervalBackend` -- ``mpmath.iv`` intervals (every sign that decides a verdict);
* :class:`DualIntervalBackend` over :class:`Dual` -- forward-mode derivatives over intervals
  (rigorous Jacobians at the desired point).

:func:`interval_precision` sets the interval precision (``IV_PREC`` bits) for a block;
:func:`rational_mid` and :func:`radius_bound` turn an interval into exact rationals.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from fractions import Fraction

import mpmath

__all__ = ["IV_PREC", "FloatBackend", "CasadiBackend", "IntervalBackend", "Dual", "DualIntervalBackend",
           "interval_precision", "mpf_fraction", "rational_mid", "radius_bound"]

IV_PREC = 200  # bits of the interval re-evaluations


@contextmanager
def interval_precision(bits: int = IV_PREC) -> Iterator[None]:
    """``mpmath.iv`` (and the mpf context) at ``bits`` bits inside the block; restored on exit."""
    with mpmath.workprec(bits):
        old = mpmath.iv.prec
        mpmath.iv.prec = bits
        try:
            yield
        finally:
            mpmath.iv.prec = old


class FloatBackend:
    sin, cos, sqrt, atan2 = math.sin, math.cos, math.sqrt, math.atan2

    @staticmethod
    def const(x: Fraction):
        return float(x)


class CasadiBackend:
    """CasADi SX arithmetic; ``module`` is :mod:`casadi` itself (symbols, ``nlpsol``)."""

    def __init__(self):
        import casadi as ca  # lazy: casadi is heavy and only the candidate (18) search uses it

        self.module = ca
        self.sin, self.cos, self.sqrt, self.atan2 = ca.sin, ca.cos, ca.sqrt, ca.atan2

    @staticmethod
    def const(x: Fraction):
        return float(x)


class IntervalBackend:
    iv = mpmath.iv
    sin, cos, sqrt, atan2 = mpmath.iv.sin, mpmath.iv.cos, mpmath.iv.sqrt, mpmath.iv.atan2

    @staticmethod
    def const(x: Fraction):
        x = Fraction(x)
        return mpmath.iv.mpf(x.numerator) / x.denominator


class Dual:
    """Forward-mode derivative over interval values (for rigorous Jacobians)."""

    __slots__ = ("val", "grad")

    def __init__(self, val, grad):
        self.val, self.grad = val, tuple(grad)

    @staticmethod
    def _lift(x, n):
        return x if isinstance(x, Dual) else Dual(x, (0,) * n)

    def __add__(self, o):
        o = self._lift(o, len(self.grad))
        return Dual(self.val + o.val, (a + b for a, b in zip(self.grad, o.grad, strict=True)))

    __radd__ = __add__

    def __neg__(self):
        return Dual(-self.val, (-a for a in self.grad))

    def __sub__(self, o):
        return self + (-self._lift(o, len(self.grad)))

    def __rsub__(self, o):
        return self._lift(o, len(self.grad)) - self

    def __mul__(self, o):
        o = self._lift(o, len(self.grad))
        return Dual(self.val * o.val, (self.val * b + o.val * a for a, b in zip(self.grad, o.grad, strict=True)))

    __rmul__ = __mul__

    def __truediv__(self, o):
        o = self._lift(o, len(self.grad))
        q = self.val / o.val
        return Dual(q, ((a - q * b) / o.val for a, b in zip(self.grad, o.grad, strict=True)))

    def __rtruediv__(self, o):
        return self._lift(o, len(self.grad)) / self

    def __pow__(self, k):
        if not isinstance(k, int) or k < 0:
            raise ValueError("only non-negative integer powers")
        out = Dual(1, (0,) * len(self.grad)) if k == 0 else self
        for _ in range(k - 1):
            out = out * self
        return out


class DualIntervalBackend:
    iv = mpmath.iv

    @staticmethod
    def const(x: Fraction):
        return Dual(IntervalBackend.const(x), (0, 0, 0))  # Dual on the left of every operation

    @staticmethod
    def sin(x):
        if not isinstance(x, Dual):
            return mpmath.iv.sin(x)
        c = mpmath.iv.cos(x.val)
        return Dual(mpmath.iv.sin(x.val), (c * a for a in x.grad))

    @staticmethod
    def cos(x):
        if not isinstance(x, Dual):
            return mpmath.iv.cos(x)
        s = mpmath.iv.sin(x.val)
        return Dual(mpmath.iv.cos(x.val), (-s * a for a in x.grad))

    @staticmethod
    def sqrt(x):
        if not isinstance(x, Dual):
            return mpmath.iv.sqrt(x)
        r = mpmath.iv.sqrt(x.val)
        return Dual(r, (a / (2 * r) for a in x.grad))

    @staticmethod
    def atan2(y, x):
        if not isinstance(y, Dual) and not isinstance(x, Dual):
            return mpmath.iv.atan2(y, x)
        n = len((y if isinstance(y, Dual) else x).grad)
        y, x = Dual._lift(y, n), Dual._lift(x, n)
        r2 = x.val * x.val + y.val * y.val
        return Dual(mpmath.iv.atan2(y.val, x.val),
                     ((x.val * gy - y.val * gx) / r2 for gx, gy in zip(x.grad, y.grad, strict=True)))


def mpf_fraction(m) -> Fraction:
    sign, man, exp, _ = mpmath.mpf(m)._mpf_
    if not man:
        return Fraction(0)
    return (-1) ** sign * Fraction(int(man)) * (Fraction(2) ** int(exp))


def rational_mid(x) -> Fraction:
    if isinstance(x, int | Fraction):
        return Fraction(x)
    return mpf_fraction(x.mid)


def radius_bound(x) -> Fraction:
    """An upper bound of the interval's radius (rational)."""
    if isinstance(x, int | Fraction):
        return Fraction(1, 10**30)
    return mpf_fraction(x.delta) / 2 + Fraction(1, 10**30)
