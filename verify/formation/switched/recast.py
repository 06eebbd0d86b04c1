"""The exact polynomial recast of the follower's SSC modes in shared errors, and its sector hypothesis.

With the leaders at equilibrium, in every SSC mode with gain ``k`` the follower's point moves with
``P' = k G(e)``, ``G`` the same rational-algebraic function of ``e = (e_ik, e_jk)`` in every mode
(:func:`mode_fields`); the claim replaces ``G(e)`` by parameters ``g`` in the sector ``|g| <= K |e|``,
which two ``inclusion`` claims (:func:`sector_claims`) prove for the true ``G`` on the disc. The recast is
compared with the derived laws' field at random points (:func:`recast_residual`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

from hybrid.derivation import exact_angle
from proofs.certificate import Claim, SystemSpec
from proofs.claims import InclusionClaimData
from proofs.polynomial import Polynomial
from verify.exact_rounding import on_grid

from ..exact import to_fraction
from .backends import FloatBackend
from .geometry import mode_field
from .problem import FollowerProblem, law_of, leader_set_point
from .results import SosRegion

__all__ = ["SOS_STATES", "SOS_PARAMS", "SscRecast", "ssc_recast", "mode_fields", "recast_residual",
           "sector_claims"]


SOS_STATES = ("e_ik", "e_jk", "s_theta", "c_theta")
SOS_PARAMS = ("g_x", "g_y")


@dataclass(frozen=True)
class SscRecast:
    """Exact polynomial data of the follower's SSC modes in shared errors (see :func:`ssc_recast`)."""

    B: tuple[Fraction, Fraction]  # C_j - C_i (exact)
    L: tuple[Fraction, Fraction]  # l_ik^d, l_jk^d
    sigma: int  # +1: follower point left of C_i -> C_j
    d: Fraction
    gains: tuple[tuple[str, Fraction], ...]  # mode -> k1 of its SSC


def _exact_centres(prob: FollowerProblem) -> dict[str, tuple[Fraction, Fraction]] | None:
    """Leader centres at equilibrium from the config's exact decimals and degrees; None if irrational."""
    f = prob.formation
    poses: dict[str, tuple[sp.Expr, sp.Expr]] = {f.reference.robot: (sp.Integer(0), sp.Integer(0))}

    def place(robot):
        if robot not in poses:
            point = leader_set_point(f, robot)
            cx, cy = place(point.leader)
            a = exact_angle(point.psi_d)  # the config's degrees as an exact multiple of pi
            ld, d = (sp.Rational(str(to_fraction(x))) for x in (point.l_d, f.robot(robot).d))
            poses[robot] = (sp.nsimplify(cx + ld * sp.cos(a) - d), sp.nsimplify(cy + ld * sp.sin(a)))
        return poses[robot]

    out = {}
    for leader in prob.leaders:
        x, y = place(leader)
        if not (x.is_Rational and y.is_Rational):
            return None
        out[leader] = (Fraction(int(x.p), int(x.q)), Fraction(int(y.p), int(y.q)))
    return out


def ssc_recast(prob: FollowerProblem, modes: list[str]) -> tuple[SscRecast | None, str]:
    f = prob.formation
    gains = []
    for m in modes:
        ctrl = f.controller(f.mode(m).controller_of(prob.follower))
        law = law_of(ctrl)
        if law is None or not law.shared_error:
            return None, (f"{m} runs {ctrl.kind} {ctrl.name}: the polynomial recast covers SSC modes only (an SBC "
                          "needs its raw bearing error, which is not a polynomial of the shared errors)")
        if tuple(ctrl.leaders) != tuple(prob.leaders) or ctrl.l_d != prob.ssc.l_d or ctrl.side != prob.ssc.side:
            return None, f"{m}: {ctrl.name} has other leaders, separations or side than the desired SSC"
        gains.append((m, to_fraction(law.shared_gain(ctrl))))
    d = prob.d(prob.follower)
    if d <= 0:
        return None, "d = 0: the laws (3), (7) divide by d"
    centres = _exact_centres(prob)
    if centres is None:
        return None, "the leaders' equilibrium centres are irrational (config angles not multiples of 90 deg)"
    i, j = prob.leaders
    B = (centres[j][0] - centres[i][0], centres[j][1] - centres[i][1])
    L = (to_fraction(prob.ssc.l_d[0]), to_fraction(prob.ssc.l_d[1]))
    return SscRecast(B, L, 1 if prob.ssc.side == "left" else -1, d, tuple(gains)), ""


def _ssc_pieces(rc: SscRecast, variables: tuple[str, ...]):
    """``(lam, N, Q)``: polynomials in ``e_ik, e_jk`` with ``G = (lam B + sigma N B_perp / sqrt(Q)) / b^2``.

    ``G`` is the velocity of the follower's point relative to the leaders per unit gain: in every SSC mode
    ``P' = k1 G(e)`` exactly (``rho_i . P' = l_ik l_ik'``, ``B . P' = l_ik l_ik' - l_jk l_jk'``), ``Q = eta^2``
    with ``eta`` the height of the triangle over the base ``|B|`` (divided by ``|B|``).
    """
    one = Polynomial.constant(variables, 1)
    ei, ej = Polynomial.variable(variables, "e_ik"), Polynomial.variable(variables, "e_jk")
    b2 = rc.B[0] ** 2 + rc.B[1] ** 2
    li, lj = one.scale(rc.L[0]) - ei, one.scale(rc.L[1]) - ej
    alpha = (li * li - lj * lj + one.scale(b2)).scale(1 / (2 * b2))
    lam = li * ei - lj * ej
    N = li * ei - alpha * lam
    Q = (li * li).scale(1 / b2) - alpha * alpha
    return lam, N, Q, b2


def _g_float(rc: SscRecast, e_i: float, e_j: float) -> tuple[float, float]:
    b2 = float(rc.B[0] ** 2 + rc.B[1] ** 2)
    li, lj = float(rc.L[0]) - e_i, float(rc.L[1]) - e_j
    alpha = (li * li - lj * lj + b2) / (2 * b2)
    lam = li * e_i - lj * e_j
    n = li * e_i - alpha * lam
    eta = math.sqrt(li * li / b2 - alpha * alpha)
    mu = rc.sigma * n / eta
    bx, by = float(rc.B[0]), float(rc.B[1])
    return (lam * bx - mu * by) / b2, (lam * by + mu * bx) / b2


def mode_fields(rc: SscRecast, variables: tuple[str, ...], speeds: tuple[Fraction, Fraction]):
    """Per mode and end speed ``v``: ``(e_ik', e_jk', s', c')``, ``e_theta' = -((v + k g_x) s + k g_y c) / d``.

    Kinematics (1) of the follower's point: ``d w_k = -P'_x sin(theta_k) + P'_y cos(theta_k)`` with
    ``theta_k = -e_theta`` (leaders' heading 0, ``w = 0``), ``P' = (v, 0) + k G``.
    """
    ei, ej, s, c, gx, gy = (Polynomial.variable(variables, n) for n in SOS_STATES + SOS_PARAMS)
    one = Polynomial.constant(variables, 1)
    out = []
    for _, k in rc.gains:
        for v in speeds:  # dV/dt is affine in v: both ends cover [V_min, V_max], also a time-varying v
            eth = ((one.scale(v) + gx.scale(k)) * s + gy.scale(k) * c).scale(-1 / rc.d)
            out.append((ei.scale(-k), ej.scale(-k), c * eth, -(s * eth)))
    return tuple(out)


def recast_residual(prob: FollowerProblem, rc: SscRecast, samples: int = 8, seed: int = 0) -> float:
    """Largest mismatch of the recast against :func:`mode_field` (the derived laws), at random points."""
    rng = np.random.default_rng(seed)
    A = prob.formation.assumptions
    worst = 0.0
    for _ in range(samples):
        x = [float(rng.uniform(-0.05, 0.05)), float(rng.uniform(-0.05, 0.05)), float(rng.uniform(-0.2, 0.2))]
        v = float(rng.uniform(A.V_min, A.V_max))
        gx, gy = _g_float(rc, x[0], x[1])
        s, c = math.sin(x[2]), math.cos(x[2])
        for m, k in rc.gains:
            ref = mode_field(prob, FloatBackend, m, x, v, 0.0)
            kf = float(k)
            mine = (-kf * x[0], -kf * x[1], -((v + kf * gx) * s + kf * gy * c) / float(rc.d))
            worst = max(worst, max(abs(a - b) / (1 + abs(a)) for a, b in zip(ref, mine, strict=True)))
    return worst


def sector_claims(rc: SscRecast, region: SosRegion):
    """Two ``inclusion`` claims on the disc ``|e| <= e_l`` (states ``e_ik, e_jk``): ``Q >= Q_lo > 0`` and
    ``Q lam^2 + N^2 <= K^2 b^2 Q |e|^2``, i.e. ``|G(e)| <= K |e|`` -- the sector the main claim assumes."""
    names = ("e_ik", "e_jk")
    lam, N, Q, b2 = _ssc_pieces(rc, names)
    ei, ej = Polynomial.variable(names, "e_ik"), Polynomial.variable(names, "e_jk")
    r2 = ei * ei + ej * ej
    a = float(region.e_l)
    qmin, kmax = math.inf, 0.0
    for rad in np.linspace(a / 8, a, 8):
        for ang in np.linspace(0, 2 * math.pi, 48, endpoint=False):
            x, y = rad * math.cos(ang), rad * math.sin(ang)
            qmin = min(qmin, float(Q.evaluate({"e_ik": Fraction(x), "e_jk": Fraction(y)})))
            g = _g_float(rc, x, y)
            kmax = max(kmax, math.hypot(*g) / rad)
    if not qmin > 0:
        return None, None, None, "the SSC triangle degenerates on the region (Q <= 0)"
    q_lo, K = on_grid(0.8 * qmin, 1000, up=False), on_grid(1.25 * kmax + 1e-3, 1000, up=True)
    zero = Polynomial.zero(names)
    system = SystemSpec(names, (), (zero, zero), (Fraction(0), Fraction(0)))
    inner = r2 - region.e_l**2
    c1 = Claim("inclusion", system, InclusionClaimData(inner, Polynomial.constant(names, q_lo) - Q))
    c2 = Claim("inclusion", system, InclusionClaimData(inner, Q * lam * lam + N * N - (Q * r2).scale(K * K * b2)))
    return (c1, c2), K, q_lo, ""
