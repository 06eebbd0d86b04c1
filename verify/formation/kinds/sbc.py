"""SBC, separation-bearing control (Theorem 2.1): its certification pipeline and the facets verify asks of it.

The pipeline is the kit's (:mod:`verify.formation.kit`): scan and band of the goal model (the output box of
converged errors), then the largest output box whose band still reaches c1*pi, its inputs inside the robot's
limits, and the goal envelope the robot's own followers take as their leader's. A leader that is itself an
SBC in its goal enters through its own law (:func:`verify.formation.internal.sbc_joint_model`) instead of an
envelope (:func:`joint_leader`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

from hybrid.formation import SBC, Formation
from hybrid.kinematics import sbc_linearization
from proofs.verdict import Verdict
from verify.exact_rounding import near

from ..exact import grid_rational, to_fraction, to_sympy
from ..geometry import GoalSpec, PoseBox, iv_point, unit
from ..internal import Envelope, OutputBox, sbc_internal_model, sbc_joint_model
from ..kit import (
    BAND_DEN,
    ControllerResult,
    DomainOptions,
    Region,
    certify_envelope,
    certify_goal_band,
    certify_goal_interval,
    domain_note,
    largest_domain_box,
    limited_robot,
    orientation_domain,
    prove_domain,
    region_level,
    required_orientation,
    validity_margin,
)
from ..leader_following import controlled_point, derived_law, edge_geometry, unit_vector
from .base import BearingSetPoint, CertifyContext, KindCertifier, LeaderFollowingLaw

__all__ = ["certify_sbc", "joint_leader", "sbc_pose", "SBCSwitched", "SBCCertifier", "CERTIFIER"]


def certify_sbc(formation: Formation, ctrl: SBC, leader_env: Envelope, options: DomainOptions = DomainOptions(),
                law_w=None, law_v=None, joint: tuple | None = None, need_envelope: bool = True) -> ControllerResult:
    """Domain, goal and goal envelope of one separation-bearing controller.

    Parameters
    ----------
    formation : Formation
        The config.
    ctrl : SBC
        The controller.
    leader_env : Envelope
        The leader's input envelope (the theorems' bounds, or the leader's certified goal envelope).
    options : DomainOptions
        Domain and goal sizes, scan grid, back-offs, input limits.
    law_w, law_v : sympy expressions or None
        A substitute control law (tests: mutated laws); None: the one derived in :mod:`hybrid.kinematics`.
    joint : tuple or None
        ``(leader_ctrl, leader_result, grand_env)``: the leader runs an SBC and sits in its goal; its inputs
        enter through its own law (:func:`sbc_joint_model`) instead of the envelope ``leader_env``.
    need_envelope : bool
        Certify the goal envelope (only a robot that leads someone needs one).

    Returns
    -------
    ControllerResult
    """
    start = time.perf_counter()
    d = formation.robot(ctrl.robot).d
    if joint is not None:
        leader_ctrl, leader_res, grand_env = joint
        d_l = formation.robot(leader_ctrl.robot).d
        lbox = OutputBox(to_fraction(leader_res.goal.e_l), near(leader_res.goal.e_psi, BAND_DEN, up=True))

        def sbc_model(c, _d, _env, box, lw=None, lv=None):
            return sbc_joint_model(c, _d, leader_ctrl, d_l, grand_env, lbox, leader_res.goal.e_theta_bound, box, lw, lv)
    else:
        sbc_model = sbc_internal_model
    e_required = required_orientation(formation, options, "c1")
    goal_box = OutputBox(to_fraction(options.goal_e_l), near(options.goal_e_psi, BAND_DEN, up=True))
    m_goal = sbc_model(ctrl, d, leader_env, goal_box, law_w, law_v)
    band = certify_goal_band(m_goal, options)
    scan_goal = band.scan
    scans = {"goal": scan_goal}
    interval = None

    def result(verdict, reason, domain=None, goal=None, env=None, certs=()):
        return ControllerResult(ctrl.name, ctrl.robot, "SBC", verdict, reason, domain, goal, env, scans,
                                tuple(certs), time.perf_counter() - start, interval)

    if band.unbounded:
        return result(Verdict.REFUTED, "no orientation band where d(1 - cos e)/dt < 0 at every vertex even with "
                                       "converged outputs: the internal dynamics are not bounded under these inputs")
    # goal: from the widest band the converged outputs allow, into the smallest level
    if band.rho is None:
        return result(Verdict.INCONCLUSIVE, f"goal: {band.result.reason if band.result else 'no admissible level'}")
    certs = [("goal", band.result.certificate)]
    goal = Region(float(goal_box.e_l), float(goal_box.e_psi), float(band.rho))
    interval = certify_goal_interval(m_goal, scan_goal, certs)
    if scan_goal.outer <= e_required:
        return result(Verdict.REFUTED, f"even with converged outputs the orientation band ends at "
                                       f"{math.degrees(scan_goal.outer):.2f} deg < c1*pi = "
                                       f"{math.degrees(e_required):.2f} deg", None, goal, None, certs)
    margin = validity_margin(formation, ctrl.l_d, d)
    robot = formation.robot(ctrl.robot)
    limited = limited_robot(formation, ctrl.robot, options)

    memo: dict = {}

    def search(e_req):
        # below c1*pi (the shrink ladder) a coarser box bisection is enough: the volume ranking is coarse too
        steps = options.box_steps if e_req >= e_required else min(options.box_steps, 6)
        return largest_domain_box(lambda box: sbc_model(ctrl, d, leader_env, box, law_w, law_v),
                                  options.max_e_l_fraction * margin, options.max_e_psi, e_req,
                                  steps, options.grid, limited, memo)

    def prove(e_req, made):
        _, dom_box, m_dom, _ = made
        rho_d, proved, why = prove_domain(m_dom, e_req, band.rho_outer, options, limited)
        if rho_d is None:
            return None, why
        return (Region(float(dom_box.e_l), float(dom_box.e_psi), float(rho_d)), proved), ""

    proved, e_dom, why = orientation_domain(search, prove, e_required, goal.e_theta_bound, limited is not None,
                                            options.orientation_steps)
    if proved is None:
        return result(Verdict.INCONCLUSIVE, why or "no output box keeps the orientation band out to c1*pi",
                      None, goal, None, certs)
    (domain, dom_certs), scans["domain"] = proved[0], proved[1]
    certs = dom_certs[:1] + certs + dom_certs[1:]
    note = domain_note(robot, options, e_dom, e_required, "c1")
    if not need_envelope:
        return result(Verdict.CERTIFIED, note, domain, goal, None, certs)
    env, env_certs, why = certify_envelope(m_goal, band.rho, options.back_off)
    certs += env_certs
    reason = "; ".join(x for x in (note, "" if env is not None else f"goal envelope not certified: {why}") if x)
    return result(Verdict.CERTIFIED, reason, domain, goal, env, certs)


def joint_leader(formation: Formation, ctrl: SBC, results, envelopes):
    """``(leader's SBC, its result, its leader's envelope)`` when the leader's only controller is a certified SBC."""
    if ctrl.leader == formation.reference.robot:
        return None
    palette = formation.palette(ctrl.leader)
    if len(palette) != 1 or not isinstance(palette[0], SBC):
        return None
    res = results.get(palette[0].name)
    if res is None or res.goal is None or palette[0].leader not in envelopes:
        return None
    return palette[0], res, envelopes[palette[0].leader]


def sbc_pose(leader: PoseBox, ctrl: SBC, d: float, goal: GoalSpec) -> PoseBox:
    """Interval enclosure of the follower's pose, its leader in ``leader`` and itself in ``goal``."""
    th = leader.theta - iv_point(0.0, goal.e_theta)
    l = iv_point(ctrl.l_d, goal.e_l)
    ang = leader.theta + iv_point(ctrl.psi_d, goal.e_psi)
    cx, cy = unit(ang)
    px, py = leader.x + l * cx, leader.y + l * cy
    hx, hy = unit(th)
    return PoseBox(px - d * hx, py - d * hy, th, px, py)


@dataclass(frozen=True)
class SBCSwitched(LeaderFollowingLaw):
    """SBC in the switched analysis of Section 3.2: a bearing law, (3) on any arithmetic backend."""

    def bearing(self, ctrl: SBC) -> BearingSetPoint:
        return BearingSetPoint(ctrl.leader, ctrl.l_d, ctrl.psi_d)

    def velocity(self, B, ctrl: SBC, leaders, pose, d, psi_d=None) -> tuple:
        ((pose_i, vel_i),) = leaders
        l, rx, ry, cpsi, spsi = edge_geometry(B, pose_i, controlled_point(B, pose, d))
        psi = B.atan2(spsi, cpsi)
        psi_d = B.const(to_fraction(ctrl.psi_d) if psi_d is None else psi_d)
        # psi^d - psi as the angle from the actual to the desired bearing (principal value, no wrap)
        cd, sd = unit_vector(B, psi_d)
        b_ang = B.atan2(cpsi * sd - spsi * cd, cpsi * cd + spsi * sd)
        s_ij = B.const(to_fraction(ctrl.k1)) * (B.const(to_fraction(ctrl.l_d)) - l)
        b_ij = B.const(to_fraction(ctrl.k2)) * b_ang
        v, w = derived_law(sbc_linearization, B)(s_ij=s_ij, b_ij=b_ij, l_ij=l, psi_ij=psi, theta_i=pose_i[2],
                                                 theta_j=pose[2], v_i=vel_i[0], omega_i=vel_i[1], d=d)
        return v, w


@dataclass(frozen=True)
class SBCCertifier(KindCertifier):
    """SBC's certification facet (see :class:`verify.formation.kinds.base.KindCertifier`)."""

    kind: str = "SBC"
    pose_domain: bool = True
    cascade: bool = True
    paper_constant: str | None = "c1"
    theorem_condition: str = "leader in its certified goal (cascade)"
    sampled_loop: bool = True
    switched: LeaderFollowingLaw | None = SBCSwitched()

    def certify(self, ctx: CertifyContext, ctrl: SBC) -> ControllerResult:
        return certify_sbc(ctx.formation, ctrl, ctx.envelopes[ctrl.leader], ctx.options,
                           joint=joint_leader(ctx.formation, ctrl, ctx.results, ctx.envelopes),
                           need_envelope=ctrl.robot in ctx.leaders)

    def describe(self, ctrl: SBC) -> str:
        return (f"SBC  {ctrl.leader}->{ctrl.robot}  l^d={ctrl.l_d:g} psi^d={math.degrees(ctrl.psi_d):g} deg "
                f"k1={ctrl.k1:g} k2={ctrl.k2:g}")

    def set_points(self, ctrl: SBC) -> dict[str, float]:
        return {ctrl.leader: ctrl.l_d}

    def goal_model(self, formation: Formation, ctrl: SBC, env: Envelope, options: DomainOptions):
        box = OutputBox(to_fraction(options.goal_e_l), near(options.goal_e_psi, BAND_DEN, up=True))
        return sbc_internal_model(ctrl, formation.robot(ctrl.robot).d, env, box)

    def pose_box(self, boxes, ctrl: SBC, d: float, goal: GoalSpec) -> PoseBox | None:
        if ctrl.leader not in boxes:
            return None
        return sbc_pose(boxes[ctrl.leader], ctrl, d, goal)

    def symbolic_pose(self, poses, ctrl: SBC, region: Region, robot: str, e) -> tuple:
        lx, ly, _, _, th_l = poses.pose(ctrl.leader)
        l = poses.var(f"l_{ctrl.name}", ctrl.l_d, region.e_l)
        psi = poses.var(f"psi_{ctrl.name}", ctrl.psi_d, region.e_psi)
        poses.known[(ctrl.leader, robot)] = l
        return lx + l * sp.cos(th_l + psi), ly + l * sp.sin(th_l + psi), th_l - e

    def domain_constraints(self, poses, ctrl: SBC, robot: str, region: Region) -> list:
        px, py, th_k = poses.pose(robot)[2], poses.pose(robot)[3], poses.pose(robot)[4]
        rho = region_level(region)
        lx, ly, _, _, th_l = poses.pose(ctrl.leader)
        dist = poses.distance(ctrl.leader, robot)
        out = [("separation", f"|l - l^d| <= {region.e_l:.6g}", dist - to_sympy(ctrl.l_d), -to_sympy(region.e_l),
                to_sympy(region.e_l), False)]
        # |psi - psi^d| <= E_psi (< 90 deg) as tan(E_psi) * along >= |across|: no square root and no division, so
        # interval evaluation stays tight (cos(psi - psi^d) = along / l loses the dependency between the two)
        ux, uy = sp.cos(th_l + to_sympy(ctrl.psi_d)), sp.sin(th_l + to_sympy(ctrl.psi_d))
        along = (px - lx) * ux + (py - ly) * uy
        across = ux * (py - ly) - uy * (px - lx)
        tan_e = to_sympy(grid_rational(math.tan(region.e_psi), up=False))
        out.append(("bearing_ccw", f"psi - psi^d <= {region.e_psi:.6g}", tan_e * along - across, Fraction(0), None,
                    False))
        out.append(("bearing_cw", f"psi - psi^d >= -{region.e_psi:.6g}", tan_e * along + across, Fraction(0), None,
                    False))
        out.append(("orientation", f"1 - cos(e) <= {float(rho):.6g}", 1 - sp.cos(th_l - th_k), None, to_sympy(rho),
                    False))
        return out


CERTIFIER = SBCCertifier()
