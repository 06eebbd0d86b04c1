"""Exact rounding of floats to short rationals: the one home of "a short rational above / below x".

The search works in floating point; every number it hands to a certificate is first rounded to a short
rational *in a known direction*, so that the exact checker in :mod:`proofs` stays fast and the rounding can
only make a claim weaker (a level rounded down, a box rounded outward). Three rounding rules are in use, and
each keeps the certificates it produced byte-identical:

* :func:`on_grid` -- the nearest multiple of ``1/den`` on the requested side, computed exactly from the
  float's binary value (``Fraction(x) * den``, never the float product ``x * den``, which can round across
  an integer and land on the wrong side of ``x``);
* :func:`near` -- the best rational approximation with denominator at most ``den`` (continued fractions),
  then stepped by ``1/den`` until it lies on the requested side;
* :func:`significant_below` -- ``digits`` significant decimal digits, truncated towards zero (levels).

.. math::

    \\texttt{on\\_grid}(x, n, \\uparrow) = \\lceil n x \\rceil / n \\ge x, \\qquad
    \\texttt{on\\_grid}(x, n, \\downarrow) = \\lfloor n x \\rfloor / n \\le x .
"""

from __future__ import annotations

import math
from fractions import Fraction

__all__ = ["on_grid", "near", "significant_below", "outward"]


def _exact(x: float | Fraction | int) -> Fraction:
    if isinstance(x, Fraction):
        return x
    if isinstance(x, float) and not math.isfinite(x):
        raise ValueError(f"cannot round {x!r} to a rational")
    return Fraction(x)


def on_grid(x: float | Fraction, den: int, up: bool) -> Fraction:
    """The multiple of ``1/den`` next to ``x`` on the side ``up`` (``>= x``) or not (``<= x``).

    Parameters
    ----------
    x : float or Fraction
        The value to round (a float is taken at its exact binary value).
    den : int
        The grid's denominator (positive).
    up : bool
        Round up (the result is ``>= x``) or down (``<= x``).
    """
    if den <= 0:
        raise ValueError("den must be positive")
    scaled = _exact(x) * den
    return Fraction(math.ceil(scaled) if up else math.floor(scaled), den)


def near(x: float | Fraction, den: int, up: bool) -> Fraction:
    """The best approximation of ``x`` with denominator ``<= den``, moved by ``1/den`` steps to the side ``up``.

    Shorter than :func:`on_grid` for values close to simple fractions (``0.1`` stays ``1/10``).
    """
    if den <= 0:
        raise ValueError("den must be positive")
    target = _exact(x)
    q = target.limit_denominator(den)
    step = Fraction(1, den)
    while (q < target) if up else (q > target):
        q += step if up else -step
    return q


def significant_below(x: float, digits: int = 3) -> Fraction:
    """A rational ``<= x`` with ``digits`` significant decimal digits (``0`` for ``x <= 0``), for levels."""
    if x <= 0:
        return Fraction(0)
    f = _exact(x)
    scale = Fraction(10) ** (digits - 1 - _floor_log10(f))
    return Fraction(math.floor(f * scale), 1) / scale


def _floor_log10(f: Fraction) -> int:
    """``floor(log10 f)`` for ``f > 0``, exactly."""
    k = len(str(f.numerator)) - len(str(f.denominator))
    while Fraction(10) ** k > f:
        k -= 1
    while Fraction(10) ** (k + 1) <= f:
        k += 1
    return k


def outward(lo: float, hi: float, pad: float, den: int) -> tuple[Fraction, Fraction]:
    """A rational interval on the ``1/den`` grid containing ``[lo - pad', hi + pad']``, ``pad' = pad (1 + |.|)``.

    For ends computed in floating point: the relative and absolute pad absorb the float error of ``lo`` and
    ``hi`` themselves, the grid keeps the rationals short.
    """
    a = Fraction(lo - pad - abs(lo) * pad)
    b = Fraction(hi + pad + abs(hi) * pad)
    return on_grid(a, den, up=False), on_grid(b, den, up=True)
