r"""Outward-rounded interval arithmetic on binary64 endpoints: the arithmetic of the trusted interval checks.

An interval is a pair ``(lo, hi)`` of Python floats with :math:`lo \le x \le hi` for every real ``x``
it stands for. Every operation returns an interval that contains the exact result of the operation
on every pair of points of its operands:

- ``+``, ``*``, ``1/x`` and ``sqrt`` are correctly rounded in IEEE 754 binary64 (round to nearest), so
  the exact result lies within half an ulp of the float result; each lower end is moved one float
  down and each upper end one float up (:func:`math.nextafter`), which contains it (also on overflow
  to infinity and in the subnormal range).
- Integer powers are repeated correctly rounded products of the ends' magnitudes, rounded outward at
  every step, with the sign cases of an even power (``[0, max]`` when the interval contains 0).
- ``sin`` and ``cos`` evaluate the ends with Arb's rigorous ball arithmetic (:mod:`flint`), and add
  the extreme value ``+-1`` whenever an extremum :math:`\pm\pi/2 + 2k\pi` (resp. :math:`k\pi`) may lie
  inside the interval (decided on Arb enclosures of the extremum, so an undecided case includes it).
- A NaN (``inf - inf``, ``0 * inf``) widens the result to the whole line, never narrows it.

Comparisons of an interval end with a rational (:class:`fractions.Fraction`) are exact in Python.

Why not :mod:`mpmath.iv`: the same enclosures (binary64 ends, outward rounding) at about 20x the
speed, which is what the branch and bound of the inclusion claims pays per leaf. Why not Arb balls
throughout: a midpoint-radius ball of a wide interval loses the sign information that ``x**2`` and
``sqrt`` need (``[0.1, 0.3]**2`` as a ball reaches below 0).
"""

from __future__ import annotations

import math
from fractions import Fraction

from flint import arb

__all__ = ["Interval", "from_rational", "hull", "add", "mul", "inverse", "sqrt", "power", "sin", "cos",
           "PI", "WHOLE"]

Interval = tuple[float, float]

_INF = math.inf
WHOLE: Interval = (-_INF, _INF)


def _down(x: float) -> float:
    return math.nextafter(x, -_INF)


def _up(x: float) -> float:
    return math.nextafter(x, _INF)


def _float_near(q: Fraction) -> float:
    try:
        return q.numerator / q.denominator  # int / int is correctly rounded in Python
    except OverflowError:
        return _INF if q > 0 else -_INF


def from_rational(q: Fraction) -> Interval:
    """The tightest float interval around the rational ``q`` (a point when ``q`` is a float)."""
    f = _float_near(q)
    if not math.isfinite(f):  # beyond the largest float: (max, inf) or (-inf, -max)
        return (_down(f), _up(f))
    exact = Fraction(f)
    if exact == q:
        return (f, f)
    return (f, _up(f)) if exact < q else (_down(f), f)


def hull(lo: Fraction, hi: Fraction) -> Interval:
    """A float interval containing the rational interval ``[lo, hi]``."""
    return (from_rational(lo)[0], from_rational(hi)[1])


def _checked(lo: float, hi: float) -> Interval:
    if math.isnan(lo) or math.isnan(hi):
        return WHOLE
    return (lo, hi)


def add(a: Interval, b: Interval) -> Interval:
    return _checked(_down(a[0] + b[0]), _up(a[1] + b[1]))


def mul(a: Interval, b: Interval) -> Interval:
    p = (a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1])
    if any(math.isnan(x) for x in p):
        return WHOLE
    return (_down(min(p)), _up(max(p)))


def inverse(a: Interval) -> Interval:
    """``1/x`` on an interval that does not contain 0 (the caller checks)."""
    if a[0] <= 0 <= a[1]:
        raise ZeroDivisionError("interval contains 0")
    return _checked(_down(1.0 / a[1]), _up(1.0 / a[0]))


def sqrt(a: Interval) -> Interval:
    """``sqrt`` on an interval of nonnegative numbers (the caller checks ``lo >= 0``)."""
    if a[0] < 0:
        raise ValueError("sqrt of a negative interval")
    return (max(0.0, _down(math.sqrt(a[0]))), _up(math.sqrt(a[1])))


def _pow_down(x: float, n: int) -> float:
    out = 1.0
    for _ in range(n):
        out = max(0.0, _down(out * x))
    return out


def _pow_up(x: float, n: int) -> float:
    out = 1.0
    for _ in range(n):
        out = _up(out * x)
    return out


def power(a: Interval, n: int) -> Interval:
    """``x**n`` for an integer ``n >= 0``."""
    if n < 0:
        raise ValueError("negative power: use inverse")
    if n == 0:
        return (1.0, 1.0)
    lo, hi = a
    if math.isnan(lo) or math.isnan(hi):
        return WHOLE
    if n % 2:  # odd: increasing
        low = _pow_down(lo, n) if lo >= 0 else -_pow_up(-lo, n)
        high = _pow_up(hi, n) if hi >= 0 else -_pow_down(-hi, n)
        return _checked(low, high)
    if lo >= 0:
        return (_pow_down(lo, n), _pow_up(hi, n))
    if hi <= 0:
        return (_pow_down(-hi, n), _pow_up(-lo, n))
    return (0.0, _pow_up(max(-lo, hi), n))


PI: Interval = (_down(math.pi), _up(math.pi))
_ARB_PI = arb.pi()


def _ball_ends(ball: arb) -> Interval:
    return (_down(float(ball.lower())), _up(float(ball.upper())))


def _may_contain(a: Interval, offset_halfpis: int, period_halfpis: int) -> bool:
    """Whether some ``offset*pi/2 + k*period*pi/2`` (k integer) may lie in ``a`` (Arb-decided, undecided -> yes)."""
    lo, hi = a
    step = period_halfpis * math.pi / 2
    k0 = math.floor((lo - offset_halfpis * math.pi / 2) / step)
    for k in range(k0 - 1, k0 + 3):
        c = _ARB_PI * (offset_halfpis + k * period_halfpis) / 2
        if not (c.upper() < arb(lo) or c.lower() > arb(hi)):  # exact points: both comparisons are decided
            return True
    return False


def _trig(a: Interval, fn: str, max_at: int, min_at: int) -> Interval:
    lo, hi = a
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo >= 6.0:
        return (-1.0, 1.0)
    ends = [_ball_ends(getattr(arb(x), fn)()) for x in (lo, hi)]
    low, high = min(e[0] for e in ends), max(e[1] for e in ends)
    if _may_contain(a, max_at, 4):
        high = 1.0
    if _may_contain(a, min_at, 4):
        low = -1.0
    return (max(-1.0, low), min(1.0, high))


def sin(a: Interval) -> Interval:
    """Maxima at pi/2 + 2k pi, minima at -pi/2 + 2k pi."""
    return _trig(a, "sin", 1, -1)


def cos(a: Interval) -> Interval:
    """Maxima at 2k pi, minima at pi + 2k pi."""
    return _trig(a, "cos", 0, 2)
