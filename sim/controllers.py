"""The paper's continuous control laws, vectorised over any leading array shape.

Conventions are those of :mod:`hybrid.formation`: ``P_j = C_j + d (cos th_j, sin th_j)``,
``l_ij = |P_j - C_i|``, ``psi_ij`` the angle of ``P_j - C_i`` from the leader heading ``th_i``,
``gamma_ij = th_i + psi_ij - th_j`` and ``e_ij = th_i - th_j``. Under them the laws below make the
outputs obey the linear dynamics (5), (8) and (12) exactly (as long as nothing saturates).

Every law returns ``(v, w, det)`` where ``det`` is the quantity whose vanishing makes the law
singular (``sin(gamma_jk - gamma_ik)`` for SSC, ``cos(gamma_0j - gamma_ij)`` for SDoC, ``l`` for SBC
whose bearing is undefined at ``l = 0``). Near a singularity (``|det| < damp_below``) the 2x2 solve is
damped (least squares) so that the inputs stay bounded and continuous; the supervisor reports
the event. With ``damp_below = 0`` the laws are exactly the printed ones.
"""

from __future__ import annotations

import numpy as np

__all__ = ["wrap_angle", "relative_geometry", "separation_state", "sbc_law", "ssc_law", "sdoc_law", "auton_navig_law"]


_TWO_PI = 2.0 * np.pi
_INV_TWO_PI = 1.0 / _TWO_PI


def wrap_angle(a):
    """Wrap angles to ``(-pi, pi]``.

    Written with ``rint`` and multiplications: ``np.mod`` (like division and the transcendental
    functions) costs ~50x a multiplication per element on the target machine.
    """
    r = a - _TWO_PI * np.rint(a * _INV_TWO_PI)
    return np.where(r <= -np.pi, r + _TWO_PI, r)


def relative_geometry(pose_i: np.ndarray, pose_j: np.ndarray, d_j):
    """``(l_ij, psi_ij, gamma_ij, e_ij)`` of follower pose ``pose_j`` relative to leader ``pose_i``.

    Parameters
    ----------
    pose_i, pose_j : ndarray, shape (..., 3)
        ``(x, y, theta)`` of the leader and the follower.
    d_j : float or ndarray
        The follower's controlled-point offset.
    """
    th_i, th_j = pose_i[..., 2], pose_j[..., 2]
    px = pose_j[..., 0] + d_j * np.cos(th_j) - pose_i[..., 0]
    py = pose_j[..., 1] + d_j * np.sin(th_j) - pose_i[..., 1]
    l = np.sqrt(px * px + py * py)
    psi = wrap_angle(np.arctan2(py, px) - th_i)
    e = wrap_angle(th_i - th_j)
    gamma = wrap_angle(e + psi)
    return l, psi, gamma, e


def separation_state(pose_i: np.ndarray, pose_j: np.ndarray, d_j, bearing: bool = True):
    """``(l_ij, psi_ij, e_ij)`` of :func:`relative_geometry` (the same arithmetic) without ``gamma_ij``;
    ``psi_ij`` is None unless ``bearing`` (it costs an ``arctan2`` per element: a Monte Carlo scores every
    sample of every run with these)."""
    th_i, th_j = pose_i[..., 2], pose_j[..., 2]
    px = pose_j[..., 0] + d_j * np.cos(th_j) - pose_i[..., 0]
    py = pose_j[..., 1] + d_j * np.sin(th_j) - pose_i[..., 1]
    l = np.sqrt(px * px + py * py)
    psi = wrap_angle(np.arctan2(py, px) - th_i) if bearing else None
    return l, psi, wrap_angle(th_i - th_j)


def sbc_law(l, psi, e, v_i, w_i, l_d, psi_d, k1, k2, d):
    """Separation-bearing control, eqs. (2)-(4).

    ``v_j = s cos g - l sin g (b + w_i) + v_i cos e``,
    ``w_j = (s sin g + l cos g (b + w_i) + v_i sin e) / d``, ``s = k1 (l^d - l)``,
    ``b = k2 wrap(psi^d - psi)``, ``g = e + psi``.
    """
    gamma = e + psi
    s = k1 * (l_d - l)
    b = k2 * wrap_angle(psi_d - psi)
    cg, sg = np.cos(gamma), np.sin(gamma)
    v = s * cg - l * sg * (b + w_i) + v_i * np.cos(e)
    w = (s * sg + l * cg * (b + w_i) + v_i * np.sin(e)) / d
    return v, w, l


def _damped_solve(r1x, r1y, r2x, r2y, b1, b2, det, damp_below, damping):
    """Solve ``[r1; r2] u = b`` for ``u = (v, d w)`` with rows of unit length.

    ``u = A^T (A A^T + mu I)^{-1} b`` equals ``A^{-1} b`` (the printed law) when ``mu = 0``;
    ``mu = damping * (1 - |det| / damp_below)^2`` grows smoothly only when ``|det| < damp_below``,
    which keeps the inputs bounded and continuous through the singularity (damped least squares)
    instead of flipping sign with ``det``.
    """
    mu = damping * np.clip(1.0 - np.abs(det) / damp_below, 0.0, None) ** 2 if damp_below > 0 else 0.0
    c = r1x * r2x + r1y * r2y
    g = (1.0 + mu) ** 2 - c * c
    g = np.where(g > 1e-300, g, 1e-300)  # only reached with mu = 0 and det = 0 exactly
    y1 = ((1.0 + mu) * b1 - c * b2) / g
    y2 = (-c * b1 + (1.0 + mu) * b2) / g
    return r1x * y1 + r2x * y2, r1y * y1 + r2y * y2


def ssc_law(l_ik, psi_ik, gamma_ik, v_i, l_jk, psi_jk, gamma_jk, v_j, l_d_ik, l_d_jk, k1, d,
            damp_below=0.0, damping=0.0):
    """Separation-separation control, eqs. (6)-(7); ``det = sin(gamma_jk - gamma_ik)``.

    ``v_k = (a sin g_jk - b sin g_ik) / det``, ``w_k = (-a cos g_jk + b cos g_ik) / (d det)`` with
    ``a = s_ik + v_i cos psi_ik``, ``b = s_jk + v_j cos psi_jk``: the solution of
    ``l_ik' = s_ik``, ``l_jk' = s_jk`` (see :func:`_damped_solve` for the singular region).
    """
    s_ik = k1 * (l_d_ik - l_ik)
    s_jk = k1 * (l_d_jk - l_jk)
    det = np.sin(gamma_jk - gamma_ik)
    a = s_ik + v_i * np.cos(psi_ik)
    b = s_jk + v_j * np.cos(psi_jk)
    v, dw = _damped_solve(np.cos(gamma_ik), np.sin(gamma_ik), np.cos(gamma_jk), np.sin(gamma_jk), a, b, det,
                          damp_below, damping)
    return v, dw / d, det


def sdoc_law(l, psi, gamma, v_i, delta, gamma0, l_d, delta0, k0, k1, d, damp_below=0.0, damping=0.0):
    """Separation and distance-to-obstacle control, eqs. (10)-(11); ``det = cos(gamma_0j - gamma_ij)``.

    ``v_j = (a cos g0 + s0 sin g) / det``, ``w_j = (a sin g0 - s0 cos g) / (d det)`` with
    ``a = s_ij + v_i cos psi_ij``; ``gamma0 = theta_0 - theta_j`` is the boundary tangent direction in
    the follower's frame. It solves ``l' = s_ij``, ``delta' = s_0j`` of (9).
    """
    s = k1 * (l_d - l)
    s0 = k0 * (delta0 - delta)
    det = np.cos(gamma0 - gamma)
    a = s + v_i * np.cos(psi)
    v, dw = _damped_solve(np.cos(gamma), np.sin(gamma), np.sin(gamma0), -np.cos(gamma0), a, s0, det,
                          damp_below, damping)
    return v, dw / d, det


def auton_navig_law(bearing_to_target, speed, k):
    """Autonomous navigation: ``v = speed``, ``w = k * bearing`` (bearing in the robot's frame)."""
    bearing = wrap_angle(bearing_to_target)
    v = np.full(np.shape(bearing), float(speed))
    return v, k * bearing, np.ones(np.shape(bearing))
