"""What every controller spec of the trusted core shares (:mod:`proofs.controllers`, :mod:`proofs.controller_sdoc`).

* :class:`DerivedSystem`, what the checker derives from a spec: the parameters, the boxes the spec's assumptions
  give exactly, the arcs the (cos, sin) boxes must contain, the dynamics, the follower's inputs and the
  polynomials that must be positive on the box (time rescalings, directions);
* the normal form modulo :math:`s^2 + c^2 = 1` of a spec's circle pairs;
* the rigorous tests a spec check needs: an arc inside a (cos, sin) box (100-bit interval arithmetic, outward
  rounding) and a multilinear polynomial positive on a box (decided at its vertices);
* the pieces of a spec's JSON (intervals, arcs, objects with unknown-key rejection, input limits).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import mpmath

from proofs.exceptions import CertificateFormatError
from proofs.polynomial import Polynomial, format_rational, parse_rational

__all__ = ["STATES", "DerivedSystem", "Positivity", "reduce_circle", "normal_form", "arc_contained",
           "cos_arc_contained", "positive_on_box", "interval_field", "object_field", "arc_field", "name_field",
           "input_limits_field", "input_limits_json"]

#: the recast orientation error of every one-angle formation claim
STATES = ("s_e", "c_e")
_ARC_BITS = 100
#: a positivity condition is decided at the box's vertices: at most 2^16 of them
_MAX_VERTEX_PARAMETERS = 16


@dataclass(frozen=True)
class Positivity:
    """``polynomial > 0`` on the parameter box; ``what`` names it, ``otherwise`` says what a failure means."""

    polynomial: Polynomial
    what: str
    otherwise: str


@dataclass(frozen=True)
class DerivedSystem:
    """What the checker derives from a spec: parameters, exact boxes, arcs to contain, dynamics, inputs."""

    parameters: tuple[str, ...]
    exact_box: tuple[tuple[str, tuple[Fraction, Fraction]], ...]
    #: (cos name, sin name or None for a cosine alone, centre, half-width)
    arcs: tuple[tuple[str, str | None, Fraction, Fraction], ...]
    dynamics: tuple[Polynomial, Polynomial]
    inputs: dict[str, Polynomial]  # v, w of the follower (empty: no input claim may name a quantity)
    #: the claim's dynamics may be these times a positive rational constant (a constant time rescaling)
    up_to_positive_factor: bool = False
    #: must be > 0 on the parameter box (a time rescaling, a direction), each multilinear in the parameters
    positive: tuple[Positivity, ...] = ()
    #: what the spec itself violates, independently of any claim (e.g. an obstacle that is not convex)
    failures: tuple[str, ...] = ()


def reduce_circle(p: Polynomial, s_name: str, c_name: str) -> Polynomial:
    """The normal form of ``p`` modulo ``s^2 + c^2 - 1`` (every ``s^2`` replaced by ``1 - c^2``)."""
    v = p.variables
    i_s = v.index(s_name)
    one_minus = Polynomial.constant(v, 1) - Polynomial.variable(v, c_name) ** 2
    out: dict = {}
    powers: dict[int, Polynomial] = {}
    for mono, coeff in p.items():
        k = mono[i_s]
        if k < 2:
            out[mono] = out.get(mono, Fraction(0)) + coeff
            continue
        base = list(mono)
        base[i_s] = k % 2
        if k // 2 not in powers:
            powers[k // 2] = one_minus ** (k // 2)
        for m2, c2 in powers[k // 2].items():
            key = tuple(a + b_ for a, b_ in zip(base, m2, strict=True))
            out[key] = out.get(key, Fraction(0)) + coeff * c2
    return Polynomial(v, out)


def normal_form(p: Polynomial, spec) -> Polynomial:
    """``p`` reduced modulo :math:`s^2 + c^2 = 1` of every circle pair of the spec's parameters."""
    for s_name, c_name in spec.circle_pairs:
        p = reduce_circle(p, s_name, c_name)
    return p


def _enclosure(centre: Fraction, half: Fraction, fn):
    """``fn`` (``iv.cos`` / ``iv.sin``) of ``[centre - half, centre + half]``, with the rational box test."""
    iv = mpmath.iv
    q = lambda x: iv.mpf(x.numerator) / x.denominator
    t = iv.mpf([q(centre - half).a, q(centre + half).b])
    return fn(t), q


def arc_contained(centre: Fraction, half: Fraction, c_box, s_box) -> bool:
    """``(cos t, sin t)`` inside the boxes for every ``t`` in ``[centre - half, centre + half]`` (rigorous)."""
    return cos_arc_contained(centre, half, c_box) and _sin_arc_contained(centre, half, s_box)


def cos_arc_contained(centre: Fraction, half: Fraction, c_box) -> bool:
    """``cos t`` inside ``c_box`` for every ``t`` in ``[centre - half, centre + half]`` (rigorous)."""
    return _inside(centre, half, c_box, mpmath.iv.cos)


def _sin_arc_contained(centre: Fraction, half: Fraction, s_box) -> bool:
    return _inside(centre, half, s_box, mpmath.iv.sin)


def _inside(centre: Fraction, half: Fraction, box, fn) -> bool:
    iv = mpmath.iv
    with mpmath.workprec(_ARC_BITS):
        old = iv.prec
        iv.prec = _ARC_BITS
        try:
            value, q = _enclosure(centre, half, fn)
            return bool(value.a >= q(box[0]).b and value.b <= q(box[1]).a)
        finally:
            iv.prec = old


def positive_on_box(name: str, condition: Positivity, box: Mapping[str, tuple[Fraction, Fraction]],
                    states: tuple[str, ...] = STATES) -> list[str]:
    """Failures of ``condition`` (``p > 0`` at every vertex of the box of the parameters it depends on).

    ``p`` must be multilinear in the parameters and free of the states: then its minimum over the box is at
    a vertex, and the vertices decide.
    """
    p = condition.polynomial
    used = [q for q in p.variables if p.depends_on(q)]
    if any(q in states for q in used) or any(p.degree_in(q) > 1 for q in used):
        return [f"controller {name}: {condition.what} is not multilinear in the parameters"]
    if len(used) > _MAX_VERTEX_PARAMETERS:
        return [f"controller {name}: {condition.what} depends on more than {_MAX_VERTEX_PARAMETERS} parameters"]
    zero = {q: Fraction(0) for q in p.variables}
    for corner in itertools.product(*[box[q] for q in used]):
        value = p.evaluate({**zero, **dict(zip(used, corner, strict=True))})
        if value <= 0:
            where = ", ".join(f"{q}={format_rational(x)}" for q, x in zip(used, corner, strict=True))
            return [f"controller {name}: {condition.what} is not positive at ({where}): {condition.otherwise}"]
    return []


# ---------------------------------------------------------------------------------------------- JSON pieces
def interval_field(raw: Any, where: str) -> tuple[Fraction, Fraction]:
    """A non-empty rational interval ``[lo, hi]``."""
    if not isinstance(raw, list) or len(raw) != 2:
        raise CertificateFormatError(f"{where}: expected [lo, hi]")
    lo, hi = (parse_rational(x, where) for x in raw)
    if lo > hi:
        raise CertificateFormatError(f"{where}: empty interval")
    return lo, hi


def arc_field(raw: Any, where: str) -> tuple[Fraction, Fraction]:
    """An arc ``[centre, half-width]`` (the half-width non-negative)."""
    if not isinstance(raw, list) or len(raw) != 2:
        raise CertificateFormatError(f"{where}: expected [centre, half-width]")
    centre, half = parse_rational(raw[0], where), parse_rational(raw[1], where)
    if half < 0:
        raise CertificateFormatError(f"{where}: negative half-width")
    return centre, half


def object_field(raw: Any, keys: set[str] | frozenset[str], where: str) -> Mapping[str, Any]:
    """``raw`` as an object whose keys are all in ``keys`` (an unknown key is a format error)."""
    if not isinstance(raw, Mapping):
        raise CertificateFormatError(f"{where}: expected an object")
    unknown = sorted(set(raw) - set(keys))
    if unknown:
        raise CertificateFormatError(f"{where}: unknown key {unknown[0]!r}")
    return raw


def name_field(data: Mapping[str, Any], key: str, where: str) -> str:
    """A non-empty string."""
    if not isinstance(data.get(key), str) or not data[key]:
        raise CertificateFormatError(f"{where}.{key}: expected a non-empty string")
    return data[key]


def input_limits_field(data: Mapping[str, Any], where: str) -> tuple[Fraction | None, Fraction | None]:
    """``(v_max, w_max)`` of a spec's optional ``input_limits`` object (None: no limit recorded)."""
    limits = object_field(data.get("input_limits") or {}, {"v_max", "w_max"}, f"{where}.input_limits")
    return tuple(None if limits.get(k) is None else parse_rational(limits[k], f"{where}.input_limits.{k}")
                 for k in ("v_max", "w_max"))


def input_limits_json(v_max: Fraction | None, w_max: Fraction | None) -> dict[str, str | None]:
    return {"v_max": None if v_max is None else format_rational(v_max),
            "w_max": None if w_max is None else format_rational(w_max)}
