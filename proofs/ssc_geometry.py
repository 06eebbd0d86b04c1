"""The SSC arcs re-derived from the leaders' goals: bearings and relative heading, rigorous interval arithmetic.

An SSC claim (:class:`proofs.controllers.SscSpec`) declares arcs for the bearings :math:`\\psi_{ik}`,
:math:`\\psi_{jk}` of the follower's point seen from its leaders and for the leaders' relative heading
:math:`\\delta_\\theta = \\theta_i - \\theta_j`. When one leader follows the other by an SBC whose goal is a step of
the composition, those arcs follow from that goal and the follower's separations, and the glue proves that the
declared arcs contain them. In the leading leader's frame (centre at the origin, heading 0), the other's goal
gives :math:`l \\in l^d \\pm E_l`, :math:`\\psi \\in \\psi^d \\pm E_\\psi`, :math:`|e| \\le \\arccos(1 - \\rho_G)`:
its point :math:`P = l(\\cos\\psi, \\sin\\psi)`, heading :math:`-e`, centre :math:`P - d(\\cos e, -\\sin e)`; the
follower's point is the intersection, on the spec's side, of the circles of radii :math:`l_{ik}`,
:math:`l_{jk} \\in l^d \\pm E_l` (the SSC claim's output box) around the leaders' centres. Every quantity is an
``mpmath.iv`` interval (100 bits, outward rounding); an angle is compared with its declared arc after rotating
by the arc's centre (so that no branch cut is crossed: the rotated vector must point to :math:`x > 0`), by the
signs of its cross products with the arc's ends. The box
``(l, psi, e, l_ik, l_jk)`` is bisected (widest side first) until every piece's enclosure lies inside the
declared arcs, or :data:`MAX_PIECES` pieces were tried.
"""

from __future__ import annotations

import itertools
from fractions import Fraction

import mpmath

__all__ = ["MAX_PIECES", "ssc_arc_failures"]

#: the bisection's budget of pieces (each a handful of interval operations)
MAX_PIECES = 4096
_BITS = 100
_ARC_NAMES = ("psi_ik", "psi_jk", "dtheta")
_VARIABLES = ("l", "psi", "e", "l_ik", "l_jk")


def _q(x: Fraction):
    return mpmath.iv.mpf(x.numerator) / x.denominator


def _angle_inside(vx, vy, theta, centre: Fraction, half: Fraction) -> bool:
    """``atan2(vy, vx) - theta`` within ``centre +- half`` for every point of the interval box (rigorous)."""
    iv = mpmath.iv
    a = _q(centre) + theta
    c, s = iv.cos(a), iv.sin(a)
    rx, ry = c * vx + s * vy, c * vy - s * vx
    if not rx.a > 0:
        return False
    h = _q(half)
    if h.a >= iv.pi.b / 2:  # rx > 0: the angle is inside (-pi/2, pi/2)
        return True
    ch, sh = iv.cos(h), iv.sin(h)  # angle <= h and angle >= -h, as cross products with (cos h, +-sin h)
    return bool((ch * ry - sh * rx).b <= 0 and (ch * ry + sh * rx).a >= 0)


def _outside(box, frame: dict, arcs) -> str | None:
    """The first declared arc that does not contain the box's geometry ("" when all do; None: it may be singular)."""
    iv = mpmath.iv
    l, psi, e, l_i, l_j = box
    px, py = l * iv.cos(psi), l * iv.sin(psi)
    fx, fy, f_th = px - frame["d"] * iv.cos(e), py + frame["d"] * iv.sin(e), -e  # the following leader's centre
    zero = iv.mpf(0)
    (cix, ciy, th_i), (cjx, cjy, th_j) = ((zero, zero, zero), (fx, fy, f_th)) if frame["i_leads"] else \
        ((fx, fy, f_th), (zero, zero, zero))
    dx, dy = cjx - cix, cjy - ciy
    b2 = dx * dx + dy * dy
    if not b2.a > 0:
        return None
    b = iv.sqrt(b2)
    along = (l_i * l_i - l_j * l_j + b2) / (2 * b)
    h2 = l_i * l_i - along * along
    if not h2.a > 0:
        return None
    h = iv.sqrt(h2)
    ux, uy = dx / b, dy / b
    sign = frame["sign"]
    kx, ky = cix + along * ux - sign * h * uy, ciy + along * uy + sign * h * ux
    (c1, h1), (c2, h2_), (c3, h3) = arcs
    if not _angle_inside(kx - cix, ky - ciy, th_i, c1, h1):
        return _ARC_NAMES[0]
    if not _angle_inside(kx - cjx, ky - cjy, th_j, c2, h2_):
        return _ARC_NAMES[1]
    dt = th_i - th_j
    return "" if dt.a >= (_q(c3) - _q(h3)).b and dt.b <= (_q(c3) + _q(h3)).a else _ARC_NAMES[2]


def _angle_bound(level: Fraction):
    """An ``E`` with ``|e| <= E`` wherever ``1 - cos e <= level``: ``cos E <= 1 - level`` proved, ``E <= pi``."""
    if level >= 2:
        return mpmath.iv.pi.b
    guess = mpmath.acos(mpmath.mpf(1 - level.numerator / mpmath.mpf(level.denominator))) * (1 + mpmath.mpf(2) ** -60)
    bound = mpmath.iv.mpf(min(guess, mpmath.iv.pi.a))
    if not mpmath.iv.cos(bound).b <= _q(1 - level).a:
        return mpmath.iv.pi.b
    return bound.b


def _split(box):
    k = max(range(len(box)), key=lambda i: box[i].delta)
    lo, hi = box[k].a, box[k].b
    mid = box[k].mid
    one, two = list(box), list(box)
    one[k] = mpmath.iv.mpf([lo, mid])
    two[k] = mpmath.iv.mpf([mid, hi])
    return tuple(one), tuple(two)


def ssc_arc_failures(ssc, leader_goal, goal_level: Fraction) -> list[str]:
    """Why the SSC spec's declared arcs do not contain what ``leader_goal`` (an SBC of one leader following the
    other, in its goal ``1 - cos e <= goal_level``) and the SSC's ``l_d +- E_l`` imply (empty: they do)."""
    iv = mpmath.iv
    with mpmath.workprec(_BITS):
        old = iv.prec
        iv.prec = _BITS
        try:
            around = lambda c, h: iv.mpf([(_q(c) - _q(h)).a, (_q(c) + _q(h)).b])
            e_max = _angle_bound(goal_level)
            box = (around(leader_goal.l_d, leader_goal.e_l), around(leader_goal.psi_d, leader_goal.e_psi),
                   iv.mpf([-e_max, e_max]), around(ssc.l_d[0], ssc.e_l), around(ssc.l_d[1], ssc.e_l))
            frame = {"d": _q(leader_goal.d), "i_leads": leader_goal.leader == ssc.leaders[0],
                     "sign": 1 if ssc.side == "left" else -1}
            corners = [tuple(iv.mpf(end) for end in c) for c in itertools.product(*[(x.a, x.b) for x in box])]
            todo, tried = [box, *corners], 0  # the corners first: where a too narrow arc usually shows
            while todo:
                piece = todo.pop()
                tried += 1
                if tried > MAX_PIECES:
                    return [f"controller {ssc.name}: the declared arcs ({', '.join(_ARC_NAMES)}) are not proved to "
                            f"contain what goal({leader_goal.name}) and l_d +- E_l imply ({MAX_PIECES} pieces)"]
                bad = _outside(piece, frame, ssc.arcs)
                if bad == "":
                    continue
                point = tuple(iv.mpf(x.mid) for x in piece)
                at_point = _outside(point, frame, ssc.arcs)
                if at_point:  # a geometry the goals allow (up to 100-bit rounding) outside a declared arc
                    where = ", ".join(f"{n}={float(x.a):.9g}" for n, x in zip(_VARIABLES, point, strict=True))
                    return [f"controller {ssc.name}: the declared arc {at_point} does not contain the geometry "
                            f"goal({leader_goal.name}) and l_d +- E_l allow at ({where}): the arcs are narrower than "
                            "the leaders' goals imply"]
                if at_point is None:
                    return [f"controller {ssc.name}: goal({leader_goal.name}) and l_d +- E_l reach a singular "
                            "geometry (the leaders' centres coincide or the separations' circles do not meet)"]
                todo.extend(_split(piece))
            return []
        finally:
            iv.prec = old
