"""Minimum dwell time of the linearised switched system (multiple quadratic Lyapunov functions).

:math:`V_q = x^T P_q x` from exact rational Lyapunov equations of the Jacobians at :math:`x^*`, decay rates
:math:`\\lambda_q` and the ratio :math:`\\mu` proved by exact :math:`LDL^T` tests; any dwell time
:math:`\\tau > \\ln\\mu/\\lambda` makes :math:`\\dot x = A_{\\sigma(t)} x` exponentially stable. LOCAL: the
offsets :math:`f_q(x^*)` of modes that do not share :math:`x^*` are dropped (and reported).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from fractions import Fraction

import mpmath
import numpy as np

from hybrid.formation import Formation
from proofs.exact_psd import ldl_psd
from proofs.verdict import Verdict
from verify.exact_rounding import on_grid
from verify.lmi import lyapunov_equation_exact

from ..exact import to_fraction
from .backends import IntervalBackend, interval_precision, radius_bound, rational_mid
from .enclosures import interval_jacobian, mode_offsets
from .problem import follower_problem, leader_following_modes
from .results import COORDS, DwellTimeResult, ModeLyapunov

__all__ = ["DEFAULT_SCALES", "dwell_time"]


def _sym_fraction(m: list[list[Fraction]]) -> list[list[Fraction]]:
    n = len(m)
    return [[(m[i][j] + m[j][i]) / 2 for j in range(n)] for i in range(n)]


def _shift(m, c: Fraction):
    return [[m[i][j] - (c if i == j else 0) for j in range(len(m))] for i in range(len(m))]


def _largest_proved(test: Callable[[Fraction], bool], hi: Fraction, steps: int = 40) -> Fraction | None:
    """Largest ``c`` in ``(0, hi]`` on a bisection grid with ``test(c)`` (assumed monotone)."""
    lo_ok: Fraction | None = None
    lo, up = Fraction(0), hi
    if test(hi):
        return hi
    for _ in range(steps):
        mid = (lo + up) / 2
        if test(mid):
            lo_ok, lo = mid, mid
        else:
            up = mid
    return lo_ok


def _short(x: Fraction, up: bool) -> Fraction:
    """A short rational bound of ``x`` (above if ``up``): the ``1e-9`` grid."""
    return on_grid(x, 10**9, up)


def _scaled(jac, scale: Fraction):
    """Entries of ``D J D^-1`` with ``D = diag(1, 1, scale)`` (exact rational scaling of intervals)."""
    n = len(jac)
    dvec = [Fraction(1)] * (n - 1) + [scale]
    return [[jac[i][j] * IntervalBackend.const(dvec[i] / dvec[j]) if dvec[i] != dvec[j] else jac[i][j]
             for j in range(n)] for i in range(n)]


def _mode_lyapunov(mode: str, jmid, ends) -> tuple[ModeLyapunov | None, str]:
    a_mid = [[rational_mid(x).limit_denominator(10**12) for x in row] for row in jmid]
    try:
        P = lyapunov_equation_exact(a_mid)
    except ValueError as exc:
        return None, f"{mode}: {exc}"
    if not ldl_psd(P).positive_definite:
        return None, f"{mode}: Jacobian not Hurwitz (Lyapunov solution not positive definite)"
    n = len(P)
    ev = np.linalg.eigvalsh(np.array([[float(x) for x in row] for row in P]))
    a_q = _largest_proved(lambda c: ldl_psd(_shift(P, c)).psd, _short(Fraction(float(ev[0])), False))
    b_q = _short(Fraction(float(ev[-1])) * (1 + Fraction(1, 10**6)), True)
    while not ldl_psd([[(b_q if i == j else 0) - P[i][j] for j in range(n)] for i in range(n)]).psd:
        b_q *= 2
    p_norm = Fraction(math.ceil(math.sqrt(float(sum(x * x for row in P for x in row))) * 10**6 + 1), 10**6)
    mats = []
    for jac in ends:
        am = [[rational_mid(x) for x in row] for row in jac]
        rad = max(radius_bound(x) for row in jac for x in row)
        # -(A^T P + P A) for the midpoint matrix; |Delta^T P + P Delta|_2 <= 2 n rad |P|_F
        M = [[-sum(am[k][i] * P[k][j] + P[i][k] * am[k][j] for k in range(n)) for j in range(n)] for i in range(n)]
        mats.append((_sym_fraction(M), 2 * n * rad * p_norm))
    cmax = _short(Fraction(min(float(np.linalg.eigvalsh(np.array([[float(x) for x in row] for row in M]))[0])
                               for M, _ in mats)), False)
    if cmax <= 0:
        return None, f"{mode}: Lyapunov inequality fails at an end speed"
    c_q = _largest_proved(lambda c: all(ldl_psd(_shift(M, c + delta)).psd for M, delta in mats), cmax)
    if a_q is None or c_q is None:
        return None, f"{mode}: could not prove eigenvalue bounds"
    return ModeLyapunov(mode, tuple(tuple(r) for r in P), a_q, b_q, c_q, c_q / b_q,
                        tuple(tuple(float(x) for x in r) for r in a_mid),
                        tuple(complex(e) for e in np.linalg.eigvals(np.array(a_mid, dtype=float)))), ""


#: weights of e_theta tried by :func:`dwell_time` (each gives a valid bound; the best is kept)
DEFAULT_SCALES = tuple(Fraction(1, 2**k) for k in range(11))


def dwell_time(formation: Formation, follower: str | None = None, modes: tuple[str, ...] | None = None,
               use_eq19: bool = True, v_range: tuple[Fraction, Fraction] | None = None,
               scales: tuple[Fraction, ...] = DEFAULT_SCALES) -> DwellTimeResult:
    """A proved minimum dwell time for ``x' = A_{sigma(t)}(v(t)) x`` (Jacobians at x*, ``w = 0``).

    For every mode, ``P_q`` solves ``A_q^T P + P A_q = -I`` exactly (rational midpoint of the interval
    Jacobian at the midpoint speed, in coordinates ``(e_ik, e_jk, s e_theta)``); then, for both end
    speeds (``A_q`` is affine in ``v`` -- checked -- so the whole interval is covered, also for
    time-varying ``v``) and allowing for the interval radius of the Jacobian entries,
    ``-(A^T P + P A) >= c_q I`` is proved by an exact LDL^T test, as are ``a_q I <= P_q <= b_q I``.
    Then ``V_q' <= -(c_q/b_q) V_q`` and ``V_q <= mu V_q'`` with ``mu = max b_q / min a_q'``; every dwell time
    ``> ln(mu)/lambda`` gives exponential stability of the linearised switched system (Liberzon, Thm 3.2).
    Each scale ``s`` in ``scales`` gives a valid bound; the smallest is returned (``scale`` records it).
    """
    t0 = time.perf_counter()
    prob, _ = follower_problem(formation, follower, use_eq19)
    use, _ = leader_following_modes(prob)
    if modes is not None:
        use = [m for m in use if m in modes]
    A = formation.assumptions
    vr = v_range or (to_fraction(A.V_min), to_fraction(A.V_max))
    vmid = (vr[0] + vr[1]) / 2
    offsets = mode_offsets(prob, use, vmid)
    statement = ("LINEARISED (not a certificate of the modes), LOCAL: about the linearisations x' = A_q(v) x of the "
                 "modes at the desired point x* "
                 f"(shared errors {COORDS}, w = 0, v in [{float(vr[0])}, {float(vr[1])}], leaders at equilibrium); "
                 "the offsets f_q(x*) of modes that do not fix x* are dropped.")
    jacs = {}
    failures = []
    for m in use:
        j_mid = interval_jacobian(prob, m, vmid, Fraction(0))[1]
        ends = [interval_jacobian(prob, m, vv, Fraction(0))[1] for vv in vr]
        for row_m, row_a, row_b in zip(j_mid, *ends, strict=True):
            for x, a, b in zip(row_m, row_a, row_b, strict=True):
                avg = (rational_mid(a) + rational_mid(b)) / 2
                slack = radius_bound(x) + (radius_bound(a) + radius_bound(b)) / 2 + Fraction(1, 10**20)
                if abs(rational_mid(x) - avg) > slack:
                    failures.append(f"{m}: Jacobian is not affine in v")
        jacs[m] = (j_mid, ends)
    best: tuple[float, Fraction, Fraction, Fraction, list[ModeLyapunov]] | None = None
    for scale in scales:
        results, fails = [], []
        for m in use:
            j_mid, ends = jacs[m]
            res, why = _mode_lyapunov(m, _scaled(j_mid, scale), [_scaled(e, scale) for e in ends])
            if res is None:
                fails.append(why)
            else:
                results.append(res)
        if fails or not results:
            failures.extend(f"scale {scale}: {w}" for w in fails)
            continue
        mu = max(r.b for r in results) / min(r.a for r in results)
        lam = min(r.rate for r in results)
        with interval_precision():
            tau_iv = mpmath.iv.log(IntervalBackend.const(mu)) / IntervalBackend.const(lam)
            tau = float(mpmath.mpf(tau_iv.b)) * (1 + 1e-12)
        if best is None or tau < best[0]:
            best = (tau, scale, mu, lam, results)
    if best is None or any("affine" in f for f in failures):
        return DwellTimeResult(Verdict.INCONCLUSIVE, None, None, None, (), vr, tuple(offsets),
                               "; ".join(failures) or "no modes", statement, None, time.perf_counter() - t0)
    tau, scale, mu, lam, results = best
    reason = (f"V_q = x^T P_q x in coordinates (e_ik, e_jk, {scale} e_theta): a_q I <= P_q <= b_q I, "
              f"dV_q/dt <= -c_q |x|^2 proved exactly; mu = {float(mu):.6g}, lambda = {float(lam):.6g}, "
              f"tau* = ln(mu)/lambda <= {tau:.6g}")
    # LINEARISED, not CERTIFIED: the bound is proved exactly, but for x' = A_q x with the offsets f_q(x*) dropped,
    # and no certificate file a checker accepts says so about the modes themselves
    return DwellTimeResult(Verdict.LINEARISED, tau, mu, lam, tuple(results), vr, tuple(offsets), reason, statement,
                           scale, time.perf_counter() - t0)
