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


# -- the same arithmetic in place, block by block (the simulator's hot loop) ---------------------------
#
# ``predict_components`` / ``update_components`` / ``forward_components`` allocate ~150 temporaries of
# the bank's length per sample; at 10^4 copies these are larger than the L2 cache and most of the time
# went to allocating and streaming them. :class:`ComponentWork` runs the identical floating-point
# operations, in the same order (so the results are bit-identical), on cache-sized blocks of the bank
# with every temporary preallocated (``out=``), and writes the new state into ``X, Pc`` in place.

_S = _SLOT


class ComponentWork:
    """Preallocated temporaries for :meth:`step` on blocks of at most ``block`` filters."""

    def __init__(self, block: int):
        self.block = int(block)
        self._w = np.empty((48, self.block))
        self._flip = np.empty(self.block, dtype=bool)
        self._flip2 = np.empty(self.block, dtype=bool)

    def step(self, X, Pc, v_j, w_j, d, dt, q_diag, z_range, z_bearing, valid, range_var, bearing_var,
             predict=True, forward=True, n_sigma=2.0, outputs=None, totals=None):
        """Predict (when ``predict``), update and (when ``forward``) :func:`forward_components`, in place.

        Bit-identical to ``predict_components`` then ``update_components`` then ``forward_components``.
        ``d`` may be a scalar or an (M,) array; ``valid`` is boolean (M,). While a block is in cache,
        ``outputs`` (4, M), when given, receives ``l, psi, gamma, e`` of :func:`outputs_from_components`
        (bit-identical) and ``totals`` (M,) the sum of each filter's 20 state and covariance entries
        (finite exactly when all of them are, barring overflow: the simulator's NaN/inf check).
        """
        M = X.shape[1]
        B = self.block
        d_arr = np.ndim(d) > 0
        for b0 in range(0, M, B):
            b1 = min(b0 + B, M)
            s = slice(b0, b1)
            Xs, Ps = X[:, s], Pc[:, s]
            if predict:
                self._predict(Xs, Ps, v_j[s], w_j[s], d[s] if d_arr else d, dt, q_diag, b1 - b0)
            self._update(Xs, Ps, z_range[s], z_bearing[s], valid[s], range_var, bearing_var, b1 - b0)
            if forward:
                self._forward(Xs, Ps, n_sigma, b1 - b0)
            if outputs is not None:
                self._outputs(Xs, outputs[:, s], b1 - b0)
            if totals is not None:
                tot = totals[s]
                np.add(Xs[0], Xs[1], out=tot)
                for row in (*Xs[2:], *Ps):
                    np.add(tot, row, out=tot)

    def _outputs(self, X, out, n):
        """``l, psi, gamma, e`` of :func:`outputs_from_components` into ``out`` (4, n), same arithmetic."""
        l, psi, gamma, e = out
        u = self._w[0, :n]
        np.multiply(X[0], X[0], out=l)
        np.multiply(X[1], X[1], out=u)
        np.add(l, u, out=l)
        np.sqrt(l, out=l)
        np.negative(X[1], out=u)
        np.negative(X[0], out=psi)
        np.arctan2(u, psi, out=gamma)
        self._wrap(X[2], e, n)
        np.subtract(gamma, e, out=u)
        self._wrap(u, psi, n)

    def _wrap(self, a, out, n):
        """:func:`sim.controllers.wrap_angle` of ``a`` into ``out`` (bit-identical)."""
        t = self._w[1, :n]
        mask = self._flip[:n]
        np.multiply(a, 1.0 / (2.0 * np.pi), out=t)
        np.rint(t, out=t)
        np.multiply(t, 2.0 * np.pi, out=t)
        np.subtract(a, t, out=out)
        np.less_equal(out, -np.pi, out=mask)
        np.add(out, 2.0 * np.pi, out=out, where=mask)

    def _predict(self, X, Pc, v_j, w_j, d, dt, q_diag, n):
        mul, add, sub = np.multiply, np.add, np.subtract
        w = self._w[:, :n]
        qx, qy, e, vi, wi = X
        ce, se, t0, t1, u, dw, vse, vce, dce, dse = (w[k] for k in range(10))
        FP = [[w[10 + 5 * r + c] for c in range(5)] for r in range(3)]
        np.cos(e, out=ce)
        np.sin(e, out=se)
        # x: qx + dt (w_j qy + v_i cos e - v_j), qy + dt (-w_j qx + v_i sin e - d w_j), e + dt (w_i - w_j)
        mul(w_j, qy, out=t0)
        mul(vi, ce, out=u)
        add(t0, u, out=t0)
        sub(t0, v_j, out=t0)
        mul(t0, dt, out=t0)
        np.negative(w_j, out=t1)
        mul(t1, qx, out=t1)
        mul(vi, se, out=u)
        add(t1, u, out=t1)
        mul(d, w_j, out=u)
        sub(t1, u, out=t1)
        mul(t1, dt, out=t1)
        sub(wi, w_j, out=u)
        mul(u, dt, out=u)
        # coefficients of F - I (before e moves)
        mul(w_j, dt, out=dw)
        mul(vi, dt, out=vse)  # dt * v_i, then times sin / cos e
        mul(vse, ce, out=vce)
        mul(vse, se, out=vse)
        mul(ce, dt, out=dce)
        mul(se, dt, out=dse)
        add(qx, t0, out=qx)
        add(qy, t1, out=qy)
        add(e, u, out=e)

        def P(a, b):
            return Pc[_S[(a, b)]]

        # rows 0-2 of F P (row 2's columns 0, 1 are never needed)
        for c in range(5):
            acc = FP[0][c]
            mul(dw, P(1, c), out=acc)
            add(P(0, c), acc, out=acc)
            mul(vse, P(2, c), out=u)
            sub(acc, u, out=acc)
            mul(dce, P(3, c), out=u)
            add(acc, u, out=acc)
            acc = FP[1][c]
            mul(dw, P(0, c), out=acc)
            sub(P(1, c), acc, out=acc)
            mul(vce, P(2, c), out=u)
            add(acc, u, out=acc)
            mul(dse, P(3, c), out=u)
            add(acc, u, out=acc)
            if c >= 2:
                acc = FP[2][c]
                mul(P(4, c), dt, out=acc)
                add(P(2, c), acc, out=acc)

        def fp(r, c):
            return FP[r][c] if r < 3 else P(r, c)

        for r, c in _UPPER:
            out = Pc[_S[(r, c)]]
            if r >= 3:  # rows 3, 4 of F P are P's own: only the diagonal changes
                if r == c:
                    add(out, q_diag[r], out=out)
                continue
            acc = FP[r][c]
            if c == 0:
                mul(dw, fp(r, 1), out=u)
                add(acc, u, out=out)
                mul(vse, fp(r, 2), out=u)
                sub(out, u, out=out)
                mul(dce, fp(r, 3), out=u)
                add(out, u, out=out)
            elif c == 1:
                mul(dw, fp(r, 0), out=u)
                sub(acc, u, out=out)
                mul(vce, fp(r, 2), out=u)
                add(out, u, out=out)
                mul(dse, fp(r, 3), out=u)
                add(out, u, out=out)
            elif c == 2:
                mul(fp(r, 4), dt, out=u)
                add(acc, u, out=out)
            else:
                out[...] = acc
            if r == c:
                add(out, q_diag[r], out=out)

    def _update(self, X, Pc, z_range, z_bearing, valid, range_var, bearing_var, n):
        mul, add, sub = np.multiply, np.add, np.subtract
        w = self._w[:, :n]
        qx, qy = X[0], X[1]
        r2, inv_r2, r, inv_r, H00, H01, H10, H11, S00, S01, S11, gate, y0, y1, u = (w[k] for k in range(15))
        PHt = [(w[15 + 2 * a], w[16 + 2 * a]) for a in range(5)]
        K = [(w[25 + 2 * a], w[26 + 2 * a]) for a in range(5)]
        flip, flip2 = self._flip[:n], self._flip2[:n]
        mul(qx, qx, out=r2)
        mul(qy, qy, out=u)
        add(r2, u, out=r2)
        np.maximum(r2, 1e-12, out=r2)
        np.divide(1.0, r2, out=inv_r2)
        np.sqrt(r2, out=r)
        mul(r, inv_r2, out=inv_r)
        mul(qx, inv_r, out=H00)
        mul(qy, inv_r, out=H01)
        np.negative(qy, out=H10)
        mul(H10, inv_r2, out=H10)
        mul(qx, inv_r2, out=H11)

        def P(a, b):
            return Pc[_S[(a, b)]]

        for a in range(5):
            for m, (h0, h1) in enumerate(((H00, H01), (H10, H11))):
                out = PHt[a][m]
                mul(P(a, 0), h0, out=out)
                mul(P(a, 1), h1, out=u)
                add(out, u, out=out)
        mul(H00, PHt[0][0], out=S00)
        mul(H01, PHt[1][0], out=u)
        add(S00, u, out=S00)
        add(S00, range_var, out=S00)
        mul(H00, PHt[0][1], out=S01)
        mul(H01, PHt[1][1], out=u)
        add(S01, u, out=S01)
        mul(H10, PHt[0][1], out=S11)
        mul(H11, PHt[1][1], out=u)
        add(S11, u, out=S11)
        add(S11, bearing_var, out=S11)
        mul(S00, S11, out=gate)
        mul(S01, S01, out=u)
        sub(gate, u, out=gate)
        np.divide(valid, gate, out=gate)  # valid.astype(float) / det
        Si00, Si01, Si11 = S11, S01, S00  # in place: S is not needed any more
        mul(S11, gate, out=Si00)
        np.negative(S01, out=Si01)
        mul(Si01, gate, out=Si01)
        mul(S00, gate, out=Si11)
        for a in range(5):
            k0, k1 = K[a]
            p0, p1 = PHt[a]
            mul(p0, Si00, out=k0)
            mul(p1, Si01, out=u)
            add(k0, u, out=k0)
            mul(p0, Si01, out=k1)
            mul(p1, Si11, out=u)
            add(k1, u, out=k1)
        sub(z_range, r, out=y0)
        np.arctan2(qy, qx, out=y1)
        sub(z_bearing, y1, out=y1)
        np.greater(y1, np.pi, out=flip)
        np.less_equal(y1, -np.pi, out=flip2)
        mul(flip, 2 * np.pi, out=u)
        sub(y1, u, out=y1)
        mul(flip2, 2 * np.pi, out=u)
        add(y1, u, out=y1)
        for a in range(5):
            xa = X[a]
            mul(K[a][0], y0, out=u)
            add(xa, u, out=xa)
            mul(K[a][1], y1, out=u)
            add(xa, u, out=xa)
        g = r2  # free again
        for a, b in _UPPER:
            out = P(a, b)
            mul(K[a][0], PHt[b][0], out=g)
            mul(K[a][1], PHt[b][1], out=u)
            add(g, u, out=g)
            sub(out, g, out=out)

    def _forward(self, X, Pc, n_sigma, n):
        v = X[3]
        flip, tmp = self._flip[:n], self._flip2[:n]
        u = self._w[0, :n]
        np.less(v, 0, out=flip)
        np.multiply(v, v, out=u)
        p33 = self._w[1, :n]
        np.multiply(Pc[_S[(3, 3)]], n_sigma * n_sigma, out=p33)
        np.greater(u, p33, out=tmp)
        np.logical_and(flip, tmp, out=flip)
        if not flip.any():
            return
        np.negative(v, out=v, where=flip)
        np.add(X[2], np.pi, out=X[2], where=flip)
        for a in (0, 1, 2, 4):
            row = Pc[_S[(a, 3)]]
            np.negative(row, out=row, where=flip)
