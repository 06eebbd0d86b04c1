"""AutonNavig's reach certificate: it brings the follower into sensing range of a leader in a certified time.

The law is the simulator's (``sim/controllers.py::auton_navig_law`` as ``sim/batch.py`` applies it to the
true state): the follower's camera point :math:`P` drives at :math:`s = \\min(\\text{speed}, v_{max})` and
turns at :math:`\\omega = \\operatorname{clip}(k\\beta, \\pm\\omega_{max})`, :math:`\\beta` the bearing of the
*nearest* palette leader's centre :math:`C` in the follower's frame. In polar coordinates of
:math:`C - P = \\rho\\,u(\\theta + \\beta)` (``proofs/reach_claims.py`` derives them)

.. math::

    \\dot\\rho = -s\\cos\\beta - d\\,\\sigma(\\beta)\\sin\\beta + v_L\\cos\\alpha, \\qquad
    \\dot\\beta = -\\sigma(\\beta)\\Bigl(1 + \\frac{d\\cos\\beta}{\\rho}\\Bigr)
                  + \\frac{s\\sin\\beta + v_L\\sin\\alpha}{\\rho}.

The argument is a barrier/Lyapunov one on :math:`(\\rho, \\beta)`: the largest bearing
:math:`\\Gamma = \\max_i|\\beta_i|` shrinks at a certified rate :math:`c_A` down to a level :math:`\\Gamma_b`
and stays below it (target switches between leaders do not change :math:`\\Gamma`), while
:math:`\\rho_{min}` grows at most at rate :math:`a`; below :math:`\\Gamma_b` it shrinks at rate :math:`c_B`. So
:math:`\\rho_{min} < r_2` within :math:`T = T_A + (R_{max} + a T_A - r_2)/c_B` with
:math:`T_A = (\\Gamma_t - \\Gamma_b)/c_A`.

Stated assumptions (in the result's reason):

* **Leader envelope.** Each palette leader moves with speed :math:`|v_L| \\le V` and arbitrary heading: the
  theorems' ``V_max`` for the reference robot; for a leader that is itself a follower, the envelope certified
  for it in its goal (the cascade assumption), or its ``v_max`` when no envelope is certified.
  :math:`V` is the largest of them; the leader's turn rate is not used.
* **Spread.** With several palette leaders in their goals, their centres are at most :math:`D` apart (interval
  enclosure of the goal poses), so from distance :math:`\\ge r_2` they are seen within
  :math:`\\Delta = \\arcsin(D / r_2)` of each other. Then the certificate needs every initial bearing below
  :math:`\\Gamma_t = \\pi - \\Delta/2` (two leaders straddling "straight behind" may be turned to either way).
* **True state.** The law uses the true relative position (``simulate(..., ekf=False)``), not the EKF's
  last estimate; the estimate's error is not modelled.
* **Goal.** :math:`\\rho_{min} < r_2`, i.e. some leader is in sensing range: the rules leave AutonNavig for a
  leader-following controller (in ``examples/three_robots.yaml`` unless the nearest is R2 while the obstacle is
  within ``da``). The leader-following controllers' certified domains (small output boxes) are *not* implied
  by being in range; the composition backchain reports this hand-over honestly.
* **Range.** :math:`R_{max} = 2 r_2` (``NAV_R_MAX_FACTOR``); the claim holds from any distance, with
  :math:`T` growing as :math:`\\rho_0 / c_B`.

Condition: :math:`s > V` (else REFUTED: the leader driving straight away from a follower that faces it
keeps :math:`\\dot\\rho = V - s \\ge 0`, an exact witness), and the turning condition the ``bearing`` and
``other`` obligations express (roughly :math:`\\sigma(\\Gamma_b - \\Delta) > (s + V)/r_2`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from fractions import Fraction

import mpmath
import numpy as np

from hybrid.formation import AutonNavig, Formation
from proofs.certificate import Certificate, Claim, SystemSpec
from proofs.checker import check_certificate
from proofs.interval import SplitNode
from proofs.polynomial import Polynomial
from proofs.reach_claims import (
    NavEscapeWitness,
    NavReachData,
    check_nav_escape,
    nav_leaf_violation,
    nav_obligation_boxes,
    reach_time_bound,
)
from proofs.verdict import Verdict
from verify.exact_rounding import near

from ..exact import to_fraction
from ..geometry import pose_boxes
from ..internal import Envelope
from ..kit import BAND_DEN, ControllerResult, DomainOptions, Region, leader_goals
from .base import CertifyContext, KindCertifier
from .registry import CERTIFIERS

__all__ = ["NAV_R_MAX_FACTOR", "ReachSummary", "NavigationResult", "certify_navigation", "nav_reach_claim",
           "navigation_parameters", "NavParameters", "NavigationCertifier", "CERTIFIER"]

#: The certified initial distance is R_max = NAV_R_MAX_FACTOR * r2 (the claim holds for any; T grows with it).
NAV_R_MAX_FACTOR = 2.0
#: Relative back-offs tried between the numeric worst-case rates and the claimed ones.
BACK_OFF = (0.05, 0.15, 0.3)
MAX_LEAVES = 20_000
#: Bearing bands of the reach claim (per-band rates make T far smaller than one worst-case rate).
N_BANDS = 12


@dataclass(frozen=True)
class ReachSummary:
    """What the reach certificate says, in floats for reports (the certificate holds the exact claim)."""

    leaders: tuple[str, ...]
    speed: float  # effective follower speed min(speed, v_max)
    leader_speed: float  # V
    leader_speed_source: str
    radius: float  # r: the goal is rho_min < r
    r_max: float
    spread: float  # Delta [rad]
    top: float  # Gamma_t [rad]: initial bearings certified
    level: float  # Gamma_b [rad]
    bearing_rate: float  # the smallest band rate c_j
    distance_rate: float  # c_B
    growth: float  # the largest band growth a_j
    t_align: float
    time: float | None  # T (None when not certified)
    witness: dict | None = None


@dataclass(frozen=True)
class NavigationResult(ControllerResult):
    """A :class:`ControllerResult` with the reach certificate's numbers.

    ``domain`` is :math:`\\{\\rho_{min} \\le R_{max}, |\\beta| \\le \\Gamma_t\\}` written as
    ``Region(e_l=R_max, e_psi=Gamma_t, rho=2)`` (any heading) and ``goal`` is :math:`\\{\\rho_{min} < r_2\\}` as
    ``Region(e_l=r_2, e_psi=pi, rho=2)``: ``e_l`` is a distance to the nearest leader here, not a separation error.
    """

    reach: ReachSummary | None = None


@dataclass(frozen=True)
class NavParameters:
    leaders: tuple[str, ...]
    speed: Fraction
    v_max: Fraction | None
    k: Fraction
    w_max: Fraction | None
    d: Fraction
    leader_speed: Fraction
    leader_speed_source: str
    radius: Fraction
    r_max: Fraction
    spread: Fraction


def _leader_speed(formation: Formation, leader: str, envelopes: dict[str, Envelope]) -> tuple[Fraction | None, str]:
    env = envelopes.get(leader)
    if env is not None:
        src = "theorem bound V_max" if leader == formation.reference.robot else "certified goal envelope"
        return max(abs(env.v_lo), abs(env.v_hi)), f"{leader}: {src} {float(max(abs(env.v_lo), abs(env.v_hi))):.4g}"
    vmax = formation.robot(leader).v_max
    if vmax is not None:
        return to_fraction(vmax), f"{leader}: its v_max {vmax:g} (no certified envelope)"
    return None, f"{leader}: no certified envelope and no v_max"


def _leader_distance_bound(formation: Formation, ctrl: AutonNavig, leaders, results) -> float | None:
    """Largest distance between two leaders' centres when all sit in their certified goals (interval enclosure)."""
    if len(leaders) < 2:
        return 0.0
    mode = next((m.name for m in formation.modes if m.controller_of(ctrl.robot) == ctrl.name), None)
    if mode is None:
        return None
    boxes = pose_boxes(formation, mode, leader_goals(results), CERTIFIERS)
    if not all(ld in boxes for ld in leaders):
        return None
    worst = 0.0
    for a in range(len(leaders)):
        for b in range(a + 1, len(leaders)):
            pa, pb = boxes[leaders[a]], boxes[leaders[b]]
            dx, dy = pa.x - pb.x, pa.y - pb.y
            dist = mpmath.iv.sqrt(dx * dx + dy * dy)
            worst = max(worst, float(dist.b))
    return worst


def navigation_parameters(formation: Formation, ctrl: AutonNavig, envelopes: dict[str, Envelope],
                          results: dict[str, ControllerResult]) -> tuple[NavParameters | None, str]:
    robot = formation.robot(ctrl.robot)
    leaders = tuple(sorted({ld for c in formation.palette(ctrl.robot) for ld in c.leaders},
                           key=lambda n: formation.robot(n).index))
    if not leaders:
        return None, "the robot's palette follows no leader: there is nothing to navigate to"
    speeds, sources = [], []
    for ld in leaders:
        v, src = _leader_speed(formation, ld, envelopes)
        if v is None:
            return None, src
        speeds.append(v)
        sources.append(src)
    radius = to_fraction(formation.sensors.r2)
    dist = _leader_distance_bound(formation, ctrl, leaders, results)
    if dist is None:
        return None, "the leaders' goal poses are not certified, so their spread seen from range r2 is unknown"
    if dist >= float(radius) * math.sin(math.pi / 3) * 0.999:
        return None, f"the leaders may be {dist:.3g} m apart: seen from r2 = {float(radius):g} they do not look alike"
    spread = Fraction(0) if dist == 0 else near(math.asin(min(1.0, dist / float(radius))) + 1e-9, BAND_DEN, up=True)
    r_max = near(NAV_R_MAX_FACTOR * float(radius), BAND_DEN, up=False)
    params = NavParameters(leaders, to_fraction(ctrl.speed), None if robot.v_max is None else to_fraction(robot.v_max),
                           to_fraction(ctrl.k), None if robot.w_max is None else to_fraction(robot.w_max),
                           to_fraction(robot.d), max(speeds), "; ".join(sources), radius, r_max, spread)
    return params, ""


def _numeric_rates(p: NavParameters, breaks: list[float]):
    """Numeric worst cases per band: ``(c_j list, a_j list, c_B)`` (a grid scan; the exact check decides later).

    The obligations are affine in ``u`` and (with ``sigma`` monotone) worst at ``delta = spread``, so the
    scan only visits those ends.
    """
    s = float(p.speed if p.v_max is None else min(p.speed, p.v_max))
    k, d, V, u_hi = float(p.k), float(p.d), float(p.leader_speed), 1.0 / float(p.radius)
    wmax = math.inf if p.w_max is None else float(p.w_max)
    spread = float(p.spread)
    top = math.pi - spread / 2
    ends = list(breaks) + [top]

    def sig(b):
        return np.clip(k * b, -wmax, wmax)

    def grow(b):
        return -s * np.cos(b) - d * sig(b) * np.sin(b) + V

    rates, growths = [], []
    for lo, hi in zip(ends[:-1], ends[1:], strict=True):
        b = np.linspace(lo, hi, 200)
        worst = -np.inf
        for u in (0.0, u_hi):
            for dl in ((0.0, spread) if spread > 0 else (0.0,)):
                worst = max(worst, float(np.max(-sig(b - dl) * (1 + d * u * np.cos(b)) + u * (s * np.sin(b) + V))))
        rates.append(-worst)
        growths.append(float(np.max(grow(np.linspace(0.0, hi, 600)))))
    c_b = -float(np.max(grow(np.linspace(0.0, breaks[0], 300))))
    return rates, growths, c_b


def _bands(level: float, top: float, n: int) -> list[float]:
    """Band lower ends from ``level`` to ``top``, finer near ``level`` (where the rates are smallest)."""
    return [level + (top - level) * (j / n) ** 1.5 for j in range(n)]


def _reach_time(p: NavParameters, breaks, rates, growths, c_b) -> float:
    top = math.pi - float(p.spread) / 2
    ends = list(breaks) + [top]
    t_a = sum((hi - lo) / c for lo, hi, c in zip(ends[:-1], ends[1:], rates, strict=True))
    g = sum(max(a, 0.0) * (hi - lo) / c for lo, hi, c, a in zip(ends[:-1], ends[1:], rates, growths, strict=True))
    return t_a + max(0.0, float(p.r_max) + g - float(p.radius)) / c_b


def _build_tree(data: NavReachData, name: str, box: dict, budget: list[int], depth: int = 0) -> SplitNode | None:
    if nav_leaf_violation(data, name, box) is None:
        budget[0] -= 1
        return SplitNode()
    if depth >= 40 or budget[0] <= 0:
        return None
    # split the widest side relative to the root (the variables have different units)
    var = max(box, key=lambda v: (float(box[v][1].b) - float(box[v][0].a)) / _root_width(data, name, v))
    lo, hi = box[var]
    mid = Fraction((float(lo.a) + float(hi.b)) / 2).limit_denominator(10**12)
    at = mpmath.iv.mpf(mid.numerator) / mid.denominator
    low = _build_tree(data, name, {**box, var: (lo, at)}, budget, depth + 1)
    if low is None:
        return None
    high = _build_tree(data, name, {**box, var: (at, hi)}, budget, depth + 1)
    if high is None:
        return None
    return SplitNode(var, mid, low, high)


def _root_width(data: NavReachData, name: str, var: str) -> float:
    lo, hi = nav_obligation_boxes(data)[name][var]
    return max(float(hi.b) - float(lo.a), 1e-12)


def nav_reach_claim(p: NavParameters, breaks: tuple[Fraction, ...], rates: tuple[Fraction, ...],
                    growths: tuple[Fraction, ...], c_b: Fraction) -> tuple[Certificate | None, str]:
    """Build the ``nav_reach`` certificate (split trees found by bisection) and have the checker decide it."""
    base = NavReachData(p.speed, p.v_max, p.k, p.w_max, p.d, p.leader_speed, p.radius, p.spread, breaks, rates,
                        growths, c_b, p.r_max, Fraction(10**9))
    bound, _ = reach_time_bound(base)
    data = dataclasses.replace(base, time=near(float(bound.b) * 1.001 + 1e-6, BAND_DEN, up=True))
    trees = []
    for name, box in nav_obligation_boxes(data).items():
        tree = _build_tree(data, name, box, [MAX_LEAVES])
        if tree is None:
            return None, f"{name}: not proved by bisection ({nav_leaf_violation(data, name, box)})"
        trees.append((name, tree))
    data = dataclasses.replace(data, trees=tuple(trees))
    states = ("rho", "beta")
    system = SystemSpec(states, (), tuple(Polynomial.zero(states) for _ in states), (Fraction(0), Fraction(0)))
    cert = Certificate(Claim("nav_reach", system, data), ())
    check = check_certificate(cert)
    if not check.valid:
        return None, f"checker rejected the reach certificate: {check.reason}"
    return cert, ""


def certify_navigation(formation: Formation, ctrl: AutonNavig, envelopes: dict[str, Envelope],
                       results: dict[str, ControllerResult], options: DomainOptions = DomainOptions()
                       ) -> ControllerResult:
    """Reach certificate of one AutonNavig controller (see the module docstring for the argument).

    Returns a :class:`NavigationResult`: CERTIFIED with a ``nav_reach`` certificate and the reach time, REFUTED
    with an exact escape witness when the follower is not faster than its leaders, or INCONCLUSIVE with the reason.
    """
    start = time.perf_counter()
    kind = "AutonNavig"

    def result(verdict, reason, domain=None, goal=None, certs=(), reach=None):
        return NavigationResult(ctrl.name, ctrl.robot, kind, verdict, reason, domain, goal, None, {}, tuple(certs),
                                time.perf_counter() - start, reach=reach)

    p, why = navigation_parameters(formation, ctrl, envelopes, results)
    if p is None:
        return result(Verdict.INCONCLUSIVE, why)
    s = p.speed if p.v_max is None else min(p.speed, p.v_max)
    if s <= p.leader_speed:
        wit = NavEscapeWitness(s, p.leader_speed, p.r_max)
        if not check_nav_escape(wit, p.k, p.d):  # pragma: no cover - exact arithmetic of a 2-line identity
            return result(Verdict.INCONCLUSIVE, "escape witness did not check")
        reach = ReachSummary(p.leaders, float(s), float(p.leader_speed), p.leader_speed_source, float(p.radius),
                             float(p.r_max), float(p.spread), math.pi - float(p.spread) / 2, 0, 0, 0, 0, 0, None,
                             wit.to_json())
        return result(Verdict.REFUTED, f"speed {float(s):g} <= leader speed bound V = {float(p.leader_speed):.4g} "
                                       f"({p.leader_speed_source}): a leader driving straight away from a follower "
                                       f"facing it keeps d(rho)/dt = V - speed >= 0 for ever (exact witness)",
                      reach=reach)
    top = math.pi - float(p.spread) / 2
    best = None
    for level in np.linspace(0.02, top - 0.05, 80):
        breaks = _bands(float(level), top, N_BANDS)
        rates, growths, c_b = _numeric_rates(p, breaks)
        if min(rates) <= 0 or c_b <= 0:
            continue
        t = _reach_time(p, breaks, rates, growths, c_b)
        if best is None or t < best[0]:
            best = (t, breaks, rates, growths, c_b)
    if best is None:
        return result(Verdict.INCONCLUSIVE, f"no bearing level where the bearing provably shrinks and the distance "
                                            f"shrinks below it (speed {float(s):g}, k = {float(p.k):g}, V = "
                                            f"{float(p.leader_speed):.4g}, spread {math.degrees(float(p.spread)):.1f} "
                                            f"deg, r2 = {float(p.radius):g}): the turning condition fails")
    _, breaks, rates, growths, c_b = best
    last = ""
    for margin in BACK_OFF:
        q_breaks = tuple(near(x, BAND_DEN, up=False) for x in breaks)
        q_rates = tuple(near(c * (1 - margin), BAND_DEN, up=False) for c in rates)
        q_growths = tuple(near(a + margin * max(abs(a), 0.01), BAND_DEN, up=True) for a in growths)
        q_cb = near(c_b * (1 - margin), BAND_DEN, up=False)
        if min(q_rates) <= 0 or q_cb <= 0 or len(set(q_breaks)) != len(q_breaks):
            continue
        cert, last = nav_reach_claim(p, q_breaks, q_rates, q_growths, q_cb)
        if cert is None:
            continue
        data = cert.claim.data
        _, t_a = reach_time_bound(data)
        lvl = float(data.level)
        reach = ReachSummary(p.leaders, float(s), float(p.leader_speed), p.leader_speed_source, float(p.radius),
                             float(p.r_max), float(p.spread), top, lvl, float(min(q_rates)), float(q_cb),
                             float(max(q_growths)), float(t_a.b), float(data.time))
        reason = (f"reach: from rho_min <= {float(p.r_max):g} m and bearings {'<' if p.spread else '<='} "
                  f"{math.degrees(top):.1f} deg, "
                  f"rho_min < r2 = {float(p.radius):g} within T = {float(data.time):.2f} s (bearing down to "
                  f"{math.degrees(lvl):.1f} deg within {float(t_a.b):.2f} s, then closing at >= {float(q_cb):.3g} "
                  f"m/s); leader speed V = {float(p.leader_speed):.4g} ({p.leader_speed_source}); leaders "
                  f"{', '.join(p.leaders)} seen within {math.degrees(float(p.spread)):.1f} deg of each other; "
                  f"speed {float(s):g} and the w_max saturation modelled; true-state law (EKF error not modelled); "
                  f"in range the rules hand over, but no leader-following domain is implied")
        domain = Region(float(p.r_max), top, 2.0)
        goal = Region(float(p.radius), math.pi, 2.0)
        return result(Verdict.CERTIFIED, reason, domain, goal, (("reach", cert),), reach)
    return result(Verdict.INCONCLUSIVE, f"reach claim not proved: {last}")


@dataclass(frozen=True)
class NavigationCertifier(KindCertifier):
    """AutonNavig's certification facet: a reach certificate (no leader-following domain, no leaders of its own)."""

    kind: str = "AutonNavig"
    reaches: bool = True

    def certify(self, ctx: CertifyContext, ctrl: AutonNavig) -> ControllerResult:
        # no leader of its own: it needs the palette leaders' envelopes, which it looks up itself
        return certify_navigation(ctx.formation, ctrl, ctx.envelopes, ctx.results, ctx.options)

    def describe(self, ctrl: AutonNavig) -> str:
        return f"AutonNavig {ctrl.robot}  speed={ctrl.speed:g} k={ctrl.k:g}"


CERTIFIER = NavigationCertifier()
