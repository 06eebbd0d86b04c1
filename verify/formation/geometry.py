"""Interval enclosures of robot poses when leaders sit in their certified goal sets.

Poses are expressed in the reference robot's frame (its centre at the origin, its heading 0). Every
quantity is an :mod:`mpmath` interval (outward rounding), so an enclosure contains every pose the
goal sets allow: used to bound the bearings an SSC sees and to decide "goal(A) inside domain(B)".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mpmath

from hybrid.formation import SBC, SSC, Formation

__all__ = ["PoseBox", "GoalSpec", "iv_point", "sbc_pose", "ssc_point", "pose_boxes", "direction_arc"]

iv = mpmath.iv
mpmath.iv.prec = 80


def iv_point(x: float, half: float = 0.0):
    return iv.mpf([x - half, x + half])


@dataclass(frozen=True)
class PoseBox:
    """Interval enclosure of a robot's centre ``(x, y)``, controlled point ``(px, py)`` and heading."""

    x: object
    y: object
    theta: object
    px: object
    py: object


@dataclass(frozen=True)
class GoalSpec:
    """A controller's goal as half-widths: output errors and the orientation error bound [rad]."""

    e_l: float
    e_psi: float
    e_theta: float


def _u(angle):
    return iv.cos(angle), iv.sin(angle)


def sbc_pose(leader: PoseBox, ctrl: SBC, d: float, goal: GoalSpec) -> PoseBox:
    th = leader.theta - iv_point(0.0, goal.e_theta)
    l = iv_point(ctrl.l_d, goal.e_l)
    ang = leader.theta + iv_point(ctrl.psi_d, goal.e_psi)
    cx, cy = _u(ang)
    px, py = leader.x + l * cx, leader.y + l * cy
    hx, hy = _u(th)
    return PoseBox(px - d * hx, py - d * hy, th, px, py)


def ssc_point(ci: PoseBox, cj: PoseBox, l_i, l_j, side: str):
    """Enclosure of the point at distances ``l_i``, ``l_j`` from the two centres on ``side``, or None."""
    dx, dy = cj.x - ci.x, cj.y - ci.y
    b2 = dx * dx + dy * dy
    if b2.a <= 0:
        return None
    b = iv.sqrt(b2)
    along = (l_i * l_i - l_j * l_j + b2) / (2 * b)
    h2 = l_i * l_i - along * along
    if h2.a <= 0:
        return None
    h = iv.sqrt(h2)
    ux, uy = dx / b, dy / b
    sign = 1 if side == "left" else -1
    return ci.x + along * ux - sign * h * uy, ci.y + along * uy + sign * h * ux


def ssc_pose(ci: PoseBox, cj: PoseBox, ctrl: SSC, d: float, goal: GoalSpec) -> PoseBox | None:
    p = ssc_point(ci, cj, iv_point(ctrl.l_d[0], goal.e_l), iv_point(ctrl.l_d[1], goal.e_l), ctrl.side)
    if p is None:
        return None
    th = ci.theta - iv_point(0.0, goal.e_theta)
    hx, hy = _u(th)
    return PoseBox(p[0] - d * hx, p[1] - d * hy, th, p[0], p[1])


def direction_arc(dx, dy, pad: float = 1e-9) -> tuple[float, float] | None:
    """``(centre, half-width)`` of the angles of every vector in the interval box ``dx x dy``.

    None when the box may contain the origin. The extreme angles of a box seen from outside are at
    its corners; computing them after rotating by the centre direction keeps them off the branch cut.
    """
    if dx.a <= 0 <= dx.b and dy.a <= 0 <= dy.b:
        return None
    mx, my = float(dx.mid), float(dy.mid)
    centre = math.atan2(my, mx)
    c, s = math.cos(centre), math.sin(centre)
    half = 0.0
    for x in (float(dx.a), float(dx.b)):
        for y in (float(dy.a), float(dy.b)):
            rx, ry = c * x + s * y, -s * x + c * y
            if rx <= 0:
                return None
            half = max(half, abs(math.atan2(ry, rx)))
    return centre, half + pad


def pose_boxes(formation: Formation, mode: str, goals: dict[str, GoalSpec]) -> dict[str, PoseBox]:
    """Pose enclosures of every robot of ``mode`` whose controllers' goals are known."""
    out = {formation.reference.robot: PoseBox(iv_point(0.0), iv_point(0.0), iv_point(0.0), None, None)}
    ref = formation.robot(formation.reference.robot)
    out[ref.name] = PoseBox(iv_point(0.0), iv_point(0.0), iv_point(0.0), iv_point(ref.d), iv_point(0.0))
    for robot in formation.topological_order(mode):
        if robot in out:
            continue
        ctrl = formation.controller(formation.mode(mode).controller_of(robot))
        goal = goals.get(ctrl.name)
        d = formation.robot(robot).d
        if goal is None:
            continue
        if isinstance(ctrl, SBC) and ctrl.leader in out:
            out[robot] = sbc_pose(out[ctrl.leader], ctrl, d, goal)
        elif isinstance(ctrl, SSC) and all(ld in out for ld in ctrl.leaders):
            box = ssc_pose(out[ctrl.leaders[0]], out[ctrl.leaders[1]], ctrl, d, goal)
            if box is not None:
                out[robot] = box
    return out
