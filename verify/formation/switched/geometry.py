"""Follower geometry: poses, separations, bearings and their rates, for any arithmetic backend.

Everything is evaluated in the reference robot's frame (reference robot at the origin with heading 0), the
leaders at their equilibrium (headings 0). Rates come from the unicycle model (1) and the control laws
*derived* in :mod:`hybrid.kinematics`, each robot's evaluated by its kind's switched facet
(:meth:`verify.formation.kinds.LeaderFollowingLaw.velocity`); ``l' = (P_k - C_i).(P_k' - C_i')/l`` is plain
geometry, so the claimed linear closed-loop dynamics (5), (8) are not assumed anywhere.
"""

from __future__ import annotations

from fractions import Fraction

from ..exact import to_fraction
from ..leader_following import controlled_point, edge_geometry, unit_vector
from .problem import FollowerProblem, law_of, leader_set_point

__all__ = ["unit_vector", "equilibrium_poses", "edge_geometry", "follower_quantities", "mode_field"]


def equilibrium_poses(prob: FollowerProblem, B) -> dict[str, tuple]:
    """Centres and headings of the leaders at equilibrium (V_12 = 0): headings all 0."""
    f = prob.formation
    ref = f.reference.robot
    zero = B.const(Fraction(0))
    poses = {ref: (zero, zero, zero)}

    def place(robot: str):
        if robot in poses:
            return poses[robot]
        point = leader_set_point(f, robot)
        cx, cy, _ = place(point.leader)
        ld, psi = B.const(to_fraction(point.l_d)), B.const(to_fraction(point.psi_d))
        c, s = unit_vector(B, psi)
        poses[robot] = (cx + ld * c - B.const(prob.d(robot)), cy + ld * s, zero)
        return poses[robot]

    for leader in prob.leaders:
        place(leader)
    return poses


def _point_rate(B, pose, vel, d):
    c, s = unit_vector(B, pose[2])
    v, w = vel
    return v * c - d * w * s, v * s + d * w * c


def _velocities(prob: FollowerProblem, B, mode: str, poses: dict, v, w) -> dict[str, tuple]:
    """Inputs of every robot in ``mode`` (reference first, then leaders, then the follower)."""
    f = prob.formation
    m = f.mode(mode)
    vel = {f.reference.robot: (v, w)}

    def of(robot):
        if robot in vel:
            return vel[robot]
        ctrl = f.controller(m.controller_of(robot))
        d = B.const(prob.d(robot))
        law = law_of(ctrl)
        if law is None:
            raise NotImplementedError(f"{robot} runs {ctrl.kind} in {mode}: not a leader-following law")
        leaders = tuple((poses[r], of(r)) for r in ctrl.leaders)
        psi_d = prob.psi_d(ctrl) if law.bearing(ctrl) is not None else None
        vel[robot] = law.velocity(B, ctrl, leaders, poses[robot], d, psi_d)
        return vel[robot]

    for r in (*prob.leaders, prob.follower):
        of(r)
    return vel


def _rates(prob: FollowerProblem, B, mode: str, pose_k, v, w, leader_poses=None):
    """``(l_ik, l_jk, e_theta)`` and their time derivatives at the follower pose ``pose_k``."""
    poses = dict(leader_poses or equilibrium_poses(prob, B))
    poses[prob.follower] = pose_k
    vel = _velocities(prob, B, mode, poses, v, w)
    i, j = prob.leaders
    d_k = B.const(prob.d(prob.follower))
    pk = controlled_point(B, pose_k, d_k)
    pk_dot = _point_rate(B, pose_k, vel[prob.follower], d_k)
    out = []
    for leader in (i, j):
        pi = poses[leader]
        l, rx, ry, _, _ = edge_geometry(B, pi, pk)
        ci = unit_vector(B, pi[2])
        ci_dot = (vel[leader][0] * ci[0], vel[leader][0] * ci[1])
        out.append((l, (rx * (pk_dot[0] - ci_dot[0]) + ry * (pk_dot[1] - ci_dot[1])) / l))
    e_th = poses[i][2] - pose_k[2]
    e_dot = vel[i][1] - vel[prob.follower][1]
    return out[0], out[1], (e_th, e_dot), poses, vel


def _pose_from_polar(prob: FollowerProblem, B, l, psi, e_th, leader_poses):
    """Follower centre pose from ``(l_ik, psi_ik, e_theta)`` relative to leader ``i``."""
    pi = leader_poses[prob.leaders[0]]
    th_k = pi[2] - e_th
    c, s = unit_vector(B, pi[2] + psi)
    px, py = pi[0] + l * c, pi[1] + l * s
    d = B.const(prob.d(prob.follower))
    ck, sk = unit_vector(B, th_k)
    return px - d * ck, py - d * sk, th_k


def follower_quantities(prob: FollowerProblem, B, mode: str, l, psi, e_th, v, w):
    lp = equilibrium_poses(prob, B)
    pose = _pose_from_polar(prob, B, l, psi, e_th, lp)
    (li, li_dot), (lj, lj_dot), (et, et_dot), poses, vel = _rates(prob, B, mode, pose, v, w, lp)
    ldi, ldj = B.const(to_fraction(prob.ssc.l_d[0])), B.const(to_fraction(prob.ssc.l_d[1]))
    ei, ej = ldi - li, ldj - lj
    V = (ei * ei + ej * ej + et * et) / 2
    vdot = -ei * li_dot - ej * lj_dot + et * et_dot
    # e * de/dt of the separation the SBC does not control (e4 = e_jk in q1, e1 = e_ik in q2); e' = -l'
    return {"V": V, "dV/dt": vdot, "e_ik*de_ik/dt": -ei * li_dot, "e_jk*de_jk/dt": -ej * lj_dot, "e_ik": ei,
            "e_jk": ej, "e_theta": et, "poses": poses}


# ================================================================================================ linearisations
def _shared_pose(prob: FollowerProblem, B, x, leader_poses):
    """Follower pose from shared errors ``x = (e_ik, e_jk, e_theta)`` (the SSC point on its side)."""
    i, j = prob.leaders
    ci, cj = leader_poses[i], leader_poses[j]
    a = B.const(to_fraction(prob.ssc.l_d[0])) - x[0]
    b = B.const(to_fraction(prob.ssc.l_d[1])) - x[1]
    dx, dy = cj[0] - ci[0], cj[1] - ci[1]
    base2 = dx * dx + dy * dy
    base = B.sqrt(base2)
    along = (a * a - b * b + base2) / (2 * base)
    h = B.sqrt(a * a - along * along)
    ux, uy = dx / base, dy / base
    sign = 1 if prob.ssc.side == "left" else -1
    px, py = ci[0] + along * ux - sign * h * uy, ci[1] + along * uy + sign * h * ux
    th = ci[2] - x[2]
    d = B.const(prob.d(prob.follower))
    c, s = unit_vector(B, th)
    return px - d * c, py - d * s, th


def mode_field(prob: FollowerProblem, B, mode: str, x, v, w):
    lp = equilibrium_poses(prob, B)
    pose = _shared_pose(prob, B, x, lp)
    (_, li_dot), (_, lj_dot), (_, et_dot), _, _ = _rates(prob, B, mode, pose, v, w, lp)
    return -li_dot, -lj_dot, et_dot
