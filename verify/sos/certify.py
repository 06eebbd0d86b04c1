"""From a claim to a checked certificate: obligations -> reductions -> SOS programs -> rationals -> checker.

A CERTIFIED verdict is returned only when :func:`proofs.checker.check_certificate` accepts the
assembled certificate; any solver trouble or checker rejection gives INCONCLUSIVE with the reason.
"""

from __future__ import annotations

import math
import platform
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from fractions import Fraction

import numpy as np

from proofs.certificate import Certificate, Claim, FreeTerm, Identity, Provenance, SosTerm
from proofs.checker import CheckResult, check_certificate
from proofs.claims import Obligation, get_claim_kind
from proofs.exact_psd import gram_polynomial, project_gram
from proofs.polynomial import Polynomial
from proofs.verdict import Verdict
from verify.exact_rounding import significant_below
from verify.solvers import SolverOptions, SolveStatus, clarabel_backend, scs_backend
from verify.sos.exact_projection import exact_correction
from verify.sos.program import ProgramResult, SosOptions, solve_psatz
from verify.sos.reductions import (
    NormalizeCoefficients,
    PsatzData,
    RawSolution,
    ReductionChain,
    ScaleVariables,
    Translate,
)

__all__ = ["Timings", "ObligationAttempt", "CertificationResult", "obligation_data", "solve_obligation",
           "certify_claim", "provenance_for", "EPSILON_MAXIMIZE", "reduction_chain",
           "equilibrium_shift", "quadratic_form_solution"]

EPSILON_MAXIMIZE = "maximize"


@dataclass(frozen=True)
class Timings:
    """Wall-clock seconds: building programs, inside the solver, exact checking, everything."""

    build: float = 0.0
    solve: float = 0.0
    check: float = 0.0
    total: float = 0.0

    def __add__(self, other: Timings) -> Timings:
        return Timings(self.build + other.build, self.solve + other.solve, self.check + other.check,
                       self.total + other.total)


@dataclass(frozen=True)
class ObligationAttempt:
    """One obligation's numeric search: the programs solved and the resulting identity (if any)."""

    name: str
    identity: Identity | None
    programs: tuple[ProgramResult, ...]
    reason: str = ""

    @property
    def build_seconds(self) -> float:
        return sum(p.build_seconds for p in self.programs)

    @property
    def solve_seconds(self) -> float:
        return sum(p.backend.solve_seconds for p in self.programs)


@dataclass(frozen=True)
class CertificationResult:
    """Outcome of :func:`certify_claim` (how it was produced is in ``attempts`` and ``timings``)."""

    verdict: Verdict
    claim: Claim
    certificate: Certificate | None
    check: CheckResult | None
    attempts: tuple[ObligationAttempt, ...]
    timings: Timings
    reason: str = ""
    solver: str = ""
    solver_statuses: tuple[str, ...] = field(default_factory=tuple)


def obligation_data(ob: Obligation, level_direction=None, n_states: int | None = None) -> PsatzData:
    return PsatzData(ob.name, ob.target.variables, ob.target, ob.margin, ob.hypotheses, ob.equalities,
                     level_direction, n_states)


def reduction_chain(data: PsatzData, state_scaling: Mapping[str, Fraction] | None,
                    shift: Mapping[str, Fraction] | None = None) -> tuple[ReductionChain, PsatzData]:
    """The reductions applied before a program is solved (translate the equilibrium to the origin, scale the
    states, normalise the coefficients) and the reduced data; the chain inverts the solution."""
    steps: list = []
    if shift and any(v != 0 for v in shift.values()):
        step_t = Translate(tuple((k, v) for k, v in shift.items() if v != 0))
        steps.append(step_t)
        data = step_t.apply(data)
    if state_scaling and any(v != 1 for v in state_scaling.values()):
        step = ScaleVariables(tuple(sorted(state_scaling.items())))
        steps.append(step)
        data = step.apply(data)
    norm = NormalizeCoefficients.for_data(data)
    steps.append(norm)
    return ReductionChain(tuple(steps)), norm.apply(data)


def exact_identity(data: PsatzData, sol: RawSolution) -> RawSolution | None:
    """Make the rounded identity hold exactly by projecting sigma_0's Gram (as the checker would).

    Needed before inverting a :class:`Translate`, and harmless otherwise. ``None`` if impossible.
    """
    level = sol.level
    residual = data.target - data.margin.scale(sol.epsilon)
    if data.level_direction is not None and level is not None:
        residual = residual + data.level_direction.scale(level)
    hyps = dict(data.hypotheses)
    eqs = dict(data.equalities)
    sigma0 = None
    for name, basis, gram in sol.sos:
        if name == "1":
            sigma0 = (basis, gram)
            continue
        residual = residual - gram_polynomial(data.variables, basis, gram) * hyps[name]
    for name, p in sol.free:
        residual = residual - p * eqs[name]
    if sigma0 is None:
        return sol if residual.is_zero() else None
    projected = project_gram(data.variables, sigma0[0], sigma0[1], residual)
    if projected.gram is None:
        return exact_correction(data, sol)  # rounding of free multipliers left unreachable monomials
    sos = tuple((n, b, projected.gram if n == "1" else g) for n, b, g in sol.sos)
    return replace(sol, sos=sos)


def quadratic_form_solution(data: PsatzData) -> RawSolution | None:
    """The identity :math:`t - \\varepsilon e = z^T G z` over the linear monomials when the target and the margin
    are quadratic forms and nothing else enters (no hypotheses, equalities or level): G is then unique, and
    :math:`\\varepsilon` is half the smallest eigenvalue of :math:`t`'s matrix relative to :math:`e`'s, rounded
    down; ``None`` when that does not apply or the form is not positive definite. (No SDP; the checker decides.)
    """
    if data.hypotheses or data.equalities or data.level_direction is not None or data.margin.is_zero():
        return None
    polys = (data.target, data.margin)
    if any(sum(m) != 2 for p in polys for m, c in p.items() if c != 0):
        return None
    n = len(data.variables)
    used = sorted({i for p in polys for m, c in p.items() if c != 0 for i in range(n) if m[i]})
    basis = tuple(tuple(int(k == i) for k in range(n)) for i in used)

    def matrix(p: Polynomial) -> list[list[Fraction]]:
        out = [[Fraction(0)] * len(used) for _ in used]
        for a, i in enumerate(used):
            for b, j in enumerate(used):
                mono = tuple(int(k == i) + int(k == j) for k in range(n))
                out[a][b] = p.coefficient(mono) if i == j else p.coefficient(mono) / 2
        return out

    t, e = matrix(data.target), matrix(data.margin)
    try:
        lower = np.linalg.cholesky(np.array(e, dtype=float))
        inv = np.linalg.inv(lower)
        smallest = float(np.linalg.eigvalsh(inv @ np.array(t, dtype=float) @ inv.T).min())
    except np.linalg.LinAlgError:
        return None
    if not smallest > 0:
        return None
    eps = Fraction(math.floor(smallest / 2 * 2**40), 2**40)
    if eps <= 0:
        return None
    gram = tuple(tuple(t[a][b] - eps * e[a][b] for b in range(len(used))) for a in range(len(used)))
    return RawSolution(eps, (("1", basis, gram),), ())


def identity_from_solution(name: str, sol: RawSolution) -> Identity:
    return Identity(name, sol.epsilon, tuple(SosTerm(n, b, g) for n, b, g in sol.sos),
                    tuple(FreeTerm(n, p) for n, p in sol.free))


def solve_obligation(ob: Obligation, solver: SolverOptions, sos: SosOptions,
                     epsilon: Fraction | str = EPSILON_MAXIMIZE,
                     state_scaling: Mapping[str, Fraction] | None = None,
                     shift: Mapping[str, Fraction] | None = None, n_states: int | None = None) -> ObligationAttempt:
    """Search multipliers for one obligation with a fixed claim (so a fixed level).

    With ``epsilon="maximize"`` (strict obligations) a first program maximises :math:`\\varepsilon`, then
    half of it (rounded down to a short rational) is fixed and a second program maximises the Gram margin;
    with ``sos.single_program`` one program maximises the margin with epsilon tied to it.
    """
    chain, data = reduction_chain(obligation_data(ob, None, n_states), state_scaling, shift)
    programs: list[ProgramResult] = []
    if sos.closed_form_quadratic and ob.strict and epsilon == EPSILON_MAXIMIZE:
        closed = quadratic_form_solution(data)
        if closed is not None:
            sol = chain.invert(closed, data.variables)
            return ObligationAttempt(ob.name, identity_from_solution(ob.name, sol), ())
    if not ob.strict:
        eps = Fraction(0)
    elif isinstance(epsilon, Fraction):
        eps = epsilon
    elif sos.single_program:
        eps = None  # one program: epsilon tied to the Gram margin, half of it kept as the identity's epsilon
    else:
        first = solve_psatz(data, "epsilon", solver, sos)
        programs.append(first)
        if first.backend.status is not SolveStatus.SOLVED or first.objective is None or first.objective <= 0:
            why = first.message or f"no positive epsilon (max {first.objective})"
            return ObligationAttempt(ob.name, None, tuple(programs), why)
        eps = significant_below(first.objective / 2)
    result = solve_psatz(data, "margin" if eps is not None else "margin_epsilon", solver, sos, epsilon=eps or 0)
    programs.append(result)
    if eps is None and result.solution is not None and result.solution.epsilon <= 0:
        return ObligationAttempt(ob.name, None, tuple(programs), f"no positive epsilon (max {result.objective:.3g})")
    if result.backend.status is SolveStatus.INACCURATE and solver.retry_other:
        # numerical trouble of one interior-point method: one retry with the other backend (checker decides)
        other = replace(solver, solver="scs" if solver.solver == "clarabel" else "clarabel", retry_other=False)
        result = solve_psatz(data, "margin" if eps is not None else "margin_epsilon", other, sos,
                             epsilon=eps or 0, bases=result.bases)
        programs.append(result)
    if result.solution is None:
        return ObligationAttempt(ob.name, None, tuple(programs), result.message)
    if result.objective is not None and result.objective < 0:
        return ObligationAttempt(ob.name, None, tuple(programs), f"negative Gram margin {result.objective:.3g}")
    exact = exact_identity(data, result.solution)
    if exact is None:
        return ObligationAttempt(ob.name, None, tuple(programs), "rounded identity cannot be made exact")
    sol = chain.invert(exact, data.variables)
    return ObligationAttempt(ob.name, identity_from_solution(ob.name, sol), tuple(programs))


def equilibrium_shift(claim: Claim) -> dict[str, Fraction]:
    """Translate the equilibrium to the origin (Gram margins are impossible where sigma_0 must vanish)."""
    return {x: e for x, e in zip(claim.system.states, claim.system.equilibrium, strict=True) if e != 0}


def provenance_for(solver: SolverOptions, statuses: tuple[str, ...], timings: Timings, seed: int | None,
                   notes: Mapping[str, object] | None = None) -> Provenance:
    version = clarabel_backend.version() if solver.solver == "clarabel" else scs_backend.version()
    # cvxpy's version when the programs went through it (it is not imported by the direct Clarabel interface)
    cvxpy = sys.modules.get("cvxpy")
    versions = {"python": platform.python_version()} | ({"cvxpy": cvxpy.__version__} if cvxpy else {})
    return Provenance(solver.solver, ",".join(statuses), versions | {solver.solver: version},
                      {"build": round(timings.build, 4), "solve": round(timings.solve, 4),
                       "check": round(timings.check, 4)}, seed, dict(notes or {}))


def certify_claim(claim: Claim, solver: SolverOptions | None = None, sos: SosOptions | None = None,
                  epsilons: Mapping[str, Fraction | str] | None = None,
                  state_scaling: Mapping[str, Fraction] | None = None,
                  reuse: Mapping[str, Identity] | None = None, seed: int | None = None) -> CertificationResult:
    """Search a certificate for ``claim`` and hand it to the exact checker.

    Parameters
    ----------
    epsilons : mapping obligation name -> Fraction or ``"maximize"``
    reuse : mapping obligation name -> Identity
        Identities already found for obligations that do not depend on what changed (e.g. ``V_positive``
        during a level bisection); they are re-checked by the checker like everything else.
    """
    solver = solver or SolverOptions()
    sos = sos or SosOptions()
    epsilons = epsilons or {}
    reuse = reuse or {}
    t0 = time.perf_counter()
    kind = get_claim_kind(claim.kind)
    failures = kind.preconditions(claim.system, claim.data)
    if failures:
        return CertificationResult(Verdict.INCONCLUSIVE, claim, None, None, (),
                                   Timings(total=time.perf_counter() - t0), "; ".join(failures), solver.solver)
    attempts = []
    identities = []
    statuses: list[str] = []
    for ob in kind.obligations(claim.system, claim.data):
        if ob.name in reuse:
            identities.append(reuse[ob.name])
            continue
        attempt = solve_obligation(ob, solver, sos, epsilons.get(ob.name, EPSILON_MAXIMIZE), state_scaling,
                                   equilibrium_shift(claim), len(claim.system.states))
        attempts.append(attempt)
        statuses += [p.backend.raw_status for p in attempt.programs]
        if attempt.identity is None:
            build = sum(a.build_seconds for a in attempts)
            solve_s = sum(a.solve_seconds for a in attempts)
            return CertificationResult(Verdict.INCONCLUSIVE, claim, None, None, tuple(attempts),
                                       Timings(build, solve_s, 0.0, time.perf_counter() - t0),
                                       f"{ob.name}: {attempt.reason}", solver.solver, tuple(statuses))
        identities.append(attempt.identity)
    build = sum(a.build_seconds for a in attempts)
    solve_s = sum(a.solve_seconds for a in attempts)
    t_check = time.perf_counter()
    pre = Timings(build, solve_s, 0.0, 0.0)
    cert = Certificate(claim, tuple(identities), provenance_for(solver, tuple(statuses), pre, seed))
    check = check_certificate(cert)
    check_s = time.perf_counter() - t_check
    timings = Timings(build, solve_s, check_s, time.perf_counter() - t0)
    used = sorted({p.backend.solver for a in attempts for p in a.programs})  # a fallback may have been used
    cert = Certificate(claim, tuple(identities), provenance_for(solver, tuple(statuses), timings, seed,
                                                                {"backends_used": used}))
    if check.valid:
        return CertificationResult(Verdict.CERTIFIED, claim, cert, check, tuple(attempts), timings, "",
                                   solver.solver, tuple(statuses))
    return CertificationResult(Verdict.INCONCLUSIVE, claim, cert, check, tuple(attempts), timings,
                               f"checker rejected {check.failing_identity}: {check.reason}", solver.solver,
                               tuple(statuses))
