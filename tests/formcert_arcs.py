"""Test fixture: rational (cos, sin) boxes that contain an arc, for hand-built controller-bound claims."""

from __future__ import annotations

import math
from fractions import Fraction

import mpmath


def outward_arc(centre: Fraction, half: Fraction) -> tuple[tuple[Fraction, Fraction], tuple[Fraction, Fraction]]:
    """Boxes around ``cos`` and ``sin`` of ``[centre - half, centre + half]`` (interval arithmetic, padded out)."""
    iv = mpmath.iv
    with mpmath.workprec(80):
        t = iv.mpf([float(centre - half) - 1e-12, float(centre + half) + 1e-12])
        c, s = iv.cos(t), iv.sin(t)
        grid = 10**9
        box = lambda x: (Fraction(math.floor(float(x.a) * grid) - 1, grid),
                         Fraction(math.ceil(float(x.b) * grid) + 1, grid))
        return box(c), box(s)
