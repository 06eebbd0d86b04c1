r"""Extended Kalman filter of a leader's velocities and relative heading, one per follower-leader pair.

The follower ``R_j`` sees its leader ``R_i`` with its omnidirectional camera (range ``rho`` and
bearing ``beta`` of the leader's centre ``C_i`` from ``P_j``, in ``R_j``'s frame) and knows its own
odometry ``u = (v_j, w_j)``. There is no communication; the filter estimates

State (expressed in the follower's body frame)::

    x = [q_x, q_y, e, v_i, w_i]
    q = R(-theta_j) (C_i - P_j)        position of the leader's centre seen from P_j
    e = theta_i - theta_j              relative heading

Continuous process model (exact relative kinematics of two unicycles; the leader's
velocities are random walks)::

    q_x' =  w_j q_y + v_i cos e - v_j
    q_y' = -w_j q_x + v_i sin e - d w_j
    e'   =  w_i - w_j
    v_i' =  n_v,   w_i' = n_w                      (white noise)

Discrete model (Euler over the sample period ``dt``) and its Jacobian::

    x_{k+1} = x_k + dt f(x_k, u_k) + n_k,     n_k ~ N(0, Q),  Q = dt diag(s_q^2, s_q^2, s_e^2, s_v^2, s_w^2)
    F_k = I + dt [[   0, w_j, -v_i sin e, cos e, 0],
                  [-w_j,   0,  v_i cos e, sin e, 0],
                  [   0,   0,          0,     0, 1],
                  [   0,   0,          0,     0, 0],
                  [   0,   0,          0,     0, 0]]

Measurement model::

    z = [rho, beta] = [sqrt(q_x^2 + q_y^2), atan2(q_y, q_x)] + m,   m ~ N(0, R),  R = diag(s_rho^2, s_beta^2)
    H = [[ q_x / rho,    q_y / rho,   0, 0, 0],
         [-q_y / rho^2,  q_x / rho^2, 0, 0, 0]]

The bearing innovation is wrapped to ``(-pi, pi]``. Predict: ``x = x + dt f``, ``P = F P F^T + Q``;
update: ``K = P H^T (H P H^T + R)^{-1}``, ``x = x + K y``, ``P = (I - K H) P (I - K H)^T + K R K^T``
(Joseph form, the same arithmetic as filterpy's ``ExtendedKalmanFilter``).

Everything is vectorised over arbitrary leading axes (copies, pairs); covariances have shape
``(..., 5, 5)``. The quantities the controllers need follow from the estimate:
``l_ij = |q|``, ``gamma_ij = atan2(-q_y, -q_x)``, ``psi_ij = gamma_ij - e``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .controllers import wrap_angle

__all__ = ["EKFOptions", "process_model", "process_jacobian", "measurement_model", "measurement_jacobian",
           "ekf_predict", "ekf_update", "enforce_forward", "initial_state", "outputs_from_state", "STATE_NAMES"]

STATE_NAMES = ("q_x", "q_y", "e_theta", "v_leader", "w_leader")


@dataclass(frozen=True)
class EKFOptions:
    """Noise densities and the prior of the pair filters.

    ``sigma_*`` are process-noise densities (per sqrt(s)); ``prior_*`` the initial standard
    deviations. The leader-velocity prior mean comes from the config's assumptions.
    """

    sigma_position: float = 0.02
    sigma_heading: float = 0.02
    sigma_v: float = 0.1
    sigma_w: float = 0.2
    prior_position: float = 0.05
    prior_heading: float = 1.0
    prior_v: float = 0.3
    prior_w: float = 0.3
    min_range_noise: float = 1e-3  # floors keep S invertible when the config's noise is zero
    min_bearing_noise: float = 1e-3
    forward_leader: bool = True  # resolve the (e, v_i) ~ (e + pi, -v_i) ambiguity by v_i >= 0


def process_model(x, v_j, w_j, d):
    """Continuous relative kinematics ``f(x, u)``; ``x`` has shape (..., 5)."""
    qx, qy, e, vi, wi = (x[..., k] for k in range(5))
    f = np.empty_like(x)
    f[..., 0] = w_j * qy + vi * np.cos(e) - v_j
    f[..., 1] = -w_j * qx + vi * np.sin(e) - d * w_j
    f[..., 2] = wi - w_j
    f[..., 3] = 0.0
    f[..., 4] = 0.0
    return f


def process_jacobian(x, v_j, w_j, dt):
    """``F = I + dt df/dx`` of the Euler-discretised process, shape (..., 5, 5)."""
    e, vi = x[..., 2], x[..., 3]
    F = np.zeros(x.shape + (5,))
    idx = np.arange(5)
    F[..., idx, idx] = 1.0
    ce, se = np.cos(e), np.sin(e)
    F[..., 0, 1] = dt * w_j
    F[..., 0, 2] = -dt * vi * se
    F[..., 0, 3] = dt * ce
    F[..., 1, 0] = -dt * w_j
    F[..., 1, 2] = dt * vi * ce
    F[..., 1, 3] = dt * se
    F[..., 2, 4] = dt
    return F


def measurement_model(x):
    """``h(x) = [range, bearing]``, shape (..., 2)."""
    return np.stack([np.hypot(x[..., 0], x[..., 1]), np.arctan2(x[..., 1], x[..., 0])], axis=-1)


def measurement_jacobian(x):
    """``H = dh/dx``, shape (..., 2, 5)."""
    qx, qy = x[..., 0], x[..., 1]
    r2 = np.maximum(qx * qx + qy * qy, 1e-12)
    r = np.sqrt(r2)
    H = np.zeros(x.shape[:-1] + (2, 5))
    H[..., 0, 0] = qx / r
    H[..., 0, 1] = qy / r
    H[..., 1, 0] = -qy / r2
    H[..., 1, 1] = qx / r2
    return H


def process_noise(options: EKFOptions, dt: float) -> np.ndarray:
    return dt * np.diag([options.sigma_position ** 2, options.sigma_position ** 2, options.sigma_heading ** 2,
                         options.sigma_v ** 2, options.sigma_w ** 2])


def measurement_noise(options: EKFOptions, range_noise: float, bearing_noise: float) -> np.ndarray:
    return np.diag([max(range_noise, options.min_range_noise) ** 2,
                    max(bearing_noise, options.min_bearing_noise) ** 2])


def ekf_predict(x, P, v_j, w_j, d, dt, Q):
    """One prediction: ``x <- x + dt f(x, u)``, ``P <- F P F^T + Q`` (F at the prior ``x``)."""
    F = process_jacobian(x, v_j, w_j, dt)
    x_new = x + dt * process_model(x, v_j, w_j, d)
    P_new = F @ P @ np.swapaxes(F, -1, -2) + Q
    return x_new, P_new


def ekf_update(x, P, z, valid, R):
    """Measurement update where ``valid`` (shape ``x.shape[:-1]``), prior kept elsewhere.

    Returns ``(x, P, innovation)``; the innovation is zero where no measurement arrived.
    """
    H = measurement_jacobian(x)
    Ht = np.swapaxes(H, -1, -2)
    PHt = P @ Ht  # (..., 5, 2)
    S = H @ PHt + R
    det = S[..., 0, 0] * S[..., 1, 1] - S[..., 0, 1] * S[..., 1, 0]
    Si = np.empty_like(S)
    Si[..., 0, 0] = S[..., 1, 1] / det
    Si[..., 1, 1] = S[..., 0, 0] / det
    Si[..., 0, 1] = -S[..., 0, 1] / det
    Si[..., 1, 0] = -S[..., 1, 0] / det
    K = PHt @ Si
    hx = measurement_model(x)
    y = z - hx
    y[..., 1] = wrap_angle(y[..., 1])
    y = np.where(valid[..., None], y, 0.0)
    x_new = x + (K @ y[..., None])[..., 0]
    I_KH = np.eye(5) - K @ H
    P_new = I_KH @ P @ np.swapaxes(I_KH, -1, -2) + K @ R @ np.swapaxes(K, -1, -2)
    P_new = np.where(valid[..., None, None], P_new, P)
    x_new = np.where(valid[..., None], x_new, x)
    return x_new, P_new, y


def enforce_forward(x, P, n_sigma: float = 2.0):
    """Map estimates with ``v_i < -n_sigma * std(v_i)`` to the equivalent ``(e + pi, -v_i)``.

    Range and bearing cannot tell a leader driving forward with heading ``e`` from one reversing
    with heading ``e + pi`` (the process model depends on ``v_i cos e``, ``v_i sin e`` only), yet the
    bearing ``psi = gamma - e`` the controllers use differs by ``pi``. Theorem 2.1 assumes
    ``v_i > V_min > 0``, so the forward branch is the right one. The map is linear
    (``J = diag(1, 1, 1, -1, 1)`` plus a constant), so ``P <- J P J``. Only confidently negative
    speeds are flipped: early on, while ``v_i`` is uncertain, a flip would throw away a correct heading.
    """
    flip = x[..., 3] < -n_sigma * np.sqrt(np.maximum(P[..., 3, 3], 0.0))
    if not flip.any():
        return x, P
    x = x.copy()
    x[..., 3] = np.where(flip, -x[..., 3], x[..., 3])
    x[..., 2] = np.where(flip, wrap_angle(x[..., 2] + np.pi), x[..., 2])
    sign = np.where(flip[..., None], np.array([1.0, 1.0, 1.0, -1.0, 1.0]), 1.0)
    P = P * sign[..., :, None] * sign[..., None, :]
    return x, P


def initial_state(z, valid, v_prior: float, options: EKFOptions):
    """Prior ``(x, P)`` from a first measurement ``z`` (range, bearing); far ahead when not seen."""
    shape = z.shape[:-1]
    rho = np.where(valid, z[..., 0], 3.0)
    beta = np.where(valid, z[..., 1], 0.0)
    x = np.zeros(shape + (5,))
    x[..., 0] = rho * np.cos(beta)
    x[..., 1] = rho * np.sin(beta)
    x[..., 3] = v_prior
    pos = np.where(valid, options.prior_position, 3.0)
    P = np.zeros(shape + (5, 5))
    P[..., 0, 0] = pos ** 2
    P[..., 1, 1] = pos ** 2
    P[..., 2, 2] = options.prior_heading ** 2
    P[..., 3, 3] = options.prior_v ** 2
    P[..., 4, 4] = options.prior_w ** 2
    return x, P


def outputs_from_state(x):
    """``(l, psi, gamma, e, v_i, w_i)`` the controllers need, from estimates of shape (..., 5)."""
    qx, qy, e = x[..., 0], x[..., 1], x[..., 2]
    l = np.hypot(qx, qy)
    gamma = np.arctan2(-qy, -qx)
    e = wrap_angle(e)
    psi = wrap_angle(gamma - e)
    return l, psi, gamma, e, x[..., 3], x[..., 4]


# -- the same filter in component form (the simulator's hot loop) -----------------------------------------
#
# A bank of M filters is held as X (5, M) and the 15 distinct entries of the symmetric P as
# Pc (15, M), every row contiguous. Predict exploits the sparsity of F (7 non-zeros besides the
# identity) and update that of H (columns 0 and 1 only); the covariance update uses
# P - K (P H^T)^T, algebraically equal to the Joseph form above (both give P - K S K^T).

_UPPER = [(a, b) for a in range(5) for b in range(a, 5)]
_SLOT = {}
for _n, (_a, _b) in enumerate(_UPPER):
    _SLOT[(_a, _b)] = _SLOT[(_b, _a)] = _n


def to_components(x, P):
    """``(x (..., 5), P (..., 5, 5))`` -> ``(X (5, M), Pc (15, M))`` with ``M = prod(...)``."""
    X = np.ascontiguousarray(np.moveaxis(x.reshape(-1, 5), -1, 0))
    Pf = P.reshape(-1, 5, 5)
    Pc = np.ascontiguousarray(np.stack([Pf[:, a, b] for a, b in _UPPER]))
    return X, Pc


def from_components(X, Pc, shape):
    """Inverse of :func:`to_components`; ``shape`` is the leading shape ``(...)``."""
    x = np.moveaxis(X, 0, -1).reshape(tuple(shape) + (5,))
    P = np.empty((X.shape[1], 5, 5))
    for a in range(5):
        for b in range(5):
            P[:, a, b] = Pc[_SLOT[(a, b)]]
    return x.copy(), P.reshape(tuple(shape) + (5, 5))


def predict_components(X, Pc, v_j, w_j, d, dt, q_diag):
    """In-place-free prediction of a bank; returns new ``(X, Pc)``. ``q_diag`` are Q's 5 diagonal entries."""
    qx, qy, e, vi, wi = X
    ce, se = np.cos(e), np.sin(e)
    Xn = np.empty_like(X)
    Xn[0] = qx + dt * (w_j * qy + vi * ce - v_j)
    Xn[1] = qy + dt * (-w_j * qx + vi * se - d * w_j)
    Xn[2] = e + dt * (wi - w_j)
    Xn[3] = vi
    Xn[4] = wi
    # non-zeros of F - I = dt A, per row: (column, coefficient), scaled by dt once
    dw, vse, vce = dt * w_j, dt * vi * se, dt * vi * ce
    A = {0: ((1, dw), (2, -vse), (3, dt * ce)), 1: ((0, -dw), (2, vce), (3, dt * se)), 2: ((4, dt),)}

    def P(a, b):
        return Pc[_SLOT[(a, b)]]

    FP = [[None] * 5 for _ in range(5)]  # rows 0-2 of F P; rows 3, 4 are P's
    for r in range(5):
        for c in range(5):
            if r in A:
                acc = P(r, c)
                for k, coef in A[r]:
                    acc = acc + coef * P(k, c)
                FP[r][c] = acc
            else:
                FP[r][c] = P(r, c)
    Pn = np.empty_like(Pc)
    for n, (r, c) in enumerate(_UPPER):
        acc = FP[r][c]
        if c in A:
            for k, coef in A[c]:
                acc = acc + coef * FP[r][k]
        if r == c:
            acc = acc + q_diag[r]
        Pn[n] = acc
    return Xn, Pn


def update_components(X, Pc, z_range, z_bearing, valid, range_var, bearing_var):
    """Measurement update of a bank where ``valid``; returns new ``(X, Pc)``."""
    qx, qy = X[0], X[1]
    r2 = np.maximum(qx * qx + qy * qy, 1e-12)
    inv_r2 = 1.0 / r2
    r = np.sqrt(r2)
    inv_r = r * inv_r2
    H = ((qx * inv_r, qy * inv_r), (-qy * inv_r2, qx * inv_r2))

    def P(a, b):
        return Pc[_SLOT[(a, b)]]

    PHt = [[P(a, 0) * H[m][0] + P(a, 1) * H[m][1] for m in range(2)] for a in range(5)]
    S00 = H[0][0] * PHt[0][0] + H[0][1] * PHt[1][0] + range_var
    S01 = H[0][0] * PHt[0][1] + H[0][1] * PHt[1][1]
    S11 = H[1][0] * PHt[0][1] + H[1][1] * PHt[1][1] + bearing_var
    gate = valid.astype(float) / (S00 * S11 - S01 * S01)  # 0 where no detection: x and P unchanged
    Si00, Si01, Si11 = S11 * gate, -S01 * gate, S00 * gate
    K = [(PHt[a][0] * Si00 + PHt[a][1] * Si01, PHt[a][0] * Si01 + PHt[a][1] * Si11) for a in range(5)]
    y0 = z_range - r
    y1 = z_bearing - np.arctan2(qy, qx)
    y1 = y1 - 2 * np.pi * (y1 > np.pi) + 2 * np.pi * (y1 <= -np.pi)
    Xn = np.empty_like(X)
    for a in range(5):
        Xn[a] = X[a] + K[a][0] * y0 + K[a][1] * y1
    Pn = np.empty_like(Pc)
    for n, (a, b) in enumerate(_UPPER):
        Pn[n] = P(a, b) - (K[a][0] * PHt[b][0] + K[a][1] * PHt[b][1])
    return Xn, Pn


def forward_components(X, Pc, n_sigma: float = 2.0):
    """:func:`enforce_forward` on a bank (returns new arrays only when something flips)."""
    v = X[3]
    flip = (v < 0) & (v * v > n_sigma * n_sigma * Pc[_SLOT[(3, 3)]])
    if not flip.any():
        return X, Pc
    X = X.copy()
    Pc = Pc.copy()
    X[3] = np.where(flip, -v, v)
    X[2] = np.where(flip, X[2] + np.pi, X[2])
    sign = np.where(flip, -1.0, 1.0)
    for a in (0, 1, 2, 4):
        Pc[_SLOT[(a, 3)]] *= sign
    return X, Pc


def outputs_from_components(X):
    """:func:`outputs_from_state` of a bank: six (M,) arrays."""
    qx, qy = X[0], X[1]
    l = np.sqrt(qx * qx + qy * qy)
    gamma = np.arctan2(-qy, -qx)
    e = wrap_angle(X[2])
    return l, wrap_angle(gamma - e), gamma, e, X[3], X[4]
