"""The polynomial common-Lyapunov search on the exact recast: a numeric V search, then certification.

A V of the requested degree is searched numerically (:func:`v_search`, one
:class:`~verify.sos.sos_program.SosProgram`, nothing trusted), rounded to
rationals, and the ``common_lyapunov`` claim for it is certified through :mod:`verify.sos` and
:func:`proofs.checker.check_certificate`, together with the two sector ``inclusion`` certificates.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from fractions import Fraction

from proofs.certificate import AngleRecast, Certificate, Claim, SystemSpec, certificate_to_json
from proofs.checker import check_certificate
from proofs.claims import CommonLyapunovClaimData, get_claim_kind
from proofs.polynomial import Polynomial, monomials_up_to_degree
from proofs.verdict import Verdict
from verify.sos.certify import (
    EPSILON_MAXIMIZE,
    CertificationResult,
    Timings,
    equilibrium_shift,
    provenance_for,
    solve_obligation,
)
from verify.sos.program import SosOptions, choose_bases
from verify.sos.reductions import PsatzData
from verify.sos.sos_program import AffinePolynomial, SosProgram

from ..exact import to_fraction
from .problem import FollowerProblem
from .recast import SOS_PARAMS, SOS_STATES, mode_fields, recast_residual, sector_claims, ssc_recast
from .results import NonExistenceWitness, SosAttempt, SosRegion

__all__ = ["PolynomialSearch", "polynomial_search", "v_search"]


def _v_basis(variables, degree: int):
    ns = len(SOS_STATES)
    monos = [m for m in monomials_up_to_degree(ns, degree) if 2 <= sum(m) <= degree]
    pad = (0,) * (len(variables) - ns)
    return monos, [Polynomial.monomial(variables, m + pad) for m in monos]


def _sigma0_size(field, hyps, circle, variables, degree: int) -> int:
    """Size of sigma_0's basis in the decrease identity of one field (the dominant cost of the SDP)."""
    _, basis = _v_basis(variables, degree)
    m_dist = sum((Polynomial.variable(variables, x) ** 2 for x in SOS_STATES), Polynomial.zero(variables))
    lies = [-(b.lie_derivative(field, SOS_STATES)) for b in basis]
    probe = sum(lies[1:], lies[0]) + m_dist
    return len(choose_bases(PsatzData("size", variables, probe, m_dist, tuple(hyps), (circle,)), SosOptions()).sigma0)


def v_search(fields, hyps, circle, variables, degree: int, solver):
    """Numeric search of V (degree ``degree``, shifted coordinates ``c -> 1 + c``): V - m SOS mod the circle,
    ``-grad V . f_q - t m`` = SOS + sum SOS*hyp + free*circle for every field; maximise t <= 1.

    One :class:`~verify.sos.sos_program.SosProgram` (V's coefficients shared by every identity). Returns
    ``(coefficients by monomial or None, t, raw status)``. Nothing here is trusted.
    """
    monos, basis = _v_basis(variables, degree)
    m_dist = sum((Polynomial.variable(variables, x) ** 2 for x in SOS_STATES), Polynomial.zero(variables))
    prog = SosProgram(variables)
    V, coef = prog.new_free(basis)
    t = prog.new_scalar()
    prog.add_bounds(t, upper=1.0)

    def identity(p, lins, hypotheses, name):
        probe = sum(lins[1:], lins[0]) + m_dist
        bases = choose_bases(PsatzData(name, variables, probe, m_dist, tuple(hypotheses), (circle,)), SosOptions())
        prog.add_psatz(p, bases, hypotheses, (circle,))

    identity(V - m_dist, basis, (), "V_positive")
    t_margin = AffinePolynomial.linear(variables, [t], [m_dist])
    for fq in fields:
        lies = [-(b.lie_derivative(fq, SOS_STATES)) for b in basis]
        identity(AffinePolynomial.linear(variables, coef, lies) - t_margin, lies, hyps, "decrease")
    # scale: V >= m fixes the scale from below, a trace bound from above (else t grows with V)
    squares = [coef[k] for k, m in enumerate(monos) if sum(m) == 2 and max(m) == 2]
    prog.add_linear_le(dict.fromkeys(squares, 1.0), 1000.0)
    prog.set_objective({t: 1.0}, "maximize")
    res = prog.solve(solver)
    if res.values is None:
        return None, None, res.backend.raw_status
    return (dict(zip(monos, (float(res.values[j]) for j in coef), strict=True)), float(res.values[t]),
            res.backend.raw_status)


def _certify(claim, solver):
    """:func:`verify.sos.certify.certify_claim`, but without the state-degree Newton restriction.

    ``certify_claim`` restricts every multiplier to state degree ``>= (k_t - k_g)/2``; here the target has
    terms of state degree 1 (``s g_y``) and the sector hypothesis needs a *constant* multiplier (an
    S-procedure), so the restriction would make every program infeasible. The reduction only ever restricts
    the search; the checker decides either way.
    """
    t0 = time.perf_counter()
    kind = get_claim_kind(claim.kind)
    fails = kind.preconditions(claim.system, claim.data)
    if fails:
        return CertificationResult(Verdict.INCONCLUSIVE, claim, None, None, (), Timings(), "; ".join(fails),
                                   solver.solver)
    identities, attempts, statuses = [], [], []
    for ob in kind.obligations(claim.system, claim.data):
        att = solve_obligation(ob, solver, SosOptions(), EPSILON_MAXIMIZE, None, equilibrium_shift(claim), None)
        attempts.append(att)
        statuses += [p.backend.raw_status for p in att.programs]
        if att.identity is None:
            return CertificationResult(Verdict.INCONCLUSIVE, claim, None, None, tuple(attempts), Timings(),
                                       f"{ob.name}: {att.reason}", solver.solver, tuple(statuses))
        identities.append(att.identity)
    timings = Timings(sum(a.build_seconds for a in attempts), sum(a.solve_seconds for a in attempts), 0.0,
                      time.perf_counter() - t0)
    cert = Certificate(claim, tuple(identities), provenance_for(solver, tuple(statuses), timings, None,
                                                                {"produced_by": "verify.formation.switched"}))
    check = check_certificate(cert)
    verdict = Verdict.CERTIFIED if check.valid else Verdict.INCONCLUSIVE
    why = "" if check.valid else f"checker rejected {check.failing_identity}: {check.reason}"
    return CertificationResult(verdict, claim, cert, check, tuple(attempts), timings, why, solver.solver,
                               tuple(statuses))


@dataclass(frozen=True)
class PolynomialSearch:
    verdict: Verdict
    reason: str
    attempts: tuple[SosAttempt, ...]
    V: str | None = None
    certificate: dict | None = None
    side_certificates: tuple[dict, ...] = ()
    sector_K: Fraction | None = None
    q_lo: Fraction | None = None
    recast_residual: float | None = None
    witnesses: tuple[NonExistenceWitness, ...] = ()


def polynomial_search(prob: FollowerProblem, modes: list[str], region: SosRegion, degrees: tuple[int, ...],
                       solver, max_basis: int | None = 60) -> PolynomialSearch:
    """Common SOS Lyapunov function of the exact recast of ``modes`` (all SSC modes sharing x*).

    System (states ``e_ik, e_jk, s_theta, c_theta``, ``(s, c) = (sin, cos) e_theta``, parameters
    ``g_x, g_y``): mode q at end speed v is ``e' = -k_q e``, ``e_theta' = -((v + k_q g_x) s + k_q g_y c)/d``
    with ``g = G(e)`` the unit-gain velocity of the follower's point (exact, see :func:`_ssc_pieces`). The
    claim lets ``g`` range over the sector ``|g| <= K |e|``; two ``inclusion`` certificates prove that the
    true ``G(e)`` lies in it on the disc. CERTIFIED only when the checker accepts all three certificates.
    A mode with ``k_q <= 0`` proves non-existence (REFUTED, ``kind="unstable_mode"`` witness).
    """
    rc, why = ssc_recast(prob, modes)
    if rc is None:
        return PolynomialSearch(Verdict.INCONCLUSIVE, why, tuple(SosAttempt(d, "skipped", why) for d in degrees))
    unstable = [(m, k) for m, k in rc.gains if k <= 0]
    if unstable:
        wits = tuple(NonExistenceWitness(
            m, prob.formation.mode(m).controller_of(prob.follower), Fraction(0), (Fraction(0),) * 3,
            ((0.0, 0.0),) * 3, "e_ik", None, prob.formation.desired_mode,
            f"in {m} the exact recast gives e_ik' = -k e_ik, e_jk' = -k e_jk with k = {k} <= 0: x* is not "
            "asymptotically stable in this mode (e grows like exp(-k t)), so no function with V(x*) = 0 < V(x) and "
            "dV/dt <= -eps |x - x*|^2 along it exists, common or not.", "unstable_mode") for m, k in unstable)
        why = f"skipped: non-existence is proved ({', '.join(m for m, _ in unstable)}: gain <= 0)"
        return PolynomialSearch(Verdict.REFUTED, "no common Lyapunov function: " + "; ".join(w.argument for w in wits),
                           tuple(SosAttempt(d, "skipped", why) for d in degrees), witnesses=wits)
    residual = recast_residual(prob, rc)
    if residual > 1e-9:
        why = f"the recast disagrees with the derived laws (relative residual {residual:.3g})"
        return PolynomialSearch(Verdict.INCONCLUSIVE, why, tuple(SosAttempt(d, "skipped", why) for d in degrees),
                           recast_residual=residual)
    side, K, q_lo, why = sector_claims(rc, region)
    if side is None:
        return PolynomialSearch(Verdict.INCONCLUSIVE, why, tuple(SosAttempt(d, "skipped", why) for d in degrees),
                           recast_residual=residual)
    side_res = [_certify(c, solver) for c in side]
    side_json = tuple(certificate_to_json(r.certificate) for r in side_res if r.certificate is not None)
    if any(r.verdict is not Verdict.CERTIFIED for r in side_res):
        why = "sector |G(e)| <= K|e| not certified: " + "; ".join(r.reason for r in side_res if r.reason)
        return PolynomialSearch(Verdict.INCONCLUSIVE, why, tuple(SosAttempt(d, "skipped", why) for d in degrees),
                           side_certificates=side_json, sector_K=K, q_lo=q_lo, recast_residual=residual)
    variables = SOS_STATES + SOS_PARAMS
    A = prob.formation.assumptions
    ga = K * region.e_l
    fields = mode_fields(rc, variables, (to_fraction(A.V_min), to_fraction(A.V_max)))
    system = SystemSpec(SOS_STATES, SOS_PARAMS, fields[0], (Fraction(0), Fraction(0), Fraction(0), Fraction(1)),
                        ((-ga, ga), (-ga, ga)), (AngleRecast("e_theta", "s_theta", "c_theta"),))
    P = {n: Polynomial.variable(variables, n) for n in variables}
    one = Polynomial.constant(variables, 1)
    e2 = P["e_ik"] ** 2 + P["e_jk"] ** 2
    region_polys = (("region_disc", one.scale(region.e_l**2) - e2), ("region_heading", P["c_theta"] - region.cos_min),
                    ("region_sector", e2.scale(K * K) - P["g_x"] ** 2 - P["g_y"] ** 2))
    # the numeric V search runs with the equilibrium at the origin (c -> 1 + c) like the certifier
    up = {"c_theta": P["c_theta"] + 1}
    down = {"c_theta": P["c_theta"] - 1}
    sfields = [tuple(x.substitute(up) for x in fq) for fq in fields]
    box = tuple((f"box_{p}", (P[p] - lo) * (one.scale(hi) - P[p])) for p, (lo, hi) in
                zip(SOS_PARAMS, system.parameter_box, strict=True))
    shyps = tuple((n, g.substitute(up)) for n, g in region_polys + box)
    circle = ("circle_e_theta", (P["s_theta"] ** 2 + P["c_theta"] ** 2 - 1).substitute(up))
    attempts: list[SosAttempt] = []
    for k, deg in enumerate(degrees):
        t0 = time.perf_counter()
        size = _sigma0_size(sfields[0], shyps, circle, variables, deg)
        if max_basis is not None and size > max_basis:
            attempts.append(SosAttempt(deg, "skipped", f"program too large for the budget: sigma_0 basis {size} > "
                                       f"max_basis = {max_basis} per mode and end speed (raise max_basis; minutes "
                                       "on one core)", solver.solver))
            continue
        coeffs, t, raw = v_search(sfields, shyps, circle, variables, deg, solver)
        if coeffs is None or t is None or t <= 1e-7:
            status = "infeasible" if coeffs is not None or "nfeasible" in raw else "inconclusive"
            why = (f"no V of degree {deg} with margin > 0 (search margin {t})" if coeffs is not None else
                   f"V search: solver status {raw}")
            attempts.append(SosAttempt(deg, status, why, solver.solver, (raw,), t, None, "",
                                       time.perf_counter() - t0))
            continue
        pad = (0,) * len(SOS_PARAMS)
        V = Polynomial(variables, {m + pad: Fraction(round(c * 2**20), 2**20) for m, c in coeffs.items()})
        V = V.substitute(down)
        claim = Claim("common_lyapunov", system, CommonLyapunovClaimData(V, fields, region_polys))
        res = _certify(claim, solver)
        check = check_certificate(res.certificate) if res.certificate is not None else None
        ok = res.verdict is Verdict.CERTIFIED and check is not None and check.valid
        attempts.append(SosAttempt(deg, "certified" if ok else "inconclusive",
                                   "checker accepted the common_lyapunov certificate" if ok else res.reason,
                                   solver.solver, (raw, *res.solver_statuses), t,
                                   None if check is None else check.valid, "" if check is None else check.reason,
                                   time.perf_counter() - t0))
        if ok:
            attempts += [SosAttempt(d, "not needed", f"certified at degree {deg}") for d in degrees[k + 1:]]
            return PolynomialSearch(Verdict.CERTIFIED,
                               f"common Lyapunov function of degree {deg} certified for modes {', '.join(modes)} "
                               "(checker accepted it and both sector certificates); LOCAL: on the region, leaders at "
                               "their equilibrium, w = 0, any v(t) in [V_min, V_max]",
                               tuple(attempts), str(V.to_sympy()), certificate_to_json(res.certificate), side_json,
                               K, q_lo, residual)
    tried = ", ".join(str(a.degree) for a in attempts if a.status != "skipped")
    if not tried:
        why = "no degree searched: " + "; ".join(a.reason for a in attempts)
    elif all(a.status in ("infeasible", "skipped") for a in attempts):
        why = f"none found at degrees {tried} (not a proof of non-existence)"
    else:
        why = f"none certified at degrees {tried}: " + "; ".join(f"{a.degree}: {a.reason}" for a in attempts)
    return PolynomialSearch(Verdict.INCONCLUSIVE, why, tuple(attempts), None, None, side_json, K, q_lo, residual)
