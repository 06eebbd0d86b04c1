"""Exact conversions between the config's floats and the rationals certificates are stated in."""

from __future__ import annotations

import math
from fractions import Fraction

import mpmath
import sympy as sp

from verify.exact_rounding import outward

__all__ = ["to_fraction", "to_sympy", "POSE_DEN", "grid_rational", "arc_box"]

# Padding that covers float rounding of trigonometric values (|error| <= 2 ulp at magnitude <= 1).
_PAD = 1e-15


def to_fraction(x: float) -> Fraction:
    """The decimal the user wrote (``0.1`` -> ``1/10``), exactly: floats from YAML round-trip via repr."""
    return Fraction(repr(float(x)))


def to_sympy(x: float | Fraction) -> sp.Rational:
    """``x`` as an exact sympy rational (a float through :func:`to_fraction`: the decimal the user wrote)."""
    f = x if isinstance(x, Fraction) else to_fraction(x)
    return sp.Rational(f.numerator, f.denominator)


#: The grid (``1/POSE_DEN``) of the boxes of poses, angles' sines and cosines and bearing slopes the inclusion
#: claims are stated on: short rationals keep the exact checker fast (:func:`verify.exact_rounding.on_grid`).
POSE_DEN = 10**9


def grid_rational(x: float, up: bool, grid: int = POSE_DEN) -> Fraction:
    """The multiple of ``1/grid`` at ``ceil``/``floor`` of the *float* product ``x * grid`` (``up``: above).

    Not :func:`verify.exact_rounding.on_grid`, which rounds the exact product: the float product can land on
    the integer a float a few ulp below it rounds to (``0.598 * 10**9``), and the certificates of the pose
    boxes stated with it (prepares, transitions, separation, the run claim) stay byte-identical. The ends it
    rounds are themselves floats computed from the certified regions, as far from the exact values.
    """
    return Fraction(math.ceil(x * grid) if up else math.floor(x * grid), grid)


def arc_box(center: float, half_width: float) -> tuple[tuple[Fraction, Fraction], tuple[Fraction, Fraction]]:
    """Rational boxes containing ``cos`` and ``sin`` of every angle in ``[center - hw, center + hw]``.

    Computed with interval arithmetic (mpmath.iv, outward rounding), then padded outward again.
    """
    if half_width < 0:
        raise ValueError("half_width must be nonnegative")
    if half_width >= math.pi:
        return (Fraction(-1), Fraction(1)), (Fraction(-1), Fraction(1))
    iv = mpmath.iv
    with mpmath.workprec(80):
        arc = iv.mpf([center - half_width - 1e-12, center + half_width + 1e-12])
        c, s = iv.cos(arc), iv.sin(arc)
        cb = outward(float(c.a), float(c.b), _PAD, POSE_DEN)
        sb = outward(float(s.a), float(s.b), _PAD, POSE_DEN)
    clamp = lambda b: (max(b[0], Fraction(-1)), min(b[1], Fraction(1)))
    return clamp(cb), clamp(sb)
