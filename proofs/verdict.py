"""Verdicts and counterexample witnesses.

A :class:`Witness` refutes a ``roa`` (or ``lyapunov``-type decrease) claim at a level: a point with
:math:`V(x) \\le \\gamma`, :math:`\\dot V(x) \\ge 0`, :math:`x \\ne x^*`. It is given in the
*original* coordinates (angles as rational radians) and re-checked by :func:`check_witness`: exactly
in rationals for polynomial systems, and with rigorous interval arithmetic (``mpmath.iv``) when
:math:`\\sin, \\cos` of a rational angle are needed.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from fractions import Fraction

from proofs.certificate import Claim
from proofs.polynomial import format_rational

__all__ = ["Verdict", "Witness", "WitnessCheck", "check_witness"]


class Verdict(enum.Enum):
    """``CERTIFIED`` only from :func:`proofs.checker.check_certificate` accepting a certificate file;
    ``LINEARISED``: proved exactly, but about a linearisation (offsets or higher-order terms dropped), so it
    is no certificate about the robots' system and never counts as one."""

    CERTIFIED = "certified"
    REFUTED = "refuted"
    INCONCLUSIVE = "inconclusive"
    LINEARISED = "linearised"


@dataclass(frozen=True)
class Witness:
    """A counterexample point.

    Attributes
    ----------
    original_point : tuple of (name, Fraction)
        Values of the original states (angles in radians) and of the parameters.
    level : Fraction
        The claim level that the point violates (``V(x) <= level`` and ``dV/dt >= 0``).
    """

    original_point: tuple[tuple[str, Fraction], ...]
    level: Fraction
    claim_kind: str = "roa"

    def to_json(self) -> dict[str, object]:
        return {"point": {k: format_rational(v) for k, v in self.original_point},
                "level": format_rational(self.level), "claim_kind": self.claim_kind}


@dataclass(frozen=True)
class WitnessCheck:
    valid: bool
    reason: str
    V_upper: float
    Vdot_lower: float


def check_witness(witness: Witness, claim: Claim) -> WitnessCheck:
    """Re-check a witness against a ``roa``-type claim (``V`` and dynamics of ``claim``) rigorously."""
    from mpmath import iv

    old = iv.prec  # 200 bits here, restored after: the precision of the process's other checks must not move
    try:
        return _check_witness(witness, claim, iv)
    finally:
        iv.prec = old


def _check_witness(witness: Witness, claim: Claim, iv) -> WitnessCheck:
    system = claim.system
    V = claim.data.V
    vdot = V.lie_derivative(system.dynamics, system.states)
    point = dict(witness.original_point)
    for p, (lo, hi) in zip(system.parameters, system.parameter_box, strict=True):
        if p not in point or not lo <= point[p] <= hi:
            return WitnessCheck(False, f"parameter {p} missing or outside its box", float("nan"), float("nan"))
    angles = {a.angle: a for a in system.angles}
    iv.prec = 200
    values: dict[str, object] = {}
    exact = not angles
    for a in system.angles:
        if a.angle not in point:
            return WitnessCheck(False, f"angle {a.angle} missing", float("nan"), float("nan"))
        th = iv.mpf(point[a.angle].numerator) / point[a.angle].denominator
        values[a.sin_name] = iv.sin(th)
        values[a.cos_name] = iv.cos(th)
    for x in system.states:
        if x in values:
            continue
        if x not in point:
            return WitnessCheck(False, f"state {x} missing", float("nan"), float("nan"))
        values[x] = point[x]
    for p in system.parameters:
        values[p] = point[p]
    order = [values[v] for v in system.variables]
    if exact:
        vx = V.evaluate(order)  # type: ignore[arg-type]
        vd = vdot.evaluate(order)  # type: ignore[arg-type]
        off = any(Fraction(values[x]) != e for x, e in zip(system.states, system.equilibrium, strict=True))
        ok = off and vx <= witness.level and vd >= 0
        reason = "" if ok else ("point is the equilibrium" if not off else
                                f"V={float(vx):.6g} vs level {float(witness.level):.6g}, Vdot={float(vd):.3g}")
        return WitnessCheck(ok, reason, float(vx), float(vd))

    def conv(c: Fraction):
        return iv.mpf(c.numerator) / c.denominator

    ivals = [v if not isinstance(v, Fraction) else conv(v) for v in order]
    vx = V.evaluate_generic(ivals, conv)
    vd = vdot.evaluate_generic(ivals, conv)
    lvl = conv(witness.level)
    # off the equilibrium: some state interval excludes its equilibrium value
    off = False
    for x, e in zip(system.states, system.equilibrium, strict=True):
        val = values[x]
        ival = val if not isinstance(val, Fraction) else conv(val)
        if not (ival.a <= conv(e).a <= ival.b):  # type: ignore[union-attr]
            off = True
    ok = off and bool(vx.b <= lvl.a) and bool(vd.a >= 0)
    reason = "" if ok else f"enclosures inconclusive: V in {vx}, Vdot in {vd}, off-equilibrium={off}"
    return WitnessCheck(ok, reason, float(vx.b), float(vd.a))
