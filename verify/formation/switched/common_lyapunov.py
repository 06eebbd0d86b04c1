"""The common-Lyapunov search over the follower's modes, and the proofs that none can exist.

:func:`common_lyapunov_search` first decides whether the modes share the desired equilibrium x* (interval
enclosures of each mode's field there); a mode that moves x* proves that no common Lyapunov function with
its minimum at x* exists (:class:`~.results.NonExistenceWitness`, re-evaluated by
:func:`recheck_nonexistence`). Otherwise the exact polynomial recast is searched
(:func:`.polynomial_search.polynomial_search`); the linear parts are reported beside it.
"""

from __future__ import annotations

import time
from fractions import Fraction

from hybrid.formation import Formation
from proofs.verdict import Verdict
from verify.lmi import common_quadratic_lyapunov
from verify.solvers import SolverOptions

from ..exact import to_fraction
from .backends import IV_PREC, rational_mid
from .enclosures import goal_error, interval_jacobian, mode_offsets
from .polynomial_search import PolynomialSearch, polynomial_search
from .problem import FollowerProblem, bearing_of, follower_problem, leader_following_modes
from .recast import SOS_PARAMS, SOS_STATES, ssc_recast
from .results import COORDS, CommonLyapunovResult, ModeOffset, NonExistenceWitness, SosAttempt, SosRegion

__all__ = ["common_lyapunov_search", "recheck_nonexistence"]


def common_lyapunov_search(formation: Formation, degrees: tuple[int, ...] = (2, 4), follower: str | None = None,
                           v: Fraction | None = None, use_eq19: bool = True, modes: tuple[str, ...] | None = None,
                           solver=None, region: SosRegion | None = None,
                           max_basis: int | None = 60) -> CommonLyapunovResult:
    """Shared-equilibrium test, a common SOS Lyapunov function of the exact recast, and the linear parts.

    1. Every leader-following mode's field at x* is enclosed by intervals. If some mode provably moves x*,
       no common Lyapunov function with its minimum at x* exists (``nonexistence`` holds the witnesses,
       re-evaluable with :func:`recheck_nonexistence`); the polynomial search is then skipped (vacuous).
    2. Otherwise the modes' exact polynomial recast (:func:`polynomial_search`, SSC modes) is searched for
       a common V of each degree in ``degrees`` (in order, stopping at the first certified one) on
       ``region``; CERTIFIED only when :func:`proofs.checker.check_certificate` accepts the certificates.
    3. As before, ``linear_parts``: a common quadratic V for the rational midpoints of the interval
       Jacobians at ``v`` (default midpoint of ``[V_min, V_max]``), ``w = 0``, via
       :func:`verify.lmi.common_quadratic_lyapunov` (degree 2 only; other degrees reported as not searched).

    ``max_basis`` caps the size of sigma_0's basis per decrease identity (the SDP's cost); a degree whose
    program is larger is skipped and reported so (``None``: no cap). On the SSC recast degree 2 has 27,
    degree 4 has 83.
    """
    t0 = time.perf_counter()
    prob, _ = follower_problem(formation, follower, use_eq19)
    use, _ = leader_following_modes(prob)
    if modes is not None:
        use = [m for m in use if m in modes]
    A = formation.assumptions
    v = v if v is not None else (to_fraction(A.V_min) + to_fraction(A.V_max)) / 2
    offsets = mode_offsets(prob, use, v)
    goals = tuple((m, g) for m in use if (g := goal_error(prob, m)) is not None)
    shared = not any(o.moves_equilibrium for o in offsets)
    movers = [o for o in offsets if o.moves_equilibrium]
    if shared:
        verdict, reason = Verdict.INCONCLUSIVE, "all modes fix x* (as far as intervals tell); see linear_parts"
    else:
        parts = []
        for o in movers:
            comp = max(range(3), key=lambda k: min(abs(o.offset[k][0]), abs(o.offset[k][1])))
            parts.append(f"{o.mode} ({o.controller}): d{COORDS[comp]}/dt at x* in "
                         f"[{o.offset[comp][0]:.6g}, {o.offset[comp][1]:.6g}]")
        gtxt = "; ".join(f"uncontrolled SSC error at {m}'s SBC goal in [{g[0]:.6g}, {g[1]:.6g}]" for m, g in goals)
        verdict = Verdict.REFUTED
        reason = ("the modes do not share the desired equilibrium x*: " + "; ".join(parts) +
                  (f" ({gtxt})" if gtxt else "") + ". A function with its minimum at x* cannot decrease along a "
                  "mode that moves x*, so no common Lyapunov function of any degree exists for the nonlinear modes.")
    solver = solver or SolverOptions()
    mats = []
    for m in use:
        _, jac = interval_jacobian(prob, m, v, Fraction(0))
        mats.append([[rational_mid(a).limit_denominator(10**12) for a in row] for row in jac])
    linear, P = [], None
    for deg in degrees:
        if deg == 2:
            res = common_quadratic_lyapunov(mats, solver)
            if res.certification is not None:
                # the checker accepted a claim about the rounded Jacobians: a linearisation, so LINEARISED
                linear.append((2, Verdict.LINEARISED.value if res.certification.verdict is Verdict.CERTIFIED
                               else res.certification.verdict.value,
                               res.certification.reason or "exact checker accepted the common_lyapunov claim"
                               " for the rounded Jacobians"))
                if res.certification.verdict is Verdict.CERTIFIED:
                    P = res.P
            else:
                linear.append((2, Verdict.INCONCLUSIVE.value, f"LMI {res.raw_status}; rounded P not PD or no P"))
        else:
            linear.append((deg, Verdict.INCONCLUSIVE.value, "not searched: the engine has no common-V search of "
                           "this degree; irrelevant for the nonlinear modes when x* is not shared"))
    region = region or SosRegion()
    witnesses = _nonexistence(prob, offsets, v)
    if witnesses:
        why = (f"skipped: non-existence is proved ({len(witnesses)} witness(es)); a search could only fail")
        poly = PolynomialSearch(Verdict.REFUTED, why, tuple(SosAttempt(d, "skipped", why) for d in degrees))
    else:
        poly = polynomial_search(prob, list(use), region, degrees, solver, max_basis)
        witnesses = poly.witnesses
        verdict = poly.verdict
        if poly.verdict is Verdict.INCONCLUSIVE:
            reason = f"{reason}; polynomial search: {poly.reason}"
        else:
            reason = poly.reason
    produced = (f"interval offsets at x* ({IV_PREC} bits, v = {v}, w = 0); polynomial search at degrees {degrees} "
                f"on |e| <= {region.e_l}, cos e_theta >= {region.cos_min} with {solver.solver} "
                "(V search, then verify.sos.certify_claim + proofs.checker); linear parts via verify.lmi")
    searched = any(a.status != "skipped" for a in poly.attempts)
    return CommonLyapunovResult(verdict, reason, shared, tuple(offsets), goals, tuple(linear), P, v, COORDS,
                                solver.solver, time.perf_counter() - t0, witnesses, poly.attempts,
                                poly.verdict.value if searched else "skipped", poly.reason, region,
                                SOS_STATES + SOS_PARAMS, poly.V, poly.certificate, poly.side_certificates,
                                poly.sector_K, poly.recast_residual, produced)


def recheck_nonexistence(formation: Formation, witness: NonExistenceWitness, follower: str | None = None,
                         use_eq19: bool = True) -> bool:
    """Re-evaluate a :class:`NonExistenceWitness` from scratch: True iff ``f_mode(x*)`` provably is not 0."""
    prob, _ = follower_problem(formation, follower, use_eq19)
    if witness.kind == "unstable_mode":
        rc, _ = ssc_recast(prob, [witness.mode])
        return rc is not None and rc.gains[0][1] <= 0
    off, _ = interval_jacobian(prob, witness.mode, witness.v, Fraction(0))
    return any(o.a > 0 or o.b < 0 for o in off)


def _nonexistence(prob: FollowerProblem, offsets: list[ModeOffset], v: Fraction) -> tuple[NonExistenceWitness, ...]:
    f = prob.formation
    out = []
    for o in offsets:
        if not o.moves_equilibrium:
            continue
        comp = max(range(3), key=lambda k: min(abs(o.offset[k][0]), abs(o.offset[k][1])))
        goal = None
        g = goal_error(prob, o.mode)
        if g is not None:
            point = bearing_of(f.controller(f.mode(o.mode).controller_of(prob.follower)))
            # the SBC goal: its own separation exact (error 0), the other SSC separation off by g, e_theta = 0
            goal = ((0.0, 0.0), g, (0.0, 0.0)) if point.leader == prob.leaders[0] else (g, (0.0, 0.0), (0.0, 0.0))
        argument = (f"x* = 0 (shared errors {COORDS}) is the equilibrium of the desired mode {f.desired_mode}; "
                    f"{o.mode} moves it: d{COORDS[comp]}/dt at x* lies in [{o.offset[comp][0]:.6g}, "
                    f"{o.offset[comp][1]:.6g}] (v = {v}, w = 0). If V(x*) = 0 < V(x) for x != x* and dV/dt <= 0 "
                    f"along {o.mode} near x*, the {o.mode}-solution from x* (which leaves x*) would have "
                    "0 < V(x(t)) <= V(x*) = 0: impossible. So no common Lyapunov function of any degree exists.")
        out.append(NonExistenceWitness(o.mode, o.controller, v, (Fraction(0),) * 3, o.offset, COORDS[comp], goal,
                                       f.desired_mode, argument))
    return tuple(out)
