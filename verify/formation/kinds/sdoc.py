"""Domain and goal of the separation / distance-to-obstacle controller SDoC, eqs. (9)-(12).

The outputs obey the exact linear dynamics (12) (claim ``eq12`` of ``verify derive``) wherever the law is
defined: :math:`\\dot e_l = -k_1 e_l`, :math:`\\dot e_\\delta = -k_0 e_\\delta` with :math:`e_l = l^d - l`,
:math:`e_\\delta = \\delta_0 - \\delta`, so output boxes are invariant and small ones are reached. What needs a
proof is the internal dynamics. With :math:`\\eta = \\gamma_{0j} = \\theta_0 - \\theta_j` (heading against the
boundary tangent) and :math:`\\beta = \\gamma_{0j} - \\gamma_{ij} = \\theta_0 - \\theta_i - \\psi_{ij}` (the
law's determinant is :math:`\\cos\\beta`, singular at odd multiples of :math:`\\pi/2`), differentiating
along (1) with the law (10)-(11) gives (checked against ``sim/controllers.py::sdoc_law`` by finite differences
in ``tests/verify/formation/test_navigation_sdoc.py``)

.. math::

    \\cos\\beta\\;\\dot\\eta = \\kappa A - \\frac{A\\sin\\eta - k_0 e_\\delta\\cos\\beta\\cos\\eta}{d}, \\qquad
    A = k_1 e_l + v_i\\cos\\psi_{ij} - k_0 e_\\delta\\sin\\beta,

where :math:`A/\\cos\\beta` is the speed at which the camera point slides along the boundary and
:math:`\\kappa` the rate at which the boundary tangent turns per unit of that sliding (the curvature of the
:math:`\\delta`-offset of the boundary). The heading settles along the sliding direction:
:math:`\\varepsilon = \\eta` when :math:`A/\\cos\\beta > 0` and :math:`\\varepsilon = \\eta - \\pi` when it is
negative. Multiplying by :math:`\\operatorname{sign}(\\cos\\beta)\\cos\\beta > 0` is a positive time rescaling
(it keeps invariant and attracting sets), and the result is multilinear in the parameters
:math:`(v_i, e_l, e_\\delta, \\cos\\psi, \\cos\\beta, \\sin\\beta, \\kappa)`; exact ``angle_band`` claims on
:math:`1 - \\cos\\varepsilon` then give the domain (invariant band) and the goal (attracting band), as for SBC.

Modelling assumptions (stated in the result's reason):

* **Obstacle boundary.** A circle of radius :math:`R` gives :math:`\\kappa = 1/(R + \\delta)`; a polygon is
  straight along an edge (:math:`\\kappa = 0`) and a circle of radius 0 at a convex vertex
  (:math:`\\kappa = 1/\\delta`), so :math:`\\kappa \\in [0, 1/\\delta_{min}]`. The nearest boundary point is unique
  (convex obstacle), as ``sim/obstacles.py`` computes it.
* **Geometry box.** :math:`\\psi_{ij}` within ``SDOC_PSI_HALF_WIDTH`` of the bearing of the robot's desired
  place from the SDoC's leader, and :math:`|\\cos\\beta| \\ge \\sin(\\text{SDOC_SINGULAR_MARGIN})` (a margin from
  the singular set, on either branch :math:`\\beta \\approx 0` or :math:`\\beta \\approx \\pi`). Neither is a
  state of the certificate: they move with the leader past the obstacle, and the certificate holds while they
  stay in the box (as SBC's certificates hold while the leader's inputs stay in their envelope). When the
  leader has passed the obstacle, :math:`\\beta \\to \\pm\\pi/2` and the rules must hand over (``delta >= da``).
* **Validity.** :math:`l \\le l^d + E_l < r_2` (leader in range), :math:`0 < \\delta_0 - E_\\delta` (no contact)
  and :math:`\\delta_0 + E_\\delta` below the ``delta < c`` threshold of the rule selecting the SDoC.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

from hybrid.formation import CircleObstacle, Formation, Obstacle, SDoC
from proofs.certificate import Claim
from proofs.controllers import ObstacleSpec, SdocSpec
from proofs.formation_claims import AngleBandData, vertices
from proofs.verdict import Verdict
from verify.exact_rounding import near
from verify.sos.certify import certify_claim

from ..exact import arc_box, to_fraction
from ..internal import E, Envelope, InternalModel, OutputBox, polynomial_system
from ..kit import (
    BAND_DEN,
    DOMAIN_BAND,
    ControllerResult,
    DomainOptions,
    Region,
    certify_goal_band,
    largest_domain_box,
    limited_robot,
    orientation_domain,
    prove_domain,
    required_orientation,
    shrink_note,
    unchecked_limits_note,
    validity_margin,
)
from .base import CertifyContext, KindCertifier

__all__ = ["SDOC_PARAMETERS", "SDOC_PSI_HALF_WIDTH", "SDOC_SINGULAR_MARGIN", "SDoCResult", "SDoCGeometry",
           "sdoc_internal_model", "sdoc_eta_dot", "certify_sdoc", "SDoCCertifier", "CERTIFIER"]

SDOC_PARAMETERS = ("v_l", "e_l", "e_d", "c_psi", "c_b", "s_b", "kap")
#: Half-width of the bearing box around the robot's desired place seen from the SDoC's leader [rad].
SDOC_PSI_HALF_WIDTH = math.radians(30.0)
#: Margin of beta from the singular set (2k+1) pi/2 [rad]: |cos beta| >= sin(margin).
SDOC_SINGULAR_MARGIN = math.radians(30.0)
BRANCHES = (("beta0", 0.0), ("betapi", math.pi))  # the two sides of the singular set


@dataclass(frozen=True)
class SDoCGeometry:
    """The parameter box of the geometry the certificate assumes (angles in radians)."""

    psi_centre: float
    psi_half_width: float
    beta_half_width: float  # around 0 and around pi
    curvature: str  # how kappa is bounded
    obstacle: str


@dataclass(frozen=True)
class SDoCResult(ControllerResult):
    """A :class:`ControllerResult` whose regions' ``e_l`` is the separation error; ``e_psi`` is unused (0).

    The distance-to-obstacle half-widths are ``e_delta_domain`` and ``e_delta_goal`` [m]; ``rho`` bounds
    :math:`1 - \\cos\\varepsilon`, :math:`\\varepsilon` the heading error against the sliding direction.
    """

    e_delta_domain: float | None = None
    e_delta_goal: float | None = None
    geometry: SDoCGeometry | None = None


def sdoc_eta_dot(k0, k1, d, v, e_l, e_d, psi, beta, kappa, eta):
    """Numeric :math:`\\dot\\eta` of the model (un-rescaled), for cross-checks against the simulator."""
    a = k1 * e_l + v * math.cos(psi) - k0 * e_d * math.sin(beta)
    return (kappa * a - (a * math.sin(eta) - k0 * e_d * math.cos(beta) * math.cos(eta)) / d) / math.cos(beta)


def _q(x: Fraction) -> sp.Rational:
    return sp.Rational(x.numerator, x.denominator)


def _rescaled(k0: Fraction, k1: Fraction, d: Fraction, sign_cos: int, flip: int) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """``sign(cos beta) cos(beta)`` times ``(eta', v, w)`` with ``eta = e + (pi if flip == -1 else 0)``.

    The scaled inputs are the numerators of (10)-(11) (their denominator is ``cos beta``), polynomial in
    ``sin e, cos e`` and the parameters.
    """
    v, el, ed, cp, cb, sb, kap = (sp.Symbol(p, real=True) for p in SDOC_PARAMETERS)
    a = _q(k1) * el + v * cp
    big_a = a - _q(k0) * ed * sb
    s0 = _q(k0) * ed
    sin_eta, cos_eta = flip * sp.sin(E), flip * sp.cos(E)
    e_dot = sign_cos * (kap * big_a - (big_a * sin_eta - s0 * cb * cos_eta) / _q(d))
    v_num = sign_cos * (a * cos_eta + s0 * (sin_eta * cb - cos_eta * sb))
    w_num = sign_cos * (a * sin_eta - s0 * (cos_eta * cb + sin_eta * sb)) / _q(d)
    return sp.expand(e_dot), sp.expand(v_num), sp.expand(w_num)


def _delta_margin(formation: Formation, ctrl: SDoC) -> float:
    """``delta0`` (no contact) and the room below the ``delta < c`` atoms of the rules selecting ``ctrl``."""
    margin = ctrl.delta0
    consts = {sp.Symbol(k, real=True): v for k, v in formation.constant_values().items()}
    for rule in formation.rules_of(ctrl.robot):
        if rule.controller != ctrl.name:
            continue
        atoms = list(rule.guard.args) if isinstance(rule.guard, sp.And) else [rule.guard]
        for atom in atoms:
            if isinstance(atom, sp.StrictLessThan | sp.LessThan) and str(atom.lhs).startswith("delta"):
                bound = atom.rhs.subs(consts)
                if bound.is_number:
                    margin = min(margin, float(bound) - ctrl.delta0)
    return margin


def _psi_centre(formation: Formation, ctrl: SDoC) -> float | None:
    """Bearing of the robot's desired controlled point seen from the leader (desired mode, steady state)."""
    shape = formation.desired_shape()
    if ctrl.robot not in shape or ctrl.leader not in shape:
        return None
    cx, cy = shape[ctrl.robot]
    lx, ly = shape[ctrl.leader]
    d = formation.robot(ctrl.robot).d
    return math.atan2(cy - ly, cx + d - lx)  # headings are all 0 in the desired steady state


def sdoc_internal_model(ctrl: SDoC, d: float, env: Envelope, e_l: Fraction, e_d: Fraction, psi: tuple[float, float],
                        beta: tuple[float, float], kappa: tuple[Fraction, Fraction],
                        obstacle: Obstacle | None = None) -> InternalModel | None:
    """Internal dynamics of SDoC on one branch (time-rescaled, heading error against the sliding direction).

    Returns None when the box touches the singular set (``cos beta`` not of one sign) or the sliding speed
    ``A / cos beta`` changes sign on the box (the heading has no single direction to settle along). With the
    ``obstacle`` (whose curvature ``kappa`` is), the model names its controller (:class:`proofs.controllers.SdocSpec`)
    and the checker re-derives the closed loop from it.
    """
    (cp_lo, cp_hi), _ = arc_box(*psi)
    (cb_lo, cb_hi), (sb_lo, sb_hi) = arc_box(*beta)
    if cb_lo <= 0 <= cb_hi:
        return None
    sign_cos = 1 if cb_lo > 0 else -1
    box = ((env.v_lo, env.v_hi), (-e_l, e_l), (-e_d, e_d), (cp_lo, cp_hi), (cb_lo, cb_hi), (sb_lo, sb_hi), kappa)
    k0, k1 = to_fraction(ctrl.k0), to_fraction(ctrl.k1)
    # A is multilinear in the parameters: its sign on the box is decided at the vertices
    signs = {(k1 * vert[1] + vert[0] * vert[3] - k0 * vert[2] * vert[5]) * sign_cos > 0 for vert in vertices(box)}
    if len(signs) != 1:
        return None
    flip = 1 if signs.pop() else -1
    e_dot, v_num, w_num = _rescaled(k0, k1, to_fraction(d), sign_cos, flip)
    scale = sp.Integer(sign_cos) * sp.Symbol("c_b", real=True)
    spec = None
    if obstacle is not None:
        spec = SdocSpec(ctrl.name, ctrl.robot, ctrl.leader, _obstacle_spec(obstacle), k0, k1, to_fraction(d),
                        to_fraction(ctrl.l_d), to_fraction(ctrl.delta0), e_l, e_d, (env.v_lo, env.v_hi),
                        (Fraction(psi[0]), Fraction(psi[1])), (Fraction(beta[0]), Fraction(beta[1])), sign_cos, flip)
    return InternalModel(ctrl.name, polynomial_system(e_dot, SDOC_PARAMETERS, box), e_dot, SDOC_PARAMETERS, box,
                         (v_num, w_num), scale, spec)


def _obstacle_spec(obstacle: Obstacle) -> ObstacleSpec:
    """The obstacle as the checker reads it (the config's decimals, exactly)."""
    if isinstance(obstacle, CircleObstacle):
        return ObstacleSpec(obstacle.name, "circle", tuple(to_fraction(x) for x in obstacle.center),
                            to_fraction(obstacle.radius))
    return ObstacleSpec(obstacle.name, "polygon", vertices=tuple((to_fraction(x), to_fraction(y))
                                                                 for x, y in obstacle.vertices))


def _kappa_box(obstacle, delta0: float, e_d: Fraction) -> tuple[tuple[Fraction, Fraction], str]:
    lo_delta = to_fraction(delta0) - e_d
    if isinstance(obstacle, CircleObstacle):
        radius = to_fraction(obstacle.radius)
        return ((1 / (radius + to_fraction(delta0) + e_d), 1 / (radius + lo_delta)),
                f"circle of radius {obstacle.radius:g}: kappa = 1/(R + delta)")
    return (Fraction(0), 1 / lo_delta), "polygon: straight edges (kappa = 0) or convex vertices (kappa = 1/delta)"


def certify_sdoc(formation: Formation, ctrl: SDoC, envelopes: dict[str, Envelope],
                 results: dict[str, ControllerResult], options: DomainOptions = DomainOptions()) -> ControllerResult:
    """Domain and goal of one SDoC (module docstring): exact ``angle_band`` certificates on both branches."""
    start = time.perf_counter()
    d = formation.robot(ctrl.robot).d
    robot = formation.robot(ctrl.robot)
    env = envelopes[ctrl.leader]
    obstacle = formation.obstacle(ctrl.obstacle)
    e_required = required_orientation(formation, options, "c1")
    scans: dict = {}

    def result(verdict, reason, domain=None, goal=None, certs=(), ed_dom=None, ed_goal=None, geom=None):
        return SDoCResult(ctrl.name, ctrl.robot, "SDoC", verdict, reason, domain, goal, None, scans, tuple(certs),
                          time.perf_counter() - start, e_delta_domain=ed_dom, e_delta_goal=ed_goal,
                          geometry=geom)

    limited = limited_robot(formation, ctrl.robot, options)
    if ctrl.k0 <= 0 or ctrl.k1 <= 0:
        # (12): e_l' = -k1 e_l, e_delta' = -k0 e_delta exactly; a non-positive gain keeps or grows the errors
        return result(Verdict.REFUTED, f"gains k0 = {ctrl.k0:g}, k1 = {ctrl.k1:g}: the exact output dynamics (12) "
                                       "do not decay, so no output box around the goal is attracting")
    psi_c = _psi_centre(formation, ctrl)
    if psi_c is None:
        return result(Verdict.INCONCLUSIVE, "the robot has no desired place relative to the SDoC's leader, so no "
                                            "bearing box to certify on")
    d_margin = _delta_margin(formation, ctrl)
    if d_margin <= 0:
        return result(Verdict.REFUTED, f"delta0 = {ctrl.delta0:g} is outside the rule selecting {ctrl.name} "
                                       f"(room {d_margin:g} m): the goal is not in the controller's own validity set")
    beta_hw = math.pi / 2 - SDOC_SINGULAR_MARGIN
    psi = (psi_c, SDOC_PSI_HALF_WIDTH)
    geom = SDoCGeometry(psi_c, SDOC_PSI_HALF_WIDTH, beta_hw, _kappa_box(obstacle, ctrl.delta0, Fraction(0))[1],
                        obstacle.name)
    goal_l = to_fraction(options.goal_e_l)
    goal_d = min(goal_l, near(d_margin * 0.5, BAND_DEN, up=False))
    l_max = options.max_e_l_fraction * validity_margin(formation, ctrl.l_d, d)
    d_max = options.max_e_l_fraction * d_margin
    certs, goals, domains, shrunk = [], [], [], []
    for tag, centre in BRANCHES:
        beta = (centre, beta_hw)

        def make(box: OutputBox, beta=beta):
            e_l, e_d = box.e_l, box.e_psi  # e_psi carries the distance-to-obstacle half-width here
            kappa, _ = _kappa_box(obstacle, ctrl.delta0, e_d)
            return sdoc_internal_model(ctrl, d, env, e_l, e_d, psi, beta, kappa, obstacle)

        m_goal = make(OutputBox(goal_l, goal_d))
        if m_goal is None:
            return result(Verdict.INCONCLUSIVE, f"{tag}: the sliding speed A/cos(beta) changes sign on the goal's "
                                                f"geometry box: no heading direction to settle along", geom=geom)
        band = certify_goal_band(m_goal, options)
        scan_goal = scans[f"goal_{tag}"] = band.scan
        if band.unbounded:
            return result(Verdict.REFUTED, f"{tag}: no orientation band where d(1 - cos e)/dt < 0 at every vertex "
                                           f"even with converged outputs", geom=geom)
        rho_G, rho_outer = band.rho, band.rho_outer
        if rho_G is None:
            return result(Verdict.INCONCLUSIVE, f"{tag} goal: {band.result.reason if band.result else 'no level'}",
                          geom=geom)
        certs.append((f"goal_{tag}", band.result.certificate))
        goals.append(rho_G)
        if scan_goal.outer <= e_required:
            return result(Verdict.REFUTED, f"{tag}: even with converged outputs the orientation band ends at "
                                           f"{math.degrees(scan_goal.outer):.2f} deg < c1*pi", certs=certs, geom=geom)

        def guarded(box, make=make):
            m = make(box)
            if m is None:  # a box on which the sliding direction is not defined cannot be a domain
                return _no_band(make(OutputBox(goal_l, goal_d)))
            return m

        def search(e_req, guarded=guarded):
            return largest_domain_box(guarded, l_max, d_max, e_req, options.box_steps, options.grid, limited)

        def prove(e_req, made, rho_outer=rho_outer, tag=tag):
            _, dom_box, m_dom, _ = made
            # with limits: on the domain the unsaturated law stays inside v_max, w_max (saturation never acts)
            rho_D, proved, why = prove_domain(m_dom, e_req, rho_outer, options, limited)
            if rho_D is None:
                return None, why
            return ((dom_box, rho_D), [(f"{n}_{tag}", c) for n, c in proved]), ""

        proved, e_dom, why = orientation_domain(search, prove, e_required, math.acos(1 - float(rho_G)),
                                                limited is not None, options.orientation_steps)
        if proved is None:
            return result(Verdict.INCONCLUSIVE, f"{tag}: {why or 'no output box keeps the orientation band to c1*pi'}",
                          certs=certs, geom=geom)
        ((dom_box, rho_D), dom_certs), scans[f"domain_{tag}"] = proved[0], proved[1]
        certs = dom_certs + certs
        shrunk.append(e_dom)
        domains.append((tag, dom_box, rho_D, make(dom_box)))
    # one domain for both branches: the smaller output box (still invariant: the outputs decay exactly, and
    # the parameters stay inside each branch's box) and a common level, which must be a certified one
    rho_common = min(r for _, _, r, _ in domains)
    for tag, _, rho_D, m_dom in domains:
        if rho_D == rho_common:
            continue
        lo = near(1 - math.cos(math.acos(1 - float(rho_common)) * (1 - DOMAIN_BAND)), BAND_DEN, up=True)
        again = certify_claim(Claim("angle_band", m_dom.system, AngleBandData(lo, rho_common)))
        if again.verdict is not Verdict.CERTIFIED:
            return result(Verdict.INCONCLUSIVE, f"{tag}: the common domain level {float(rho_common):.4g} is not "
                                                f"invariant: {again.reason}", certs=certs, geom=geom)
        certs = [(f"domain_{tag}", again.certificate) if n == f"domain_{tag}" else (n, c) for n, c in certs]
    e_l_dom = min(float(b.e_l) for _, b, _, _ in domains)
    e_d_dom = min(float(b.e_psi) for _, b, _, _ in domains)
    rho_dom = float(rho_common)
    domain = Region(e_l_dom, 0.0, rho_dom)
    goal = Region(float(goal_l), 0.0, max(float(r) for r in goals))
    note = unchecked_limits_note(robot) if limited is None else (
        f"{robot.name}'s inputs certified inside v_max={robot.v_max}, w_max={robot.w_max} on the domain")
    if min(shrunk) < e_required:
        note += "; " + shrink_note(robot, "c1", min(shrunk), e_required)
    reason = (f"domain |l - l^d| <= {e_l_dom:.3g}, |delta - delta0| <= {e_d_dom:.3g}, heading error <= "
              f"{math.degrees(domain.e_theta_bound):.1f} deg; goal |e_l|, |e_delta| <= {float(goal_l):g}, "
              f"{float(goal_d):g}, heading error <= {math.degrees(goal.e_theta_bound):.2f} deg; assuming psi within "
              f"{math.degrees(SDOC_PSI_HALF_WIDTH):.0f} deg of {math.degrees(psi_c):.1f} deg, |cos beta| >= "
              f"{math.sin(SDOC_SINGULAR_MARGIN):.2f} (beta = gamma_0j - gamma_ij at least "
              f"{math.degrees(SDOC_SINGULAR_MARGIN):.0f} deg from the singular (2k+1) pi/2), obstacle {obstacle.name}: "
              f"{geom.curvature}, nearest point unique")
    return result(Verdict.CERTIFIED, "; ".join(x for x in (reason, note) if x), domain, goal, certs, e_d_dom,
                  float(goal_d), geom)


def _no_band(model: InternalModel) -> InternalModel:
    """A model whose scan shows no decrease band (e' = 2 + sin e > 0), so the box bisection rejects that scale."""
    return InternalModel(model.controller, model.system, sp.sin(E) + 2, model.parameters, model.box)


@dataclass(frozen=True)
class SDoCCertifier(KindCertifier):
    """SDoC's certification facet: its domain speaks of the obstacle's geometry, not of poses (no ``pose_domain``)."""

    kind: str = "SDoC"
    cascade: bool = True

    def certify(self, ctx: CertifyContext, ctrl: SDoC) -> ControllerResult:
        return certify_sdoc(ctx.formation, ctrl, ctx.envelopes, ctx.results, ctx.options)

    def describe(self, ctrl: SDoC) -> str:
        return (f"SDoC {ctrl.leader}->{ctrl.robot}  l^d={ctrl.l_d:g} obstacle={ctrl.obstacle} delta0={ctrl.delta0:g} "
                f"k0={ctrl.k0:g} k1={ctrl.k1:g}")


CERTIFIER = SDoCCertifier()
