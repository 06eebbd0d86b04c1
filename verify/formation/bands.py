"""Two-sided (lopsided) orientation bands: the lower and the upper end of an ultimate bound, each certified.

The certificates of :mod:`verify.formation.domains` use :math:`V = 1 - \\cos e`, whose levels are
symmetric in :math:`e`; the internal dynamics of a follower are not (a leader turning one way pushes
the equilibrium of :math:`e` to one side), so the symmetric goal is as wide as the *larger* end.
Here the two ends are found and certified separately by the exact ``angle_interval`` claim
(:mod:`proofs.formation_claims`): :math:`\\dot e > 0` on a lower arc and :math:`\\dot e < 0` on an upper arc
at every vertex of the parameter box, hence for every time-varying parameter in it.

The search: the symmetric scan (``BandScan``) already shows :math:`\\dot V < 0` for
:math:`\\bar e_{in} < |e| < \\bar e_{out}`, i.e. :math:`\\dot e > 0` below :math:`-\\bar e_{in}` and :math:`\\dot e < 0`
above :math:`\\bar e_{in}`. Inside the window :math:`|e| \\le \\bar e_{in}` a fine vertex scan finds the worst
case :math:`a` (the smallest :math:`e` where some vertex has :math:`\\dot e \\le 0`) and :math:`b` (the largest where
some vertex has :math:`\\dot e \\ge 0`); the claim asks for :math:`[a - \\delta, b + \\delta]`, backing off
:math:`\\delta` until the exact checker accepts. Multilinearity makes the vertex scan the exact worst case
up to the grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from proofs.certificate import Certificate, Claim
from proofs.formation_claims import AngleIntervalData
from proofs.verdict import Verdict
from verify.exact_rounding import near
from verify.sos.certify import certify_claim

from .internal import InternalModel
from .vertex_scan import VertexScan, vertex_array

__all__ = ["IntervalScan", "CertifiedInterval", "scan_interval", "certify_interval", "goal_interval"]


@dataclass(frozen=True)
class IntervalScan:
    """The worst case found: the band's lower and upper end [rad], and the outer ends the claim starts from."""

    lower: float
    upper: float
    outer_lower: float
    outer_upper: float

    @property
    def ok(self) -> bool:
        return self.outer_lower < self.lower <= self.upper < self.outer_upper


@dataclass(frozen=True)
class CertifiedInterval:
    """The certified two-sided band ``[lower, upper]`` [rad] (entered from ``[outer_lower, outer_upper]``)."""

    lower: float
    upper: float
    outer_lower: float
    outer_upper: float
    worst: IntervalScan
    certificate: Certificate

    @property
    def width_ratio(self) -> float:
        """Certified width over the width of the worst case found (1 is perfectly tight)."""
        w = self.worst.upper - self.worst.lower
        return (self.upper - self.lower) / w if w > 0 else math.inf


def _vertex_rates(model: InternalModel, es: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(min, max)`` over the box's vertices of ``e'`` at each ``e`` (the exact extremes: ``e'`` is multilinear).

    ``e'`` recast into ``(sin e, cos e, parameters)`` (:class:`VertexScan`): two matrix products per block of
    vertices instead of the lambdified expression at every (angle, vertex) pair.
    """
    scan = VertexScan.of(model, model.e_dot, vertex_array(model))
    basis = scan.angle_basis(es)
    lo = np.full(es.shape, np.inf)
    hi = np.full(es.shape, -np.inf)
    with np.errstate(all="ignore"):
        for _, block in scan.blocks(len(es)):
            vals = basis @ block
            lo = np.minimum(lo, vals.min(axis=1))
            hi = np.maximum(hi, vals.max(axis=1))
    return lo, hi


def scan_interval(model: InternalModel, inner: float, outer: float, points: int = 2001) -> IntervalScan | None:
    """The two ends of the band inside the symmetric worst case ``|e| <= inner`` (``outer``: the symmetric outer end).

    Returns None when the window shows no proper two-sided band (then the symmetric one is all there is).
    """
    h = max(inner * 0.02, 1e-4)
    window = np.linspace(-inner - h, inner + h, points)
    lo, hi = _vertex_rates(model, window)
    not_up = np.nonzero(lo <= 0)[0]  # some vertex does not push e upwards
    not_down = np.nonzero(hi >= 0)[0]  # some vertex does not push e downwards
    if len(not_up) == 0 or len(not_down) == 0:
        return None
    a, b = float(window[not_up[0]]), float(window[not_down[-1]])
    scan = IntervalScan(a, b, -outer, outer)
    return scan if scan.ok else None


#: ``t = tan(e/2)`` ends of the claims are short rationals with this denominator
T_DEN = 10**7


def _t_down(e: float) -> Fraction:
    """A short rational ``<= tan(e/2)`` (the best approximation is within one step: one step at most)."""
    return near(math.tan(e / 2), T_DEN, up=False)


def _t_up(e: float) -> Fraction:
    """A short rational ``>= tan(e/2)``."""
    return near(math.tan(e / 2), T_DEN, up=True)


def _e(t: Fraction) -> float:
    return 2.0 * math.atan(float(t))


def certify_interval(model: InternalModel, scan: IntervalScan,
                     back_off=(1e-3, 3e-3, 1e-2, 3e-2, 0.1)) -> tuple[CertifiedInterval | None, str]:
    """Certify ``[lower - delta, upper + delta]`` (``delta`` a fraction of the width, backed off); exact claim."""
    width = max(scan.upper - scan.lower, 1e-4)
    why = "no admissible ends"
    for margin in back_off:
        delta = margin * width
        lo_out = _t_up(scan.outer_lower * (1 - margin))
        up_out = _t_down(scan.outer_upper * (1 - margin))
        lo_in, up_in = _t_down(scan.lower - delta), _t_up(scan.upper + delta)
        if not lo_out < lo_in < up_in < up_out:
            continue
        data = AngleIntervalData(lo_out, lo_in, up_in, up_out)
        res = certify_claim(Claim("angle_interval", model.system, data))
        if res.verdict is Verdict.CERTIFIED:
            return CertifiedInterval(_e(lo_in), _e(up_in), _e(lo_out), _e(up_out), scan, res.certificate), ""
        why = res.reason
    return None, why


def goal_interval(model: InternalModel, inner: float, outer: float) -> tuple[CertifiedInterval | None, str]:
    """Scan and certify the two-sided band of a goal model (``inner``/``outer``: its symmetric scan)."""
    scan = scan_interval(model, inner, outer)
    if scan is None:
        return None, "no two-sided band inside the symmetric one"
    return certify_interval(model, scan)
