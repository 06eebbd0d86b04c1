"""Domain and goal of a separation-separation controller (Theorem 2.2), leaders in their goals.

The bearings the follower sees and the leaders' relative heading are not free: with the leaders in
their certified goal sets and the separations inside the output box, they lie in arcs computed by
interval arithmetic (:mod:`verify.formation.geometry`). Those arcs, the leaders' speed envelopes and
the output box are the parameters of the SSC internal dynamics; Theorem 2.2's extra assumptions
(:math:`|v_i - v_j| \\le \\varepsilon_1`, :math:`|\\theta_i - \\theta_j| \\le \\varepsilon_2`) are replaced by
what the leaders' certificates imply, and reported beside the paper's values.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from fractions import Fraction

import mpmath
import sympy as sp

from hybrid.formation import SSC, Formation
from hybrid.kinematics import ssc_linearization
from proofs.certificate import Claim
from proofs.formation_claims import AngleBoundData
from proofs.verdict import Verdict
from verify.exact_rounding import near
from verify.sos.certify import certify_claim

from ..exact import to_fraction, to_sympy
from ..geometry import GoalSpec, PoseBox, direction_arc, iv_point, pose_boxes, unit
from ..internal import Envelope, OutputBox, ssc_internal_model
from ..kit import (
    BAND_DEN,
    DOMAIN_BAND,
    ControllerResult,
    DomainOptions,
    Region,
    certify_goal_band,
    certify_goal_interval,
    contains_goal,
    domain_note,
    exact_min_on_vertices,
    inputs_within,
    leader_goals,
    limited_robot,
    orientation_domain,
    prove_domain,
    region_level,
    required_orientation,
    scan_band,
    validity_margin,
)
from ..leader_following import controlled_point, derived_law, edge_geometry
from .base import CertifyContext, KindCertifier, LeaderFollowingLaw
from .registry import CERTIFIERS

__all__ = ["certify_ssc", "ssc_parameter_arcs", "ssc_mode", "SidedRegion", "ssc_point", "ssc_pose",
           "side_expression", "SSCSwitched", "SSCCertifier", "CERTIFIER"]


@dataclass(frozen=True)
class SidedRegion(Region):
    """An SSC region: the output box and orientation level of :class:`Region`, on one side only.

    SSC fixes two distances, so every output box holds two mirror-image sets of poses; the one certified
    is where the determinant ``d sin(gamma_jk - gamma_ik)`` has the sign of ``side`` (``left``: positive,
    the follower's point to the left of the directed line from ``leaders[0]`` to ``leaders[1]``). The
    mirror of a point of the region is never in it.
    """

    side: str = "left"

    @property
    def det_sign(self) -> int:
        """+1 (left) or -1 (right): the sign of the SSC determinant on this region."""
        return 1 if self.side == "left" else -1


def ssc_mode(formation: Formation, ctrl: SSC) -> str | None:
    """A mode in which the follower runs ``ctrl`` (the desired mode first)."""
    names = [formation.desired_mode] + [m.name for m in formation.modes if m.name != formation.desired_mode]
    for name in names:
        if formation.mode(name).controller_of(ctrl.robot) == ctrl.name:
            return name
    return None


def ssc_parameter_arcs(formation: Formation, ctrl: SSC, mode: str, goals: dict[str, GoalSpec], e_l: float):
    """Arcs ``((psi_ik), (psi_jk), (theta_i - theta_j))`` as (centre, half-width), or None (singular/unknown)."""
    poses = pose_boxes(formation, mode, goals, CERTIFIERS)
    if not all(ld in poses for ld in ctrl.leaders):
        return None
    ci, cj = poses[ctrl.leaders[0]], poses[ctrl.leaders[1]]
    p = ssc_point(ci, cj, iv_point(ctrl.l_d[0], e_l), iv_point(ctrl.l_d[1], e_l), ctrl.side)
    if p is None:
        return None
    arcs = []
    for c in (ci, cj):
        arc = direction_arc(p[0] - c.x, p[1] - c.y)
        if arc is None:
            return None
        th_mid, th_rad = float(c.theta.mid), float(c.theta.delta) / 2
        arcs.append((arc[0] - th_mid, arc[1] + th_rad + 1e-12))
    dt = ci.theta - cj.theta
    arcs.append((float(dt.mid), float(dt.delta) / 2 + 1e-12))
    return tuple(arcs)


def certify_ssc(formation: Formation, ctrl: SSC, envelopes: dict[str, Envelope],
                results: dict[str, ControllerResult], options: DomainOptions = DomainOptions(),
                law_w=None) -> ControllerResult:
    """Domain and goal of one SSC, its leaders in their certified goals (cascade assumption)."""
    start = time.perf_counter()
    d = formation.robot(ctrl.robot).d
    e_required = required_orientation(formation, options, "c2")
    mode = ssc_mode(formation, ctrl)
    goals = leader_goals(results)
    env_i, env_j = envelopes[ctrl.leaders[0]], envelopes[ctrl.leaders[1]]
    scans: dict = {}
    interval = None

    def result(verdict, reason, domain=None, goal=None, certs=()):
        return ControllerResult(ctrl.name, ctrl.robot, "SSC", verdict, reason, domain, goal, None, scans,
                                tuple(certs), time.perf_counter() - start, interval)

    if mode is None:
        return result(Verdict.INCONCLUSIVE, "no declared mode uses this controller")
    robot = formation.robot(ctrl.robot)
    limited = limited_robot(formation, ctrl.robot, options)

    def make(e_l: float):
        arcs = ssc_parameter_arcs(formation, ctrl, mode, goals, e_l)
        if arcs is None:
            return None
        model, D, _ = ssc_internal_model(ctrl, d, env_i, env_j, OutputBox(near(e_l, BAND_DEN, up=True)), arcs[:2],
                                         arcs[2], law_w)
        # the time rescaling needs D > 0 on the whole box (D is multilinear: its vertices decide)
        d_min = exact_min_on_vertices(D, model.parameters, model.box, {"s_e": Fraction(0), "c_e": Fraction(1)})
        if d_min <= 0:
            return None
        return model, D, d_min, arcs

    goal_made = make(options.goal_e_l)
    if goal_made is None:
        return result(Verdict.REFUTED, "the goal's parameter box reaches the SSC singular set (collinear robots) "
                                       "or the leaders' goals are not certified")
    m_goal, D_goal, dmin_goal, arcs_goal = goal_made
    band = certify_goal_band(m_goal, options)
    scan_goal = scans["goal"] = band.scan
    if band.unbounded:
        return result(Verdict.REFUTED, "no orientation band where d(1 - cos e)/dt < 0 at every vertex even with "
                                       "converged outputs")
    if band.rho is None:
        return result(Verdict.INCONCLUSIVE, f"goal: {band.result.reason if band.result else 'no admissible level'}")
    # D > 0 on the goal box, proved exactly (angle_bound of -D <= -m)
    nonsingular = _nonsingular(m_goal, D_goal, dmin_goal)
    if nonsingular.verdict is not Verdict.CERTIFIED:
        return result(Verdict.INCONCLUSIVE, f"nonsingularity: {nonsingular.reason}")
    certs = [("goal", band.result.certificate), ("goal_nonsingular", nonsingular.certificate)]
    goal = SidedRegion(options.goal_e_l, 0.0, float(band.rho), ctrl.side)
    interval = certify_goal_interval(m_goal, scan_goal, certs)
    if scan_goal.outer <= e_required:
        return result(Verdict.REFUTED, f"even with converged outputs the orientation band ends at "
                                       f"{math.degrees(scan_goal.outer):.2f} deg < c2*pi", None, goal, certs)
    margin = min(validity_margin(formation, ld, d) for ld in ctrl.l_d)

    memo: dict = {}

    def made_and_scan(scale):
        """The model at a box scale and its scan (independent of the orientation asked for: memoised)."""
        if scale not in memo:
            made = make(options.max_e_l_fraction * margin * scale)
            memo[scale] = (made, None if made is None else scan_band(made[0], options.grid))
        return memo[scale]

    def search(e_req):
        """The largest separation box whose band still reaches ``e_req`` (and whose inputs fit the limits)."""
        best = None
        lo, hi = 0.0, 1.0
        for step in range(options.box_steps + 1):
            scale = hi if step == 0 else 0.5 * (lo + hi)
            made, scan = made_and_scan(scale)
            ok = False
            # a domain must contain its own goal: a box narrower than the goal's is no domain at all
            if made is not None and options.max_e_l_fraction * margin * scale >= options.goal_e_l:
                ok = (scan.ok and scan.inner < e_req * (1 - 1.5 * DOMAIN_BAND)
                      and scan.outer > e_req * (1 + DOMAIN_BAND)
                      and (limited is None or inputs_within(made[0], e_req, limited)))
            if ok:
                best = (scale, made, scan)
                if step == 0:
                    break
                lo = scale
            else:
                hi = scale
        return best

    def prove(e_req, found):
        scale, (m_dom, D_dom, dmin_dom, _), _ = found

        def nonsingular_domain():
            nonsing_dom = _nonsingular(m_dom, D_dom, dmin_dom)
            if nonsing_dom.verdict is not Verdict.CERTIFIED:
                return [], f"domain nonsingularity: {nonsing_dom.reason}"
            return [("domain_nonsingular", nonsing_dom.certificate)], ""

        rho_d, proved, why = prove_domain(m_dom, e_req, band.rho_outer, options, limited, nonsingular_domain)
        if rho_d is None:
            return None, why
        return (SidedRegion(options.max_e_l_fraction * margin * scale, 0.0, float(rho_d), ctrl.side), proved), ""

    proved, e_dom, why = orientation_domain(search, prove, e_required, goal.e_theta_bound, limited is not None,
                                            options.orientation_steps)
    if proved is None:
        return result(Verdict.INCONCLUSIVE, why or "no separation box keeps the orientation band out to c2*pi",
                      None, goal, certs)
    (domain, dom_certs), scans["domain"] = proved[0], proved[1]
    if not contains_goal(domain, goal):
        return result(Verdict.INCONCLUSIVE, f"the largest domain proved (|e_l| <= {domain.e_l:.3g} m, |e| <= "
                                            f"{math.degrees(domain.e_theta_bound):.1f} deg) does not contain the "
                                            f"goal (|e_l| <= {goal.e_l:.3g} m): not a certified domain", None, goal,
                      certs)
    certs = dom_certs + certs
    note = domain_note(robot, options, e_dom, e_required, "c2")
    return result(Verdict.CERTIFIED, note, domain, goal, certs)


def _nonsingular(model, det, det_min):
    """``D > 0`` on the model's box, exactly: ``angle_bound`` of ``-D <= -m`` (``m`` just below its minimum)."""
    return certify_claim(Claim("angle_bound", model.system,
                               AngleBoundData(-det, -near(float(det_min) * 0.999, BAND_DEN, up=False), Fraction(1))))


def ssc_point(ci: PoseBox, cj: PoseBox, l_i, l_j, side: str):
    """Enclosure of the point at distances ``l_i``, ``l_j`` from the two centres on ``side``, or None."""
    dx, dy = cj.x - ci.x, cj.y - ci.y
    b2 = dx * dx + dy * dy
    if b2.a <= 0:
        return None
    b = mpmath.iv.sqrt(b2)
    along = (l_i * l_i - l_j * l_j + b2) / (2 * b)
    h2 = l_i * l_i - along * along
    if h2.a <= 0:
        return None
    h = mpmath.iv.sqrt(h2)
    ux, uy = dx / b, dy / b
    sign = 1 if side == "left" else -1
    return ci.x + along * ux - sign * h * uy, ci.y + along * uy + sign * h * ux


def ssc_pose(ci: PoseBox, cj: PoseBox, ctrl: SSC, d: float, goal: GoalSpec) -> PoseBox | None:
    """Interval enclosure of the follower's pose, its leaders in ``ci``, ``cj`` and itself in ``goal``."""
    p = ssc_point(ci, cj, iv_point(ctrl.l_d[0], goal.e_l), iv_point(ctrl.l_d[1], goal.e_l), ctrl.side)
    if p is None:
        return None
    th = ci.theta - iv_point(0.0, goal.e_theta)
    hx, hy = unit(th)
    return PoseBox(p[0] - d * hx, p[1] - d * hy, th, p[0], p[1])


def side_expression(poses, ctrl: SSC) -> sp.Expr:
    """``cross(C_j - C_i, P_k - C_i)``: positive iff the follower's point is left of leaders[0] -> leaders[1].

    It has the sign of the SSC determinant ``d sin(gamma_jk - gamma_ik)`` (both are the orientation of the
    triangle ``C_i, C_j, P_k``), so a side constraint is what tells a certified SSC state from its mirror.
    ``poses``: a :class:`verify.formation.prepares.SymbolicPoses`.
    """
    ci, cj, pk = poses.pose(ctrl.leaders[0]), poses.pose(ctrl.leaders[1]), poses.pose(ctrl.robot)
    return (cj[0] - ci[0]) * (pk[3] - ci[1]) - (cj[1] - ci[1]) * (pk[2] - ci[0])


@dataclass(frozen=True)
class SSCSwitched(LeaderFollowingLaw):
    """SSC in the switched analysis of Section 3.2: the follower's shared-error law, (7) on any backend."""

    shared_error: bool = True

    def shared_gain(self, ctrl: SSC) -> float:
        return ctrl.k1

    def velocity(self, B, ctrl: SSC, leaders, pose, d, psi_d=None) -> tuple:
        (pose_i, vel_i), (pose_j, vel_j) = leaders
        pk = controlled_point(B, pose, d)
        li, _, _, ci, si = edge_geometry(B, pose_i, pk)
        lj, _, _, cj, sj = edge_geometry(B, pose_j, pk)
        k1 = B.const(to_fraction(ctrl.k1))
        s_ik = k1 * (B.const(to_fraction(ctrl.l_d[0])) - li)
        s_jk = k1 * (B.const(to_fraction(ctrl.l_d[1])) - lj)
        v, w = derived_law(ssc_linearization, B)(s_ik=s_ik, s_jk=s_jk, psi_ik=B.atan2(si, ci),
                                                 psi_jk=B.atan2(sj, cj), theta_i=pose_i[2], theta_j=pose_j[2],
                                                 theta_k=pose[2], v_i=vel_i[0], v_j=vel_j[0], d=d)
        return v, w


@dataclass(frozen=True)
class SSCCertifier(KindCertifier):
    """SSC's certification facet (see :class:`verify.formation.kinds.base.KindCertifier`)."""

    kind: str = "SSC"
    pose_domain: bool = True
    sided: bool = True
    cascade: bool = True
    paper_constant: str | None = "c2"
    theorem_condition: str = ("leaders in their certified goals (cascade); Theorem 2.2's eps1, eps2 replaced by "
                              "the leaders' certified envelopes")
    switched: LeaderFollowingLaw | None = SSCSwitched()

    def certify(self, ctx: CertifyContext, ctrl: SSC) -> ControllerResult:
        return certify_ssc(ctx.formation, ctrl, ctx.envelopes, ctx.results, ctx.options)

    def describe(self, ctrl: SSC) -> str:
        return (f"SSC  {ctrl.leaders[0]},{ctrl.leaders[1]}->{ctrl.robot}  l^d=({ctrl.l_d[0]:g}, {ctrl.l_d[1]:g}) "
                f"k1={ctrl.k1:g} side={ctrl.side}")

    def set_points(self, ctrl: SSC) -> dict[str, float]:
        return dict(zip(ctrl.leaders, ctrl.l_d, strict=True))

    def pose_box(self, boxes, ctrl: SSC, d: float, goal: GoalSpec) -> PoseBox | None:
        if not all(ld in boxes for ld in ctrl.leaders):
            return None
        return ssc_pose(boxes[ctrl.leaders[0]], boxes[ctrl.leaders[1]], ctrl, d, goal)

    def symbolic_pose(self, poses, ctrl: SSC, region: Region, robot: str, e) -> tuple:
        ci, cj = poses.pose(ctrl.leaders[0]), poses.pose(ctrl.leaders[1])
        a = poses.var(f"l1_{ctrl.name}", ctrl.l_d[0], region.e_l)
        b = poses.var(f"l2_{ctrl.name}", ctrl.l_d[1], region.e_l)
        poses.known[(ctrl.leaders[0], robot)] = a
        poses.known[(ctrl.leaders[1], robot)] = b
        dx, dy = cj[0] - ci[0], cj[1] - ci[1]
        base2 = dx**2 + dy**2
        along = (a**2 - b**2 + base2) / (2 * sp.sqrt(base2))
        h = sp.sqrt(a**2 - along**2)
        ux, uy = dx / sp.sqrt(base2), dy / sp.sqrt(base2)
        sign = 1 if ctrl.side == "left" else -1
        return ci[0] + along * ux - sign * h * uy, ci[1] + along * uy + sign * h * ux, ci[4] - e

    def domain_constraints(self, poses, ctrl: SSC, robot: str, region: Region) -> list:
        th_k = poses.pose(robot)[4]
        rho = region_level(region)
        out = []
        for n, (leader, ld) in enumerate(zip(ctrl.leaders, ctrl.l_d, strict=True)):
            dist = poses.distance(leader, robot)
            out.append((f"separation_{n}", f"|l_{leader}{robot} - l^d| <= {region.e_l:.6g}", dist - to_sympy(ld),
                        -to_sympy(region.e_l), to_sympy(region.e_l), False))
        th_i = poses.pose(ctrl.leaders[0])[4]
        out.append(("orientation", f"1 - cos(e) <= {float(rho):.6g}", 1 - sp.cos(th_i - th_k), None, to_sympy(rho),
                    False))
        # the certified side: the mirror image of a domain point has the same separations but is not in it
        side = getattr(region, "side", ctrl.side)
        cross = side_expression(poses, ctrl)
        if side == "left":
            out.append(("side", f"{robot} left of {ctrl.leaders[0]}->{ctrl.leaders[1]} (det > 0)", cross,
                        Fraction(0), None, True))
        else:
            out.append(("side", f"{robot} right of {ctrl.leaders[0]}->{ctrl.leaders[1]} (det < 0)", -cross,
                        Fraction(0), None, True))
        return out


CERTIFIER = SSCCertifier()
