"""Interval enclosures at points: the rates of (18), the uncontrolled SSC error at an SBC goal, and
each mode's field and Jacobian at the desired point x* (``IV_PREC`` bits, outward rounded)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from fractions import Fraction

from hybrid.formation import Formation, ssc_point

from ..exact import to_fraction
from .backends import Dual, DualIntervalBackend, FloatBackend, IntervalBackend, interval_precision
from .geometry import edge_geometry, equilibrium_poses, follower_quantities, mode_field, unit_vector
from .problem import FollowerProblem, bearing_of, follower_problem
from .results import QUANTITIES, ModeOffset

__all__ = ["evaluate_point", "enclose", "desired_bearing", "ssc_goal_error", "goal_error", "mode_jacobian",
           "interval_jacobian", "mode_offsets"]


def evaluate_point(formation: Formation, mode: str, point: Mapping[str, Fraction], follower: str | None = None,
                   use_eq19: bool = True) -> dict[str, tuple[float, float]]:
    """Interval enclosures (``IV_PREC`` bits) of ``V``, the :data:`QUANTITIES` and the errors at ``point``.

    ``point`` has keys ``l``, ``psi``, ``e_theta``, ``v``, ``w`` (exact rationals, radians).
    """
    prob, _ = follower_problem(formation, follower, use_eq19)
    return enclose(prob, mode, point)


def enclose(prob: FollowerProblem, mode: str, point: Mapping[str, Fraction]) -> dict[str, tuple[float, float]]:
    with interval_precision():
        B = IntervalBackend
        coordinates = (B.const(Fraction(point[k])) for k in ("l", "psi", "e_theta", "v", "w"))
        q = follower_quantities(prob, B, mode, *coordinates)
        out = {k: (float(q[k].a), float(q[k].b)) for k in QUANTITIES + ("V", "e_ik", "e_jk", "e_theta")}
        # the sign decision is taken on the interval ends themselves, not on their float conversion
        for k in QUANTITIES:
            out[f"_proved_{k}"] = (float(q[k].a > 0), 0.0)
        out["_poses"] = q["poses"]  # type: ignore[assignment]
    return out


def desired_bearing(prob: FollowerProblem) -> float:
    """Bearing of the desired SSC point from leader i (reference frame; headings 0)."""
    lp = equilibrium_poses(prob, FloatBackend)
    pt = _ssc_point_float(prob, lp)
    pi = lp[prob.leaders[0]]
    return math.atan2(pt[1] - pi[1], pt[0] - pi[0])


def _ssc_point_float(prob: FollowerProblem, lp):
    i, j = prob.leaders
    p = ssc_point(lp[i][:2], lp[j][:2], prob.ssc.l_d, prob.ssc.side)
    if p is None:
        raise ValueError("the SSC's desired point does not exist (triangle inequality)")
    return p


def ssc_goal_error(formation: Formation, mode: str, follower: str | None = None,
                   use_eq19: bool = True) -> tuple[float, float] | None:
    """Enclosure of the SSC error the follower's SBC in ``mode`` does not control, at that SBC's goal.

    (``e_jk = l_jk^d - l_jk`` for an SBC w.r.t. leader ``i``, ``e_ik`` for one w.r.t. ``j``; w = 0, e_theta = 0.)

    ``None`` when the follower does not run an SBC (a bearing law) in ``mode``. For the 3-robot example with ``d > 0``
    this excludes 0: SB13C's goal is not the SSC's equilibrium.
    """
    prob, _ = follower_problem(formation, follower, use_eq19)
    return goal_error(prob, mode)


def goal_error(prob: FollowerProblem, mode: str) -> tuple[float, float] | None:
    f = prob.formation
    ctrl = f.controller(f.mode(mode).controller_of(prob.follower))
    point = bearing_of(ctrl)
    if point is None:
        return None
    with interval_precision():
        B = IntervalBackend
        lp = equilibrium_poses(prob, B)
        pl = lp[point.leader]
        c, s = unit_vector(B, pl[2] + B.const(prob.psi_d(ctrl)))
        ld = B.const(to_fraction(point.l_d))
        pk = (pl[0] + ld * c, pl[1] + ld * s)
        errs = []
        for leader, ldk in zip(prob.leaders, prob.ssc.l_d, strict=True):
            lk, *_ = edge_geometry(B, lp[leader], pk)
            errs.append(B.const(to_fraction(ldk)) - lk)
        e = errs[1] if point.leader == prob.leaders[0] else errs[0]
        return float(e.a), float(e.b)


def mode_jacobian(formation: Formation, mode: str, v: Fraction, w: Fraction = Fraction(0),
                  follower: str | None = None, use_eq19: bool = True):
    """``(f_q(x*), A_q)``: the mode's field and Jacobian at the desired point in shared errors, as intervals.

    Returns ``(offset, jac)`` with ``offset[i] = (lo, hi)`` and ``jac[i][j] = (lo, hi)`` (floats, outward).
    """
    prob, _ = follower_problem(formation, follower, use_eq19)
    off, jac = interval_jacobian(prob, mode, v, w)
    fl = lambda x: (float(x.a), float(x.b))
    return tuple(fl(o) for o in off), tuple(tuple(fl(a) for a in row) for row in jac)


def interval_jacobian(prob: FollowerProblem, mode: str, v: Fraction, w: Fraction):
    with interval_precision():
        B = DualIntervalBackend
        zero = IntervalBackend.const(Fraction(0))
        x = [Dual(zero, tuple(IntervalBackend.const(Fraction(int(i == k))) for i in range(3))) for k in range(3)]
        out = mode_field(prob, B, mode, x, B.const(v), B.const(w))
        offset = [o.val for o in out]
        jac = [list(o.grad) for o in out]
    return offset, jac


def mode_offsets(prob: FollowerProblem, modes: list[str], v: Fraction) -> list[ModeOffset]:
    out = []
    for m in modes:
        off, _ = interval_jacobian(prob, m, v, Fraction(0))
        enc = tuple((float(o.a), float(o.b)) for o in off)
        moves = any(o.a > 0 or o.b < 0 for o in off)
        out.append(ModeOffset(m, prob.formation.mode(m).controller_of(prob.follower), enc, moves))
    return out
