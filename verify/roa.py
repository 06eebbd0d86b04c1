"""Level-set programs: largest certified region of attraction of a fixed V, smallest attracting level,
and a V-s alternation that searches V.

Every level reported as certified comes from :func:`proofs.checker.check_certificate` accepting the
certificate for exactly that (rational) level. The search first solves the level-maximising SDP (the
``roa`` obligation is affine in the level), then backs off / bisects downwards until the checker
accepts, stopping when the certified level is within ``relative_tolerance`` of the largest level the
SDP found feasible.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from fractions import Fraction

import numpy as np

from proofs.certificate import Certificate, Claim, SystemSpec
from proofs.checker import CheckResult
from proofs.claims import (
    AttractingClaimData,
    LevelClaimData,
    box_hypotheses,
    equality_constraints,
    get_claim_kind,
    state_distance,
)
from proofs.exact_psd import gram_polynomial
from proofs.polynomial import Polynomial
from proofs.verdict import Verdict, Witness
from verify.exact_rounding import significant_below
from verify.solvers import SolverOptions, SolveStatus
from verify.sos.certify import (
    CertificationResult,
    Timings,
    certify_claim,
    equilibrium_shift,
    obligation_data,
    reduction_chain,
)
from verify.sos.program import SosOptions, choose_bases, solve_psatz
from verify.sos.reductions import PsatzData, power_of_two
from verify.sos.sos_program import AffinePolynomial, SosProgram

__all__ = ["state_balancing", "RoaOptions", "LevelAttempt", "RoaResult", "roa_power", "largest_roa_level",
           "certify_roa_level", "smallest_attracting_level", "AttractingResult", "alternate_lyapunov",
           "AlternationResult"]


@dataclass(frozen=True)
class RoaOptions:
    """Options of the level searches.

    Attributes
    ----------
    relative_tolerance : float
        Stop when the certified level is within this fraction of the largest SDP-feasible level.
    max_attempts : int
        Cap on certificate attempts (back-offs plus bisection steps).
    epsilon_relative : float
        The strictness margin of the decrease identity, relative to the level.
    """

    # Clarabel given the conic data directly (no cvxpy import or canonicalisation: issue 13's start-up and per-SDP
    # time); SCS and DSOS programs still go through cvxpy
    solver: SolverOptions = SolverOptions(interface="direct")
    # a degree-2 multiplier of Vdot (with the power k of m raised to match) is tight on all test problems;
    # degree 0 is cheaper but can lose several per cent (e.g. 0.739 instead of 0.786 on a 3-state system)
    sos: SosOptions = SosOptions(multiplier_degree=2, single_program=True, sign_symmetry=True,
                                 cap_low_degree=True, closed_form_quadratic=True)
    relative_tolerance: float = 1e-3
    max_attempts: int = 14
    epsilon_relative: float = 1e-6
    backoffs: tuple[float, ...] = (2.5e-4, 1e-3, 4e-3, 1.6e-2, 6.4e-2, 0.25, 0.5, 0.75)
    seed: int | None = None
    balance_states: bool = True  # scale states by powers of two so the quadratic part of V is ~ identity
    # no silent loss: with a known upper bound, raise the multiplier degree (and with it the power k of the
    # distance) while the certified level is more than escalate_gap below it, within escalation_budget seconds
    escalate_gap: float = 1e-2
    max_multiplier_degree: int = 8
    escalation_budget: float = 120.0
    # scale: when the level SDP itself fails (time limit, numerical trouble) and nothing is certified, search
    # again with diagonally dominant Gram matrices (DSOS, linear programs); the exact check is the same
    dsos_fallback: bool = True


@dataclass(frozen=True)
class LevelAttempt:
    level: Fraction
    verdict: Verdict
    reason: str
    seconds: float


@dataclass(frozen=True)
class RoaResult:
    """Outcome of :func:`largest_roa_level` (``level`` is the certified one, or None)."""

    verdict: Verdict
    level: Fraction | None
    certificate: Certificate | None
    check: CheckResult | None
    sdp_level: float | None
    upper_bound: float | None
    attempts: tuple[LevelAttempt, ...]
    timings: Timings
    solver: str
    solver_statuses: tuple[str, ...]
    reason: str = ""
    power: int = 1
    witness: Witness | None = None
    notes: dict[str, object] = field(default_factory=dict)


def _shifted(system: SystemSpec, p: Polynomial) -> Polynomial:
    shift = {x: Polynomial.variable(system.variables, x) + e
             for x, e in zip(system.states, system.equilibrium, strict=True) if e != 0}
    return p.substitute(shift) if shift else p


def _state_degrees(system: SystemSpec, p: Polynomial) -> list[int]:
    n = len(system.states)
    return [sum(m[:n]) for m, c in p.items() if c != 0]


def distance_exponents(system: SystemSpec, V: Polynomial) -> tuple[int, ...] | None:
    """Exponents :math:`e_i` of the margin :math:`\\sum_i (x_i-x_i^*)^{2e_i}` that follow V's lowest degree.

    Along each state axis through :math:`x^*`, V's lowest power :math:`2e_i` (1 <= e_i <= 4); recast
    sin/cos states keep 1. ``None`` when every exponent is 1 (the quadratic case).
    """
    recast = {a.sin_name for a in system.angles} | {a.cos_name for a in system.angles}
    n = len(system.states)
    shifted = _shifted(system, V)
    out = []
    for i, x in enumerate(system.states):
        if x in recast:
            out.append(1)
            continue
        axis = [m[i] for m, c in shifted.items() if c != 0 and all(m[j] == 0 for j in range(n) if j != i)]
        low = min(axis, default=2)
        out.append(min(4, max(1, low // 2)))
    return None if all(e == 1 for e in out) else tuple(out)


def roa_power(system: SystemSpec, V: Polynomial, multiplier_degree: int = 0,
              exponents: tuple[int, ...] | None = None) -> int:
    """Power k of the distance :math:`d^k` in the decrease identity.

    The leading forms of :math:`d^k(V-\\gamma)` and :math:`\\sigma\\dot V` must be comparable (else the SOS
    multiplier is forced to a constant and the Gram margin to zero), and near :math:`x^*` the term
    :math:`\\gamma d^k` must vanish at least as fast as :math:`\\dot V` (a V-dot without quadratic part).
    """
    exponents = exponents or tuple(1 for _ in system.states)
    vdot = V.lie_derivative(system.dynamics, system.states)
    d_top, d_low = 2 * max(exponents), 2 * min(exponents)
    need = vdot.degree() + multiplier_degree - V.degree()
    k_top = -(-need // d_top)
    low = min(_state_degrees(system, _shifted(system, vdot)), default=2)
    k_low = -(-low // d_low)
    return min(8, max(1, k_top, k_low))


def state_balancing(system: SystemSpec, V: Polynomial) -> dict[str, Fraction]:
    """Powers of two :math:`d_i \\approx (\\partial^2 V/\\partial x_i^2 / 2)^{-1/2}` at the equilibrium.

    Substituting :math:`x_i = d_i y_i` makes the diagonal of V's quadratic part about one, which balances
    the Gram matrices; the reduction is undone exactly (:class:`~verify.sos.reductions.ScaleVariables`).
    """
    point = dict(zip(system.states, system.equilibrium, strict=True)) | {p: Fraction(0) for p in system.parameters}
    recast = {a.sin_name for a in system.angles} | {a.cos_name for a in system.angles}
    out = {}
    for x in system.states:
        if x in recast:
            continue  # s, c live on the unit circle already
        curvature = float(V.diff(x).diff(x).evaluate(point)) / 2
        if curvature > 0:
            out[x] = power_of_two(curvature**-0.5)
    return {k: v for k, v in out.items() if v != 1}


def _roa_claim(system: SystemSpec, V: Polynomial, level: Fraction, power: int,
               scaling: dict[str, Fraction] | None = None) -> Claim:
    exponents = distance_exponents(system, V)
    # weights 1/d_i^(2 e_i) make the distance m isotropic in the balanced coordinates
    weights = None
    if scaling:
        ex = exponents or tuple(1 for _ in system.states)
        weights = tuple(1 / scaling[x] ** (2 * e) if x in scaling else Fraction(1)
                        for x, e in zip(system.states, ex, strict=True))
    return Claim("roa", system, LevelClaimData(V, level, power, weights, exponents))


def certify_roa_level(system: SystemSpec, V: Polynomial, level: Fraction, options: RoaOptions = RoaOptions(),
                      power: int | None = None, reuse=None) -> CertificationResult:
    """Certify the ``roa`` claim at one rational level."""
    power = power or roa_power(system, V, options.sos.multiplier_degree, distance_exponents(system, V))
    eps = max(significant_below(float(level) * options.epsilon_relative), Fraction(1, 10**12))
    scaling = state_balancing(system, V) if options.balance_states else None
    return certify_claim(_roa_claim(system, V, level, power, scaling), options.solver, options.sos,
                         epsilons={"decrease": eps}, state_scaling=scaling, reuse=reuse, seed=options.seed)


def _max_level_sdp(system: SystemSpec, V: Polynomial, power: int, options: RoaOptions):
    """Solve max gamma s.t. m(V - gamma) - sigma*Vdot - ... is SOS (eps = 0)."""
    kind = get_claim_kind("roa")
    scaling = state_balancing(system, V) if options.balance_states else None
    ob1 = kind.obligations(system, _roa_claim(system, V, Fraction(1), power, scaling).data)[1]
    ob2 = kind.obligations(system, _roa_claim(system, V, Fraction(2), power, scaling).data)[1]
    direction = ob2.target - ob1.target  # d/dgamma of the target: affine in the level
    base = replace(ob1, target=ob1.target - direction)
    shift = equilibrium_shift(_roa_claim(system, V, Fraction(1), power))
    chain, data = reduction_chain(obligation_data(base, direction, len(system.states)), scaling, shift)
    return solve_psatz(data, "level", options.solver, options.sos)


def relative_gap(level: Fraction | None, upper_bound: float | None) -> float | None:
    """:math:`1 - \\gamma/\\bar\\gamma` (1 when nothing is certified); None without an upper bound."""
    if upper_bound is None or upper_bound <= 0:
        return None
    return 1.0 if level is None else max(0.0, 1.0 - float(level) / upper_bound)


def largest_roa_level(system: SystemSpec, V: Polynomial, options: RoaOptions = RoaOptions(),
                      upper_bound: float | None = None) -> RoaResult:
    """Largest :math:`\\gamma` with :math:`\\{V\\le\\gamma\\}\\setminus\\{x^*\\} \\subset \\{\\dot V<0\\}`, certified.

    Parameters
    ----------
    upper_bound : float, optional
        A known upper bound (e.g. from :mod:`verify.falsify`), used when the level SDP fails, and to
        decide whether to raise the multiplier degree (:func:`escalate_roa_level`).
    """
    first = _largest_roa_level_fixed(system, V, options, upper_bound)
    # an infeasible SDP stays infeasible in the smaller DD cone: only solver trouble (limits, numerics) falls back
    trouble = first.sdp_level is None and not any("infeasible" in s.lower() for s in first.solver_statuses[:1])
    if (first.verdict is not Verdict.CERTIFIED and trouble and options.dsos_fallback
            and options.sos.gram_cone == "psd"):
        dd = _largest_roa_level_fixed(system, V, replace(options, sos=replace(options.sos, gram_cone="dd")),
                                      upper_bound)
        if dd.verdict is Verdict.CERTIFIED:
            first = replace(dd, notes=dd.notes | {"dsos_fallback": f"the SOS level program failed "
                                                                   f"({first.reason}); DSOS certified"})
    if upper_bound is None:
        return first
    return escalate_roa_level(system, V, options, upper_bound, first)


def escalate_roa_level(system: SystemSpec, V: Polynomial, options: RoaOptions, upper_bound: float,
                       first: RoaResult) -> RoaResult:
    """Raise the multiplier degree by 2 (the power k follows) while the gap to ``upper_bound`` exceeds
    ``options.escalate_gap``, within ``options.escalation_budget`` seconds; the best certified result wins.

    ``notes`` of the result record the degrees tried, the degree used and the remaining gap.
    """
    start = time.perf_counter()
    best = first
    tried = [(options.sos.multiplier_degree, None if first.level is None else float(first.level))]
    # the Positivstellensatz forms tried in turn: multiplier degree + 2, + 4, ... (the power k follows the
    # degree), then all multiplier degrees (not only those that balance the target's lowest form)
    variants = [replace(options.sos, multiplier_degree=degree)
                for degree in range(options.sos.multiplier_degree + 2, options.max_multiplier_degree + 1, 2)]
    if options.sos.low_degree_multipliers:
        variants.append(replace(options.sos, low_degree_multipliers=False))
    spent = first.timings.total
    chosen = options.sos
    for sos in variants:
        if (relative_gap(best.level, upper_bound) or 0.0) <= options.escalate_gap:
            break
        # the next form costs at least as much as the last one: stop if that would exceed the budget
        if time.perf_counter() - start + spent > options.escalation_budget:
            break
        t = time.perf_counter()
        res = _largest_roa_level_fixed(system, V, replace(options, sos=sos), upper_bound)
        spent = time.perf_counter() - t
        tried.append((sos.multiplier_degree, None if res.level is None else float(res.level)))
        if res.level is not None and (best.level is None or res.level > best.level):
            best, chosen = res, sos
    notes = dict(best.notes) | {"multiplier_degree": chosen.multiplier_degree, "degrees_tried": tried,
                                "all_multiplier_degrees": not chosen.low_degree_multipliers,
                                "gap": relative_gap(best.level, upper_bound)}
    total = replace(best.timings, total=first.timings.total + time.perf_counter() - start)
    return replace(best, notes=notes, timings=total, upper_bound=upper_bound)


def _largest_roa_level_fixed(system: SystemSpec, V: Polynomial, options: RoaOptions,
                             upper_bound: float | None) -> RoaResult:
    start = time.perf_counter()
    power = roa_power(system, V, options.sos.multiplier_degree, distance_exponents(system, V))
    statuses: list[str] = []
    total = Timings()
    attempts: list[LevelAttempt] = []
    sdp = _max_level_sdp(system, V, power, options)
    statuses.append(sdp.backend.raw_status)
    total = total + Timings(sdp.build_seconds, sdp.backend.solve_seconds, 0.0, 0.0)
    sdp_level = sdp.objective if sdp.backend.status is SolveStatus.SOLVED else None
    top = sdp_level if sdp_level is not None and sdp_level > 0 else upper_bound
    if upper_bound is not None and top is not None:
        top = min(top, upper_bound)
    reuse: dict = {}
    best: CertificationResult | None = None
    best_level: Fraction | None = None
    last_reason = ""

    def attempt(level: Fraction) -> CertificationResult:
        nonlocal total
        t = time.perf_counter()
        res = certify_roa_level(system, V, level, options, power, reuse)
        total = total + replace(res.timings, total=0.0)
        statuses.extend(res.solver_statuses)
        attempts.append(LevelAttempt(level, res.verdict, res.reason, time.perf_counter() - t))
        if res.verdict is Verdict.CERTIFIED and res.certificate is not None and "V_positive" not in reuse:
            vp = res.certificate.identity("V_positive")
            if vp is not None:
                reuse["V_positive"] = vp
        return res

    if top is None or top <= 0:
        # no level SDP and no upper bound: grow the level geometrically until certification fails
        level = Fraction(1, 2**10)
        while len(attempts) < options.max_attempts and level <= 2**20:
            res = attempt(level)
            if res.verdict is not Verdict.CERTIFIED:
                last_reason = res.reason
                break
            best, best_level = res, level
            level *= 4
        if best_level is None:
            total = replace(total, total=time.perf_counter() - start)
            return RoaResult(Verdict.INCONCLUSIVE, None, None, None, sdp_level, upper_bound, tuple(attempts), total,
                             options.solver.solver, tuple(statuses),
                             f"level SDP failed ({sdp.backend.raw_status}); no level certified: {last_reason}", power)
        top = float(level)
    failed_above: float = top
    for backoff in options.backoffs if best_level is None else ():
        if len(attempts) >= options.max_attempts:
            break
        level = significant_below(top * (1 - backoff), 7)
        res = attempt(level)
        if res.verdict is Verdict.CERTIFIED:
            best, best_level = res, level
            break
        failed_above = float(level)
        last_reason = res.reason
        if res.reason.startswith("V_positive"):
            break  # V itself is not certifiably positive definite: no level will do
    # bisect between the certified level and the lowest failed one, to the tolerance
    while best_level is not None and len(attempts) < options.max_attempts:
        if (failed_above - float(best_level)) <= options.relative_tolerance * top:
            break
        mid = significant_below((float(best_level) + failed_above) / 2, 7)
        if mid <= best_level:
            break
        res = attempt(mid)
        if res.verdict is Verdict.CERTIFIED:
            best, best_level = res, mid
        else:
            failed_above = float(mid)
    total = replace(total, total=time.perf_counter() - start)
    if best is None:
        return RoaResult(Verdict.INCONCLUSIVE, None, None, None, sdp_level, upper_bound, tuple(attempts), total,
                         options.solver.solver, tuple(statuses), f"no level certified; last: {last_reason}", power)
    return RoaResult(Verdict.CERTIFIED, best_level, best.certificate, best.check, sdp_level, upper_bound,
                     tuple(attempts), total, options.solver.solver, tuple(statuses), "", power,
                     notes={"multiplier_degree": options.sos.multiplier_degree,
                            "reductions": reductions_used(best, options.sos)})


def reductions_used(res: CertificationResult, sos: SosOptions) -> dict[str, object]:
    """What shaped the SOS programs of a certification (for reports): bases, symmetry, Gram blocks."""
    sizes = [p.sizes for a in res.attempts for p in a.programs if p.sizes]
    grams = [g for s in sizes for g in s.get("gram_sizes", [])]
    return {"newton_polytope": sos.newton_reduction, "low_degree_multipliers": sos.low_degree_multipliers,
            "sign_symmetries": max((int(s.get("sign_symmetries", 0)) for s in sizes), default=0),
            "gram_blocks": len(grams), "largest_gram_block": max(grams, default=0),
            "programs": len(sizes) + 1, "single_program": sos.single_program, "gram_cone": sos.gram_cone}


@dataclass(frozen=True)
class AttractingResult:
    verdict: Verdict
    level: Fraction | None
    outer_level: Fraction
    certificate: Certificate | None
    attempts: tuple[LevelAttempt, ...]
    timings: Timings
    reason: str = ""


def smallest_attracting_level(system: SystemSpec, V: Polynomial, outer_level: Fraction,
                              options: RoaOptions = RoaOptions(), lower: float = 0.0) -> AttractingResult:
    """Smallest :math:`\\gamma` such that :math:`\\dot V \\le -\\varepsilon` on :math:`\\gamma \\le V \\le R`
    for all parameters in the box (ultimate bound), by bisection; each level is checked exactly."""
    start = time.perf_counter()
    attempts: list[LevelAttempt] = []
    total = Timings()
    best: CertificationResult | None = None
    best_level: Fraction | None = None
    hi, lo = float(outer_level), lower
    reuse: dict = {}

    def attempt(level: Fraction) -> CertificationResult:
        nonlocal total
        t = time.perf_counter()
        claim = Claim("attracting", system, AttractingClaimData(V, level, outer_level))
        res = certify_claim(claim, options.solver, options.sos, reuse=reuse, seed=options.seed)
        total = total + replace(res.timings, total=0.0)
        attempts.append(LevelAttempt(level, res.verdict, res.reason, time.perf_counter() - t))
        if res.verdict is Verdict.CERTIFIED and res.certificate is not None:
            reuse.setdefault("V_positive", res.certificate.identity("V_positive"))
        return res

    # first: is anything below the outer level attracting?
    candidate = significant_below(hi * (1 - 1e-3), 7)
    res = attempt(candidate)
    if res.verdict is not Verdict.CERTIFIED:
        return AttractingResult(Verdict.INCONCLUSIVE, None, outer_level, None, tuple(attempts),
                                replace(total, total=time.perf_counter() - start), res.reason)
    best, best_level, hi = res, candidate, float(candidate)
    while len(attempts) < options.max_attempts and hi - lo > options.relative_tolerance * hi:
        mid = significant_below((lo + hi) / 2, 7)
        if mid <= 0:
            break
        res = attempt(mid)
        if res.verdict is Verdict.CERTIFIED:
            best, best_level, hi = res, mid, float(mid)
        else:
            lo = float(mid)
    return AttractingResult(Verdict.CERTIFIED, best_level, outer_level, best.certificate, tuple(attempts),
                            replace(total, total=time.perf_counter() - start))


@dataclass(frozen=True)
class AlternationResult:
    """Best exactly-certified result of :func:`alternate_lyapunov` and the history of sizes."""

    result: RoaResult
    V: Polynomial
    history: tuple[tuple[float, float], ...]  # (certified level, sampled volume fraction) per accepted V


def _sample_points(system: SystemSpec, count: int, radius: float, seed: int):
    rng = np.random.default_rng(seed)
    eq = dict(zip(system.states, system.equilibrium, strict=True))
    cols: dict[str, object] = {}
    for a in system.angles:
        th = rng.uniform(-np.pi, np.pi, count)
        cols[a.sin_name], cols[a.cos_name] = np.sin(th), np.cos(th)
    for x in system.states:
        if x not in cols:
            cols[x] = float(eq[x]) + rng.uniform(-radius, radius, count)
    for p, (lo, hi) in zip(system.parameters, system.parameter_box, strict=True):
        cols[p] = np.full(count, float(lo + hi) / 2)
    return [cols[v] for v in system.variables]


def _volume_fraction(V: Polynomial, level: float, points) -> float:
    return float(np.mean(np.asarray(V.evaluate_generic(points, float)) <= level))


def alternate_lyapunov(system: SystemSpec, V0: Polynomial, options: RoaOptions = RoaOptions(),
                       iterations: int = 4, radius: float = 2.0, samples: int = 20000) -> AlternationResult:
    r"""V-s alternation ("searched V"), every accepted step certified exactly.

    1. fixed V: :func:`largest_roa_level` gives the level :math:`\gamma` and the multiplier
       :math:`\sigma` of :math:`\dot V \ge 0` (from the certificate);
    2. fixed :math:`\sigma, \gamma`: search V with the same monomial support (and :math:`V(x^*) = 0`)
       keeping :math:`m^k(V-\gamma) - \sigma \dot V` and :math:`V - \epsilon m` SOS while minimising
       the mean of V over sample points around :math:`x^*` (which enlarges :math:`\{V \le \gamma\}`);
    3. round V to rationals and go to 1; keep the V whose certified sublevel set covers the most sample
       points. The search steps are numeric only; what is returned is certified by the checker.
    """
    points = _sample_points(system, samples, radius, options.seed or 0)
    best = largest_roa_level(system, V0, options)
    if best.verdict is not Verdict.CERTIFIED:
        return AlternationResult(best, V0, ())
    best_v = V0
    best_size = _volume_fraction(V0, float(best.level), points)
    history = [(float(best.level), best_size)]
    current, current_res = V0, best
    eq_point = dict(zip(system.states, system.equilibrium, strict=True)) | {p: Fraction(0) for p in system.parameters}
    for _ in range(iterations):
        ident = current_res.certificate.identity("decrease")
        sigma = next((t for t in ident.sos if t.multiplies == "Vdot_nonneg"), None)
        if sigma is None:
            break
        s_poly = gram_polynomial(system.variables, sigma.basis, sigma.gram)
        level = current_res.level
        mk = state_distance(system, current_res.certificate.claim.data.weights) ** current_res.power
        monos = [m for m, _ in current.items()]
        basis_polys = [Polynomial.monomial(system.variables, m) for m in monos]
        eps = 1e-6 * float(level)
        prog = SosProgram(system.variables)
        candidate_v, cols = prog.new_free(basis_polys)
        # decrease: sum_j c_j (m^k x^j - s * Lie(x^j)) - (level + eps) m^k = SOS + box + equalities
        dec_polys = [mk * b - s_poly * b.lie_derivative(system.dynamics, system.states) for b in basis_polys]
        decrease = (AffinePolynomial.linear(system.variables, cols, dec_polys)
                    - AffinePolynomial.constant(mk).scale(float(level) + eps))
        others = box_hypotheses(system)
        eqs = equality_constraints(system)
        probe_target = sum(dec_polys, mk)
        dec_bases = choose_bases(PsatzData("alt", system.variables, probe_target, mk, others, eqs,
                                           n_states=len(system.states)), options.sos)
        prog.add_psatz(decrease, dec_bases, others, eqs)
        m1 = state_distance(system)
        pos_bases = choose_bases(PsatzData("altpos", system.variables, sum(basis_polys[1:], basis_polys[0]) + m1,
                                           m1, (), eqs, n_states=len(system.states)), options.sos)
        prog.add_psatz(candidate_v - AffinePolynomial.constant(m1).scale(1e-3), pos_bases, (), eqs)
        prog.add_linear_eq({j: float(b.evaluate(eq_point)) for j, b in zip(cols, basis_polys, strict=True)}, 0.0)
        weights = [float(np.mean(b.evaluate_generic(points, float))) for b in basis_polys]
        prog.set_objective(dict(zip(cols, weights, strict=True)), "minimize")
        out = prog.solve(options.solver)
        if out.values is None:
            break
        terms = dict(zip(monos, out.coefficients(cols, 10**6), strict=True))
        candidate = Polynomial(system.variables, terms)
        candidate = candidate - candidate.evaluate(eq_point)  # V(x*) = 0 exactly
        res = largest_roa_level(system, candidate, options)
        if res.verdict is not Verdict.CERTIFIED:
            break
        size = _volume_fraction(candidate, float(res.level), points)
        history.append((float(res.level), size))
        current, current_res = candidate, res
        if size >= best_size:
            best, best_v, best_size = res, candidate, size
        else:
            break  # the sampled region shrank: stop (the best certified V so far is kept)
    return AlternationResult(best, best_v, tuple(history))
