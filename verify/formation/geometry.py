"""Interval enclosures of robot poses when leaders sit in their certified goal sets.

Poses are expressed in the reference robot's frame (its centre at the origin, its heading 0). Every
quantity is an :mod:`mpmath` interval (outward rounding), so an enclosure contains every pose the
goal sets allow: used to bound the bearings an SSC sees and to decide "goal(A) inside domain(B)".
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import mpmath

from hybrid.formation import Formation

__all__ = ["PoseBox", "GoalSpec", "iv_point", "unit", "pose_boxes", "direction_arc"]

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


def unit(angle):
    """``(cos, sin)`` of an interval angle."""
    return iv.cos(angle), iv.sin(angle)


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


def pose_boxes(formation: Formation, mode: str, goals: dict[str, GoalSpec], certifiers: Mapping) -> dict[str, PoseBox]:
    """Pose enclosures of every robot of ``mode`` whose controllers' goals are known.

    Parameters
    ----------
    formation : Formation
        The config.
    mode : str
        The mode whose controllers place the robots.
    goals : dict
        Controller name -> its certified goal (:func:`verify.formation.kit.leader_goals`).
    certifiers : Mapping
        Kind name -> an object with ``pose_box(boxes, ctrl, d, goal)`` (the registry
        :data:`verify.formation.kinds.CERTIFIERS`; passed in, so that the kinds may use this module).

    Returns
    -------
    dict
        Robot -> :class:`PoseBox`, in the reference robot's frame.
    """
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
        box = certifiers[ctrl.kind].pose_box(out, ctrl, d, goal)
        if box is not None:
            out[robot] = box
    return out
