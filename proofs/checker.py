"""The exact certificate checker: the only place a CERTIFIED verdict can come from.

For each obligation that the claim kind derives from the claim (never from the identities), the checker

1. reads :math:`\\varepsilon` (must be :math:`> 0` for strict obligations) and the multipliers;
2. tests every multiplier Gram :math:`Q_i` (:math:`i \\ge 1`) exactly for PSD;
3. computes the residual :math:`r = t - \\varepsilon e - \\sum_{i\\ge1} \\sigma_i g_i - \\sum_k \\lambda_k h_k`;
4. projects the Gram matrix :math:`Q_0` of :math:`\\sigma_0` orthogonally onto
   :math:`\\{Q : z_0^T Q z_0 = r\\}` (so the identity holds exactly) and tests it exactly for PSD.

All arithmetic is :class:`fractions.Fraction`; no solver, no floating point decides anything.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from fractions import Fraction

from proofs.certificate import SIGMA0, Certificate, Identity
from proofs.claims import Obligation, get_claim_kind
from proofs.exact_psd import gram_polynomial, ldl_psd, project_gram

__all__ = ["IdentityReport", "CheckResult", "check_certificate", "check_identity"]


@dataclass(frozen=True)
class IdentityReport:
    """Per-identity outcome; ``min_pivot`` is the smallest LDL pivot over its Gram matrices."""

    name: str
    valid: bool
    reason: str = ""
    min_pivot: Fraction | None = None
    epsilon: Fraction = Fraction(0)
    max_projection_correction: Fraction = Fraction(0)
    gram_sizes: tuple[int, ...] = ()


@dataclass(frozen=True)
class CheckResult:
    """Outcome of :func:`check_certificate`."""

    valid: bool
    failing_identity: str | None
    reason: str
    identities: tuple[IdentityReport, ...]
    elapsed_seconds: float
    claim_kind: str = ""
    meaning: str = ""


def check_identity(obligation: Obligation, identity: Identity | None) -> IdentityReport:
    """Check one identity against the obligation the claim demands."""
    name = obligation.name
    if identity is None:
        return IdentityReport(name, False, "identity missing from the certificate")
    eps = identity.epsilon
    if eps < 0:
        return IdentityReport(name, False, "epsilon is negative", epsilon=eps)
    if obligation.strict and eps == 0:
        return IdentityReport(name, False, "strict obligation needs epsilon > 0", epsilon=eps)
    hyps = dict(obligation.hypotheses)
    eqs = dict(obligation.equalities)
    variables = obligation.target.variables
    residual = obligation.target - obligation.margin.scale(eps)
    sigma0 = None
    seen: set[str] = set()
    min_pivot: Fraction | None = None
    sizes = []
    for term in identity.sos:
        if term.multiplies in seen:
            return IdentityReport(name, False, f"two SOS multipliers for {term.multiplies!r}", epsilon=eps)
        seen.add(term.multiplies)
        sizes.append(len(term.basis))
        if term.multiplies == SIGMA0:
            sigma0 = term
            continue
        if term.multiplies not in hyps:
            return IdentityReport(name, False, f"SOS multiplier for unknown hypothesis {term.multiplies!r}",
                                  epsilon=eps)
        psd = ldl_psd(term.gram)
        if not psd.psd:
            return IdentityReport(name, False, f"Gram matrix of the multiplier of {term.multiplies} is not PSD: "
                                  f"{psd.reason}", epsilon=eps)
        if psd.min_pivot is not None:
            min_pivot = psd.min_pivot if min_pivot is None else min(min_pivot, psd.min_pivot)
        residual = residual - gram_polynomial(variables, term.basis, term.gram) * hyps[term.multiplies]
    seen_free: set[str] = set()
    for term in identity.free:
        if term.multiplies not in eqs or term.multiplies in seen_free:
            return IdentityReport(name, False, f"free multiplier for unknown or repeated equality "
                                  f"{term.multiplies!r}", epsilon=eps)
        seen_free.add(term.multiplies)
        residual = residual - term.polynomial * eqs[term.multiplies]
    if sigma0 is None:
        if not residual.is_zero():
            return IdentityReport(name, False, "identity does not hold (no sigma_0 and a non-zero residual)",
                                  min_pivot, eps)
        return IdentityReport(name, True, "", min_pivot, eps, Fraction(0), tuple(sizes))
    projection = project_gram(variables, sigma0.basis, sigma0.gram, residual)
    if projection.gram is None:
        return IdentityReport(name, False, f"identity cannot hold: {projection.reason}", min_pivot, eps)
    psd = ldl_psd(projection.gram)
    if not psd.psd:
        return IdentityReport(name, False, f"projected Gram matrix of sigma_0 is not PSD: {psd.reason}",
                              min_pivot, eps, projection.max_correction, tuple(sizes))
    if psd.min_pivot is not None:
        min_pivot = psd.min_pivot if min_pivot is None else min(min_pivot, psd.min_pivot)
    # defensive: the projected identity must hold exactly
    if gram_polynomial(variables, sigma0.basis, projection.gram) != residual:  # pragma: no cover
        return IdentityReport(name, False, "internal error: projection does not reproduce the residual")
    return IdentityReport(name, True, "", min_pivot, eps, projection.max_correction, tuple(sizes))


def check_certificate(cert: Certificate) -> CheckResult:
    """Decide exactly whether ``cert`` proves its claim.

    Returns
    -------
    CheckResult
        ``valid`` is True iff all preconditions of the claim kind hold and every obligation's identity
        holds exactly with PSD Gram matrices. Unknown extra identities make the certificate invalid.
    """
    start = time.perf_counter()
    kind = get_claim_kind(cert.claim.kind)
    system, data = cert.claim.system, cert.claim.data
    failures = kind.preconditions(system, data)
    meaning = kind.meaning(system, data)

    def done(valid: bool, failing: str | None, reason: str, reports: tuple[IdentityReport, ...]) -> CheckResult:
        return CheckResult(valid, failing, reason, reports, time.perf_counter() - start, cert.claim.kind, meaning)

    if failures:
        return done(False, "preconditions", "; ".join(failures), ())
    obligations = kind.obligations(system, data)
    expected = {o.name for o in obligations}
    extra = [i.name for i in cert.identities if i.name not in expected]
    if extra:
        return done(False, extra[0], f"identity {extra[0]!r} is not an obligation of a {cert.claim.kind} claim", ())
    reports = []
    for ob in obligations:
        report = check_identity(ob, cert.identity(ob.name))
        reports.append(report)
        if not report.valid:
            return done(False, ob.name, report.reason, tuple(reports))
    return done(True, None, "", tuple(reports))
