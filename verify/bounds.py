"""Theorems 2.1 and 2.2 made quantitative: certified orientation bounds and admissible initial orientations.

Beside the symmetric bound (from :math:`1 - \\cos e`) each row carries the two-sided band
``[e_theta_lower_deg, e_theta_upper_deg]``, each end certified separately (exact ``angle_interval``,
:mod:`verify.formation.bands`), and the worst case found for each end.

For a controller with converged outputs (the goal's small output box), the internal dynamics are
certified (exact ``angle_band``) to enter :math:`|e_\\theta| \\le \\bar e` from every
:math:`|e_\\theta| < c^*\\pi`, for all leader inputs :math:`v \\in [V_{min}, V_{max}]`,
:math:`|\\omega| \\le W_{max}`. Beside each certified number stands the worst case the vertex scan
finds (how tight the certificate is), and where the paper's :math:`c_1` (or :math:`c_2`) exceeds
:math:`c^*`, a rigorous counterexample: constant inputs at a box vertex for which the internal
dynamics have an equilibrium :math:`e^*` with :math:`|e^*| < c_1\\pi` (a sign change of
:math:`\\dot e` proved by interval arithmetic), so trajectories starting there never converge.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from fractions import Fraction

import mpmath
import numpy as np

from hybrid.formation import SBC, Formation
from proofs.formation_claims import vertices
from proofs.interval import interval_eval
from proofs.verdict import Verdict

from .formation.bands import goal_interval
from .formation.domains import certify_controllers
from .formation.internal import Envelope
from .formation.kinds import certifier_of
from .formation.kit import DomainOptions, certify_band, reference_envelope, scan_band

__all__ = ["BoundRow", "EquilibriumWitness", "controller_bounds", "sweep_sbc", "equilibrium_witness", "reference_led"]


@dataclass(frozen=True)
class EquilibriumWitness:
    """Constant inputs (a vertex of the parameter box) and an interval of ``e`` in which ``e' = 0``."""

    parameters: dict[str, str]
    e_interval: tuple[str, str]  # rational radians
    e_dot_signs: tuple[str, str]  # rigorous enclosures of e' at the two ends (opposite signs)

    @property
    def e_deg(self) -> float:
        return math.degrees(float(Fraction(self.e_interval[0])))


@dataclass(frozen=True)
class BoundRow:
    controller: str
    kind: str
    verdict: Verdict
    e_theta_bound_deg: float | None  # certified ultimate bound
    worst_found_deg: float | None  # the scan's worst case (no smaller bound is possible with V = 1 - cos e)
    admissible_c: float | None  # certified: from |e| < c* pi the bound is reached
    admissible_worst_c: float | None  # the scan's limit for c*
    paper_c: float
    holds: str  # "confirmed", "conditional" or "refuted"
    condition: str
    witness: EquilibriumWitness | None
    assumptions: dict
    seconds: float
    #: the certified two-sided band (``angle_interval``): lower and upper end [deg], and the worst case found
    e_theta_lower_deg: float | None = None
    e_theta_upper_deg: float | None = None
    worst_lower_deg: float | None = None
    worst_upper_deg: float | None = None


def equilibrium_witness(model, scan) -> EquilibriumWitness | None:
    """An equilibrium of ``e' `` past the decrease band at the worst vertex, proved by interval signs."""
    if scan.witness_outer is None:
        return None
    e0, k = scan.witness_outer
    vertex = vertices(model.box)[k]
    params = dict(zip(model.parameters, vertex, strict=True))
    f = model.e_dot_numeric()
    p = [float(x) for x in vertex]
    for sign in (1.0, -1.0):
        es = sign * np.linspace(max(e0 - 0.05, 1e-3), math.pi - 1e-6, 4000)
        vals = np.asarray(f(es, *p), dtype=float)
        change = np.nonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)[0]
        for i in change:
            a, b = Fraction(float(es[i])).limit_denominator(10**9), Fraction(float(es[i + 1])).limit_denominator(10**9)
            box_a = {**{n: (x, x) for n, x in params.items()}, "e": (a, a)}
            box_b = {**{n: (x, x) for n, x in params.items()}, "e": (b, b)}
            ia, ib = interval_eval(model.e_dot, box_a), interval_eval(model.e_dot, box_b)
            if (ia.a > 0 and ib.b < 0) or (ia.b < 0 and ib.a > 0):
                lo, hi = (a, b) if abs(a) < abs(b) else (b, a)
                return EquilibriumWitness({n: str(x) for n, x in params.items()}, (str(lo), str(hi)),
                                          (mpmath.nstr(ia, 8), mpmath.nstr(ib, 8)))
    return None


def _direct_bound(formation: Formation, ctrl, env: Envelope, options: DomainOptions) -> BoundRow | None:
    """The theorem's bound straight from the leader's input envelope ``env`` (None: the kind has no such model)."""
    start = time.perf_counter()
    cert = certifier_of(ctrl)
    model = cert.goal_model(formation, ctrl, env, options)
    if model is None:
        return None
    return _bound_from_model(ctrl, cert.kind, model, getattr(formation.assumptions, cert.paper_constant), env,
                             options, start)


def _bound_from_model(ctrl, kind, model, paper_c, env, options, start) -> BoundRow:
    scan = scan_band(model, options.grid)
    assumptions = {"V_min": float(env.v_lo), "V_max": float(env.v_hi), "W_max": float(env.w)}
    if not scan.ok:
        wit = equilibrium_witness(model, replace(scan, witness_outer=scan.witness_inner))
        return BoundRow(ctrl.name, kind, Verdict.REFUTED, None, None, None, None, paper_c, "refuted",
                        "no band of decrease: the perturbation dominates the nominal -v/d sin(e) everywhere", wit,
                        assumptions, time.perf_counter() - start)
    res, rho_g, rho_out = certify_band(model, scan.inner, scan.outer, options.back_off)
    worst_deg = math.degrees(scan.inner)
    worst_c = scan.outer / math.pi
    if rho_g is None:
        return BoundRow(ctrl.name, kind, Verdict.INCONCLUSIVE, None, worst_deg, None, worst_c, paper_c,
                        "conditional", res.reason if res else "no admissible level", None, assumptions,
                        time.perf_counter() - start)
    bound = math.degrees(math.acos(1 - float(rho_g)))
    c_star = math.acos(1 - float(rho_out)) / math.pi
    band = _band_fields(goal_interval(model, scan.inner, scan.outer)[0])
    if paper_c <= c_star:
        holds, cond, wit = "confirmed", (f"|e_theta| enters {bound:.3f} deg from any |e_theta(0)| < {c_star:.4f} pi "
                                         f"(paper's c = {paper_c:g})"), None
    else:
        wit = equilibrium_witness(model, scan)
        holds = "refuted" if wit else "conditional"
        cond = f"holds only for c <= {c_star:.4f} (paper's c = {paper_c:g})"
        if wit:
            cond += f"; constant inputs give an equilibrium at |e| ~ {abs(wit.e_deg):.2f} deg < c pi"
    return BoundRow(ctrl.name, kind, Verdict.CERTIFIED, bound, worst_deg, c_star, worst_c, paper_c, holds, cond, wit,
                    assumptions, time.perf_counter() - start, **band)


def _band_fields(interval) -> dict:
    """The ``e_theta_lower/upper_deg`` and ``worst_lower/upper_deg`` of a :class:`CertifiedInterval` (or Nones)."""
    if interval is None:
        return {}
    return {"e_theta_lower_deg": math.degrees(interval.lower), "e_theta_upper_deg": math.degrees(interval.upper),
            "worst_lower_deg": math.degrees(interval.worst.lower),
            "worst_upper_deg": math.degrees(interval.worst.upper)}


#: Theorems 2.1 and 2.2 speak of the unsaturated closed loop; ``verify check-composition`` adds the input limits
THEOREM_OPTIONS = DomainOptions(check_input_limits=False)


def controller_bounds(formation: Formation, options: DomainOptions = THEOREM_OPTIONS, progress=None) -> list[BoundRow]:
    """Bounds for every SBC (Theorem 2.1) and SSC (Theorem 2.2) of the config, leaders in their goals.

    As the theorems state them, for the unsaturated loop (default ``THEOREM_OPTIONS``).
    """
    rows = []
    direct = {c.name for c in reference_led(formation)}
    results = certify_controllers(formation, options, progress=progress)
    for ctrl in formation.controllers:
        cert = certifier_of(ctrl)
        if cert.paper_constant is None:
            continue  # no theorem of the paper bounds this kind
        paper_c = getattr(formation.assumptions, cert.paper_constant)
        if ctrl.name in direct:  # the theorem's bound straight from the reference robot's input bounds
            rows.append(_direct_bound(formation, ctrl, reference_envelope(formation), options))
            continue
        r = results.get(ctrl.name)
        start = time.perf_counter()
        if r is None or r.goal is None:
            rows.append(BoundRow(ctrl.name, ctrl.kind, r.verdict if r else Verdict.INCONCLUSIVE, None, None, None,
                                 None, paper_c, "conditional", r.reason if r else "not certified", None, {}, 0.0))
            continue
        worst = r.scans.get("goal")
        c_star = worst.outer / math.pi if worst else None
        rows.append(BoundRow(ctrl.name, ctrl.kind, r.verdict, math.degrees(r.goal.e_theta_bound),
                             math.degrees(worst.inner) if worst else None,
                             r.domain.e_theta_bound / math.pi if r.domain else None, c_star, paper_c,
                             "confirmed" if r.domain else "conditional", cert.theorem_condition, None, {},
                             time.perf_counter() - start, **_band_fields(r.goal_interval)))
    return rows


def reference_led(formation: Formation) -> list:
    """Controllers led by the reference robot alone whose kind builds its goal model from that robot's bounds.

    Their bound is the theorem's directly (:func:`controller_bounds`), and :func:`sweep_sbc` sweeps it.
    """
    ref = formation.reference.robot
    return [c for c in formation.controllers if c.leaders == (ref,) and certifier_of(c).has_goal_model]


def sweep_sbc(formation: Formation, ctrl: SBC, v_min: list[float], w_max: list[float],
              options: DomainOptions = THEOREM_OPTIONS) -> np.ndarray:
    """Certified orientation bound [deg] (NaN where none) over a grid of V_min (rows) and W_max (columns)."""
    a = formation.assumptions
    out = np.full((len(v_min), len(w_max)), np.nan)
    for i, vm in enumerate(v_min):
        for j, wm in enumerate(w_max):
            env = Envelope.from_floats(vm, max(a.V_max, vm), wm)
            row = _direct_bound(formation, ctrl, env, options)
            if row.e_theta_bound_deg is not None:
                out[i, j] = row.e_theta_bound_deg
    return out
