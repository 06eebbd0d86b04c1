"""Compiled (numba) kernels of the batch simulator's sample loop: camera, EKF bank, controls, RK4.

:func:`sim.batch.simulate` runs its per-sample bookkeeping (supervisor, events, records) in Python and
hands the work over copies to these kernels, one call per phase and sample, each a plain loop over
copies (and filters) with scalar arithmetic: no temporaries, no per-call dispatch per robot. The numpy
code of :mod:`sim.batch`, :mod:`sim.ekf`, :mod:`sim.sensors` and :mod:`sim.controllers` is the
reference (``SimulationOptions.kernel="numpy"``); the kernels compute the same quantities (the tests
hold them to 1e-9 of it) with three rewrites that avoid transcendental calls:

* trigonometric functions of relative angles come from direction cosines (``cos gamma = (p . u_j) / l``
  with ``p = P_j - C_i`` and ``u_j`` the follower's heading vector), so a controller needs at most one
  ``atan2`` (SBC's bearing error) per stage;
* the cosine and sine of every RK4 stage heading are those of the step's start rotated by the small
  heading change (the Taylor series of :func:`sim.batch._rotate`, exact to 1e-13 below 0.5 rad);
* every copy is independent of the others (no batch-wide decisions), so a copy's trajectory is the same
  whatever batch or chunk it runs in: results are identical across executors and block sizes.

Per-copy options that the numpy path does not have: ``use_est[n]`` (the copy runs the EKF loop with
held controls, else the true-state continuous loop) and ``profile[n]`` (the copy's row of a table of
reference inputs): a Monte Carlo chunk runs every input profile and both loops in one simulation.

Compiled once per machine (``cache=True``: the first import after an install compiles for ~20 s and
stores the machine code beside the module in ``__pycache__``).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["camera", "clearance", "ekf_step", "sample_step", "KIND_SBC", "KIND_SSC", "KIND_SDOC", "KIND_NAV"]

KIND_SBC, KIND_SSC, KIND_SDOC, KIND_NAV = 0, 1, 2, 3

_jit = nb.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
# helpers with array arguments, called per copy and stage, are inlined into the loops: a call decrements the
# reference count of every array argument on return (an atomic operation each), which cost more than the
# helper's arithmetic (numba's inliner takes at most ~30 arguments, hence the packed tables)
_inline = nb.njit(cache=True, nogil=True, fastmath=False, error_model="numpy", inline="always")

_TWO_PI = 2.0 * math.pi
_INV_TWO_PI = 1.0 / _TWO_PI


@_jit
def _wrap(a):
    """:func:`sim.controllers.wrap_angle` of a scalar."""
    r = a - _TWO_PI * np.rint(a * _INV_TWO_PI)
    if r <= -math.pi:
        r += _TWO_PI
    return r


@_jit
def _turn(delta):
    """``(cos, sin)(delta)`` for ``|delta| < 0.5``: the Taylor series to ``delta^10`` (exact to 1e-13)."""
    d2 = delta * delta
    sin_d = delta * (1.0 - d2 * (1 / 6 - d2 * (1 / 120 - d2 * (1 / 5040 - d2 / 362880))))
    cos_d = 1.0 - d2 * (0.5 - d2 * (1 / 24 - d2 * (1 / 720 - d2 * (1 / 40320 - d2 / 3628800))))
    return cos_d, sin_d


@_jit
def _rotate(c0, s0, delta):
    """``(cos, sin)(theta0 + delta)`` from ``cos/sin(theta0)`` (:func:`sim.batch._rotate`)."""
    if not abs(delta) < 0.5:  # also NaN
        th = math.atan2(s0, c0) + delta
        return math.cos(th), math.sin(th)
    cos_d, sin_d = _turn(delta)
    return c0 * cos_d - s0 * sin_d, s0 * cos_d + c0 * sin_d


# -- camera ---------------------------------------------------------------------------------------------


@_jit
def camera(X, C, S, d, observers, targets, noise_r, noise_b, keep, r2, range_noise, bearing_noise,
           out_r, out_b, out_det, copy_on):
    """:func:`sim.sensors.observe_pairs` with the caller's draws; poses ``X`` are (R, 3, N), ``C, S`` (R, N).

    ``noise_r, noise_b`` (N, K) standard normal, ``keep`` (N, K) bool; outputs (N, K), computed for the
    copies with ``copy_on[n]`` (the others' readings, which nothing reads, are "not detected" at range 0).
    """
    N = X.shape[2]
    K = observers.shape[0]
    for n in range(N):
        if not copy_on[n]:
            for k in range(K):
                out_det[n, k] = False
                out_r[n, k] = 0.0
                out_b[n, k] = 0.0
            continue
        for k in range(K):
            o = observers[k]
            t = targets[k]
            co = C[o, n]
            so = S[o, n]
            dx = X[t, 0, n] - (d[o] * co + X[o, 0, n])
            dy = X[t, 1, n] - (d[o] * so + X[o, 1, n])
            r = math.sqrt(dx * dx + dy * dy)
            b = math.atan2(-so * dx + co * dy, co * dx + so * dy)
            out_det[n, k] = (r < r2) and keep[n, k]
            m = r + range_noise * noise_r[n, k]
            out_r[n, k] = m if m > 0.0 else 0.0
            out_b[n, k] = _wrap(b + bearing_noise * noise_b[n, k])


# -- EKF bank -------------------------------------------------------------------------------------------


@_jit
def ekf_step(X, Pc, v, w, pair_follower, N, d_pair, dt, q_diag, z_r, z_b, z_ok, range_var, bearing_var,
             forward, n_sigma, outputs, totals, copy_on):
    """Predict, update and (``forward``) :func:`sim.ekf.forward_components` of a pair-major bank, in place.

    ``X`` (5, M), ``Pc`` (15, M) with ``M = P N`` (filter ``p N + n``); the follower's odometry is
    ``v, w`` (N, R) of the previous sample; ``z_*`` are (N, K) camera arrays whose first P columns are the
    filters' pairs. ``outputs`` (4, M) receives ``l, psi, gamma, e``; ``totals`` (M,) the sum of the
    filter's 20 numbers (non-finite exactly when one of them is). Only the filters of copies with
    ``copy_on[n]`` run (the others' controls never read them: a true-state copy of a mixed batch); the
    others keep their state and outputs, with ``totals`` 0.
    """
    M = X.shape[1]
    for m in range(M):
        p = m // N
        n = m - p * N
        if not copy_on[n]:
            totals[m] = 0.0
            continue
        jf = pair_follower[p]
        v_j = v[n, jf]
        w_j = w[n, jf]
        d = d_pair[p]
        qx = X[0, m]
        qy = X[1, m]
        e = X[2, m]
        vi = X[3, m]
        wi = X[4, m]
        p00 = Pc[0, m]
        p01 = Pc[1, m]
        p02 = Pc[2, m]
        p03 = Pc[3, m]
        p04 = Pc[4, m]
        p11 = Pc[5, m]
        p12 = Pc[6, m]
        p13 = Pc[7, m]
        p14 = Pc[8, m]
        p22 = Pc[9, m]
        p23 = Pc[10, m]
        p24 = Pc[11, m]
        p33 = Pc[12, m]
        p34 = Pc[13, m]
        p44 = Pc[14, m]
        # predict (sim.ekf.predict_components)
        ce = math.cos(e)
        se = math.sin(e)
        nqx = qx + dt * (w_j * qy + vi * ce - v_j)
        nqy = qy + dt * (-w_j * qx + vi * se - d * w_j)
        ne = e + dt * (wi - w_j)
        dw = dt * w_j
        mdw = -dw
        mvse = -(dt * vi * se)
        vce = dt * vi * ce
        dtce = dt * ce
        dtse = dt * se
        f00 = p00 + dw * p01 + mvse * p02 + dtce * p03
        f01 = p01 + dw * p11 + mvse * p12 + dtce * p13
        f02 = p02 + dw * p12 + mvse * p22 + dtce * p23
        f03 = p03 + dw * p13 + mvse * p23 + dtce * p33
        f04 = p04 + dw * p14 + mvse * p24 + dtce * p34
        f10 = p01 + mdw * p00 + vce * p02 + dtse * p03
        f11 = p11 + mdw * p01 + vce * p12 + dtse * p13
        f12 = p12 + mdw * p02 + vce * p22 + dtse * p23
        f13 = p13 + mdw * p03 + vce * p23 + dtse * p33
        f14 = p14 + mdw * p04 + vce * p24 + dtse * p34
        f22 = p22 + dt * p24
        f23 = p23 + dt * p34
        f24 = p24 + dt * p44
        p00 = f00 + dw * f01 + mvse * f02 + dtce * f03 + q_diag[0]
        p01 = f01 + mdw * f00 + vce * f02 + dtse * f03
        p02 = f02 + dt * f04
        p03 = f03
        p04 = f04
        p11 = f11 + mdw * f10 + vce * f12 + dtse * f13 + q_diag[1]
        p12 = f12 + dt * f14
        p13 = f13
        p14 = f14
        p22 = f22 + dt * f24 + q_diag[2]
        p23 = f23
        p24 = f24
        p33 = p33 + q_diag[3]
        p44 = p44 + q_diag[4]
        qx = nqx
        qy = nqy
        e = ne
        # update (sim.ekf.update_components), only where detected
        if z_ok[n, p]:
            r2 = qx * qx + qy * qy
            if r2 < 1e-12:
                r2 = 1e-12
            inv_r2 = 1.0 / r2
            r = math.sqrt(r2)
            inv_r = r * inv_r2
            H00 = qx * inv_r
            H01 = qy * inv_r
            H10 = -qy * inv_r2
            H11 = qx * inv_r2
            h00 = p00 * H00 + p01 * H01
            h01 = p00 * H10 + p01 * H11
            h10 = p01 * H00 + p11 * H01
            h11 = p01 * H10 + p11 * H11
            h20 = p02 * H00 + p12 * H01
            h21 = p02 * H10 + p12 * H11
            h30 = p03 * H00 + p13 * H01
            h31 = p03 * H10 + p13 * H11
            h40 = p04 * H00 + p14 * H01
            h41 = p04 * H10 + p14 * H11
            S00 = H00 * h00 + H01 * h10 + range_var
            S01 = H00 * h01 + H01 * h11
            S11 = H10 * h01 + H11 * h11 + bearing_var
            gate = 1.0 / (S00 * S11 - S01 * S01)
            Si00 = S11 * gate
            Si01 = -S01 * gate
            Si11 = S00 * gate
            K00 = h00 * Si00 + h01 * Si01
            K01 = h00 * Si01 + h01 * Si11
            K10 = h10 * Si00 + h11 * Si01
            K11 = h10 * Si01 + h11 * Si11
            K20 = h20 * Si00 + h21 * Si01
            K21 = h20 * Si01 + h21 * Si11
            K30 = h30 * Si00 + h31 * Si01
            K31 = h30 * Si01 + h31 * Si11
            K40 = h40 * Si00 + h41 * Si01
            K41 = h40 * Si01 + h41 * Si11
            y0 = z_r[n, p] - r
            y1 = z_b[n, p] - math.atan2(qy, qx)
            if y1 > math.pi:
                y1 -= _TWO_PI
            if y1 <= -math.pi:
                y1 += _TWO_PI
            qx = qx + K00 * y0 + K01 * y1
            qy = qy + K10 * y0 + K11 * y1
            e = e + K20 * y0 + K21 * y1
            vi = vi + K30 * y0 + K31 * y1
            wi = wi + K40 * y0 + K41 * y1
            p00 = p00 - (K00 * h00 + K01 * h01)
            p01 = p01 - (K00 * h10 + K01 * h11)
            p02 = p02 - (K00 * h20 + K01 * h21)
            p03 = p03 - (K00 * h30 + K01 * h31)
            p04 = p04 - (K00 * h40 + K01 * h41)
            p11 = p11 - (K10 * h10 + K11 * h11)
            p12 = p12 - (K10 * h20 + K11 * h21)
            p13 = p13 - (K10 * h30 + K11 * h31)
            p14 = p14 - (K10 * h40 + K11 * h41)
            p22 = p22 - (K20 * h20 + K21 * h21)
            p23 = p23 - (K20 * h30 + K21 * h31)
            p24 = p24 - (K20 * h40 + K21 * h41)
            p33 = p33 - (K30 * h30 + K31 * h31)
            p34 = p34 - (K30 * h40 + K31 * h41)
            p44 = p44 - (K40 * h40 + K41 * h41)
        if forward and vi < 0 and vi * vi > p33 * (n_sigma * n_sigma):
            vi = -vi
            e = e + math.pi
            p03 = -p03
            p13 = -p13
            p23 = -p23
            p34 = -p34
        X[0, m] = qx
        X[1, m] = qy
        X[2, m] = e
        X[3, m] = vi
        X[4, m] = wi
        Pc[0, m] = p00
        Pc[1, m] = p01
        Pc[2, m] = p02
        Pc[3, m] = p03
        Pc[4, m] = p04
        Pc[5, m] = p11
        Pc[6, m] = p12
        Pc[7, m] = p13
        Pc[8, m] = p14
        Pc[9, m] = p22
        Pc[10, m] = p23
        Pc[11, m] = p24
        Pc[12, m] = p33
        Pc[13, m] = p34
        Pc[14, m] = p44
        l = math.sqrt(qx * qx + qy * qy)
        gamma = math.atan2(-qy, -qx)
        ew = _wrap(e)
        outputs[0, m] = l
        outputs[1, m] = _wrap(gamma - ew)
        outputs[2, m] = gamma
        outputs[3, m] = ew
        totals[m] = (qx + qy + e + vi + wi + p00 + p01 + p02 + p03 + p04 + p11 + p12 + p13 + p14 + p22 + p23 + p24
                     + p33 + p34 + p44)


# -- controls and integration ---------------------------------------------------------------------------


@_inline
def _obstacle(ob_i, circle, verts, o, px, py):
    """Signed distance and outward normal ``(delta, nx, ny)`` of point ``(px, py)`` to obstacle ``o``."""
    if ob_i[o, 0] == 0:
        rx = px - circle[o, 0]
        ry = py - circle[o, 1]
        dist = math.hypot(rx, ry)
        if dist > 0:
            return dist - circle[o, 2], rx / dist, ry / dist
        return dist - circle[o, 2], 1.0, 0.0
    # polygon (sim.obstacles._polygon): nearest edge point, even-odd crossing test for inside
    best = np.inf
    bdx = 0.0
    bdy = 0.0
    inside = False
    E = ob_i[o, 2]
    off = ob_i[o, 1]
    for k in range(E):
        ax = verts[off + k, 0]
        ay = verts[off + k, 1]
        bx = verts[off + (k + 1) % E, 0]
        by = verts[off + (k + 1) % E, 1]
        ex = bx - ax
        ey = by - ay
        t = ((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey)
        t = min(max(t, 0.0), 1.0)
        dx = px - (ax + t * ex)
        dy = py - (ay + t * ey)
        dist = math.hypot(dx, dy)
        if dist < best:
            best = dist
            bdx = dx
            bdy = dy
        if (ay > py) != (by > py):
            if px < ax + (py - ay) * (bx - ax) / (by - ay):
                inside = not inside
    sign = -1.0 if inside else 1.0
    if best > 0:
        return sign * best, sign * bdx / best, sign * bdy / best
    return sign * best, 1.0, 0.0


@_jit
def clearance(X, C, S, d, ob_i, ob_f, ob_verts, out):
    """Signed distance (N, R) of every robot's controlled point to the nearest obstacle
    (``sim.batch._obstacle_clearance``)."""
    R = X.shape[0]
    N = X.shape[2]
    for n in range(N):
        for r in range(R):
            px = X[r, 0, n] + d[r] * C[r, n]
            py = X[r, 1, n] + d[r] * S[r, n]
            best = np.inf
            for o in range(ob_i.shape[0]):
                delta, _nx, _ny = _obstacle(ob_i, ob_f, ob_verts, o, px, py)
                if delta < best:
                    best = delta
            out[n, r] = best


@_inline
def _damped(r1x, r1y, r2x, r2y, b1, b2, det, damp_below, damping):
    """:func:`sim.controllers._damped_solve` of scalars."""
    mu = 0.0
    if damp_below > 0:
        q = 1.0 - abs(det) / damp_below
        if q < 0.0:
            q = 0.0
        mu = damping * q ** 2
    c = r1x * r2x + r1y * r2y
    g = (1.0 + mu) ** 2 - c * c
    if not g > 1e-300:
        g = 1e-300
    y1 = ((1.0 + mu) * b1 - c * b2) / g
    y2 = (-c * b1 + (1.0 + mu) * b2) / g
    return r1x * y1 + r2x * y2, r1y * y1 + r2y * y2


@_inline
def _pair_true(st, i, j, dj):
    """True ``(l, px, py, cos gamma, sin gamma, cos e, sin e)`` of follower j behind leader i.

    ``st`` (5, R) holds the copy's ``x, y, theta, cos theta, sin theta``.
    """
    cj = st[3, j]
    sj = st[4, j]
    px = st[0, j] + dj * cj - st[0, i]
    py = st[1, j] + dj * sj - st[1, i]
    l = math.sqrt(px * px + py * py)
    if l > 0:
        inv = 1.0 / l
        cg = (px * cj + py * sj) * inv
        sg = (py * cj - px * sj) * inv
    else:  # atan2(0, 0) = 0: gamma = -theta_j
        cg = cj
        sg = -sj
    ce = st[3, i] * cj + st[4, i] * sj
    se = st[4, i] * cj - st[3, i] * sj
    return l, px, py, cg, sg, ce, se


@_inline
def _pair_est(est, X_est, p, n):
    """Estimated ``(l, cos gamma, sin gamma)`` of pair ``p`` for copy ``n``: the direction cosines of
    ``P_j - C_i = -X_est[:2]`` when ``l > 0``, else those of the estimated ``gamma``."""
    l = est[0, p, n]
    if l > 0:
        cg = -X_est[0, p, n] / l
        sg = -X_est[1, p, n] / l
    else:
        cg = math.cos(est[2, p, n])
        sg = math.sin(est[2, p, n])
    return l, cg, sg


@_inline
def _controls(n, st, vref, wref, held, active, use_est, est, X_est, out, dets, order, itab, par, nav, ob_i,
              ob_f, ob_verts, rob, ref, damp):
    """Controls of every robot of copy ``n`` into ``out`` (2, R) = (v, w); ``dets`` (slots,) when not None.

    ``use_est``: the pair quantities come from the EKF outputs ``est`` (4, P, N) and states
    ``X_est`` (5, P, N), else from the true state ``st`` (5, R) = ``x, y, theta, cos theta, sin theta``.
    Tables: ``order`` (2, F) robot and follower index in computing order; ``itab`` (F, C, 8) kind,
    leader 1, leader 2, pair 1, pair 2, obstacle, report slots; ``par`` (F, C, 7) gains and set points
    (SBC: ``cos, sin psi^d`` in 5, 6); ``nav`` (F, C, L, 2) AutonNavig leaders and pairs; ``rob`` (4, R) d,
    v_max, w_max, 1 / d.
    """
    if held[ref]:
        out[0, ref] = 0.0
        out[1, ref] = 0.0
    else:
        out[0, ref] = min(max(vref, -rob[1, ref]), rob[1, ref])
        out[1, ref] = min(max(wref, -rob[2, ref]), rob[2, ref])
    for q in range(order.shape[1]):
        j = order[0, q]
        f = order[1, q]
        c = active[n, f]
        k = itab[f, c, 0]
        dj = rob[0, j]
        vc = 0.0
        wc = 0.0
        if k == KIND_SBC or k == KIND_SDOC:
            i = itab[f, c, 1]
            dpsi = 0.0  # SBC's bearing error psi^d - psi, wrapped to (-pi, pi]
            if use_est:
                p = itab[f, c, 3]
                l, cg, sg = _pair_est(est, X_est, p, n)
                ce = math.cos(est[3, p, n])
                se = math.sin(est[3, p, n])
                vi = X_est[3, p, n]
                wi = X_est[4, p, n]
                if k == KIND_SBC:
                    dpsi = _wrap(par[f, c, 1] - est[1, p, n])
            else:
                l, px, py, cg, sg, ce, se = _pair_true(st, i, j, dj)
                vi = out[0, i]
                wi = out[1, i]
                if k == KIND_SBC:  # (px, py) in the frame turned by psi^d + theta_i: one atan2, no wraps
                    ca = par[f, c, 5] * st[3, i] - par[f, c, 6] * st[4, i]
                    sa = par[f, c, 6] * st[3, i] + par[f, c, 5] * st[4, i]
                    dpsi = math.atan2(sa * px - ca * py, ca * px + sa * py)
                    if dpsi <= -math.pi:
                        dpsi += _TWO_PI
            if k == KIND_SBC:
                s = par[f, c, 2] * (par[f, c, 0] - l)
                b = par[f, c, 3] * dpsi
                vc = s * cg - l * sg * (b + wi) + vi * ce
                wc = (s * sg + l * cg * (b + wi) + vi * se) * rob[3, j]
                if dets is not None:
                    dets[itab[f, c, 6]] = l
            else:  # SDoC: the obstacle seen from the true controlled point
                delta, nx, ny = _obstacle(ob_i, ob_f, ob_verts, itab[f, c, 5], st[0, j] + dj * st[3, j],
                                          st[1, j] + dj * st[4, j])
                # theta_0 = atan2(nx, -ny): cos = -ny, sin = nx; gamma0 = theta_0 - theta_j
                cg0 = -ny * st[3, j] + nx * st[4, j]
                sg0 = nx * st[3, j] + ny * st[4, j]
                s = par[f, c, 2] * (par[f, c, 0] - l)
                s0 = par[f, c, 3] * (par[f, c, 4] - delta)
                det = cg0 * cg + sg0 * sg
                a = s + vi * (cg * ce + sg * se)
                vc, dw = _damped(cg, sg, sg0, -cg0, a, s0, det, damp[0], damp[1])
                wc = dw * rob[3, j]
                if dets is not None:
                    dets[itab[f, c, 6]] = l
                    dets[itab[f, c, 7]] = det
        elif k == KIND_SSC:
            i1 = itab[f, c, 1]
            i2 = itab[f, c, 2]
            if use_est:
                p1 = itab[f, c, 3]
                p2 = itab[f, c, 4]
                l1, cg1, sg1 = _pair_est(est, X_est, p1, n)
                l2, cg2, sg2 = _pair_est(est, X_est, p2, n)
                cpsi1 = math.cos(est[1, p1, n])
                cpsi2 = math.cos(est[1, p2, n])
                v1 = X_est[3, p1, n]
                v2 = X_est[3, p2, n]
            else:
                l1, _px1, _py1, cg1, sg1, ce1, se1 = _pair_true(st, i1, j, dj)
                l2, _px2, _py2, cg2, sg2, ce2, se2 = _pair_true(st, i2, j, dj)
                cpsi1 = cg1 * ce1 + sg1 * se1
                cpsi2 = cg2 * ce2 + sg2 * se2
                v1 = out[0, i1]
                v2 = out[0, i2]
            s1 = par[f, c, 2] * (par[f, c, 0] - l1)
            s2 = par[f, c, 2] * (par[f, c, 1] - l2)
            det = sg2 * cg1 - cg2 * sg1
            vc, dw = _damped(cg1, sg1, cg2, sg2, s1 + v1 * cpsi1, s2 + v2 * cpsi2, det, damp[0], damp[1])
            wc = dw * rob[3, j]
            if dets is not None:
                dets[itab[f, c, 6]] = min(l1, l2)
                dets[itab[f, c, 7]] = det
        else:  # AutonNavig towards the nearest palette leader
            best_r = np.inf
            best_b = 0.0
            for m in range(nav.shape[2]):
                i = nav[f, c, m, 0]
                if i < 0:
                    break
                if use_est:
                    p = nav[f, c, m, 1]
                    rng = est[0, p, n]
                    bear = est[2, p, n] + math.pi
                else:
                    dx = st[0, i] - st[0, j] - dj * st[3, j]
                    dy = st[1, i] - st[1, j] - dj * st[4, j]
                    rng = math.hypot(dx, dy)
                    bear = math.atan2(dy, dx) - st[2, j]
                if rng < best_r:
                    best_r = rng
                    best_b = bear
            vc = par[f, c, 0]
            wc = par[f, c, 1] * _wrap(best_b)
        if held[j]:
            vc = 0.0
            wc = 0.0
        out[0, j] = min(max(vc, -rob[1, j]), rob[1, j])
        out[1, j] = min(max(wc, -rob[2, j]), rob[2, j])


@_jit
def sample_step(X, C, S, Xn, Cn, Sn, active, use_est, est, X_est, ref_tab, profile, held_tab, h, v, w, dets,
                totals, order, itab, par, nav, ob_i, ob_f, ob_verts, rob, ref, damp):
    """One sample of every copy: controls from the sample's state, then ``substeps`` RK4 steps of length h.

    ``X`` (R, 3, N) poses and ``C, S`` (R, N) heading cosines at the sample; the new ones go to
    ``Xn, Cn, Sn``. ``ref_tab`` (G, substeps, 3, 2) holds the reference robot's inputs (unclipped) at the
    stage times ``t0, t0 + h/2, t0 + h`` of every substep for each input profile, ``held_tab``
    (substeps, 3, R) which robots are held then (stage 0 of substep 0 is the sample time). A copy with
    ``use_est`` holds its controls over the sample (the EKF loop, :class:`sim.batch._HeldRK4`), the
    others re-evaluate the true-state controls at every stage (:func:`sim.batch._integrate`; at the first
    stage, the sample's own state and time, they are the sample's controls). A held robot turns by the same
    ``h/2 w`` and ``h w`` at the stages of every substep: the cosines and sines of those turns are taken once
    per sample (the stage headings are the same sums as the numpy path's; their cosines differ by rounding,
    ~1e-16 per step). ``v, w`` (N, R) receive the sample's controls, ``dets`` (N, max(slots, 1)) the
    singularity measures, ``totals`` (N,) the sum of new poses and controls (the NaN check). Tables:
    :meth:`sim.kernel_loop.Program.args`.
    """
    R = X.shape[0]
    N = X.shape[2]
    substeps = ref_tab.shape[1]
    st = np.empty((5, R))  # x, y, theta, cos theta, sin theta of the current stage
    st0 = np.empty((5, R))  # the same at the start of the substep
    kx = np.empty((4, R))
    ky = np.empty((4, R))
    kt = np.empty((4, R))
    uv = np.empty((2, R))  # the stage's inputs
    us = np.empty((2, R))  # the sample's controls
    fixed = np.zeros(R, dtype=np.bool_)  # the robot's turn rate is held over the sample (EKF loop, not the reference)
    turns = np.empty((4, R))  # then cos, sin of its turn over h/2 and over h
    for n in range(N):
        g = profile[n]
        for r in range(R):
            st[0, r] = X[r, 0, n]
            st[1, r] = X[r, 1, n]
            st[2, r] = X[r, 2, n]
            st[3, r] = C[r, n]
            st[4, r] = S[r, n]
        held0 = held_tab[0, 0]
        _controls(n, st, ref_tab[g, 0, 0, 0], ref_tab[g, 0, 0, 1], held0, active, use_est[n], est, X_est, us,
                  dets[n], order, itab, par, nav, ob_i, ob_f, ob_verts, rob, ref, damp)
        tot = 0.0
        for r in range(R):
            v[n, r] = us[0, r]
            w[n, r] = us[1, r]
            tot += us[0, r] + us[1, r]
        held_ref = held0[ref]
        hold = use_est[n]
        for r in range(R):  # a held turn rate w turns the robot by h/2 w and h w at every substep: turned once
            wr = us[1, r]
            fixed[r] = hold and r != ref and abs(h * wr) < 0.5
            if fixed[r]:
                turns[0, r], turns[1, r] = _turn(h / 2 * wr)
                turns[2, r], turns[3, r] = _turn(h * wr)
        for sub in range(substeps):
            for r in range(R):
                for m in range(5):
                    st0[m, r] = st[m, r]
            for stage in range(4):
                tix = 0 if stage == 0 else (1 if stage < 3 else 2)
                if stage > 0:  # the stage state: start + (h/2, h/2, h) x previous stage's rates
                    a = h / 2 if stage < 3 else h
                    o = 0 if stage < 3 else 2
                    for r in range(R):
                        st[0, r] = st0[0, r] + a * kx[stage - 1, r]
                        st[1, r] = st0[1, r] + a * ky[stage - 1, r]
                        st[2, r] = st0[2, r] + a * kt[stage - 1, r]
                        if fixed[r]:
                            st[3, r] = st0[3, r] * turns[o, r] - st0[4, r] * turns[o + 1, r]
                            st[4, r] = st0[4, r] * turns[o, r] + st0[3, r] * turns[o + 1, r]
                        else:
                            st[3, r], st[4, r] = _rotate(st0[3, r], st0[4, r], st[2, r] - st0[2, r])
                if use_est[n]:
                    for r in range(R):
                        uv[0, r] = us[0, r]
                        uv[1, r] = us[1, r]
                    if held_ref:
                        uv[0, ref] = 0.0
                        uv[1, ref] = 0.0
                    else:
                        uv[0, ref] = min(max(ref_tab[g, sub, tix, 0], -rob[1, ref]), rob[1, ref])
                        uv[1, ref] = min(max(ref_tab[g, sub, tix, 1], -rob[2, ref]), rob[2, ref])
                elif sub == 0 and stage == 0:  # the sample's own state and time: the controls just computed
                    for r in range(R):
                        uv[0, r] = us[0, r]
                        uv[1, r] = us[1, r]
                else:
                    _controls(n, st, ref_tab[g, sub, tix, 0], ref_tab[g, sub, tix, 1], held_tab[sub, tix], active,
                              False, est, X_est, uv, None, order, itab, par, nav, ob_i, ob_f, ob_verts, rob, ref,
                              damp)
                for r in range(R):
                    kx[stage, r] = uv[0, r] * st[3, r]
                    ky[stage, r] = uv[0, r] * st[4, r]
                    kt[stage, r] = uv[1, r]
            for r in range(R):
                st[0, r] = st0[0, r] + h / 6 * (kx[0, r] + 2 * kx[1, r] + 2 * kx[2, r] + kx[3, r])
                st[1, r] = st0[1, r] + h / 6 * (ky[0, r] + 2 * ky[1, r] + 2 * ky[2, r] + ky[3, r])
                st[2, r] = st0[2, r] + h / 6 * (kt[0, r] + 2 * kt[1, r] + 2 * kt[2, r] + kt[3, r])
                if fixed[r]:
                    st[3, r] = st0[3, r] * turns[2, r] - st0[4, r] * turns[3, r]
                    st[4, r] = st0[4, r] * turns[2, r] + st0[3, r] * turns[3, r]
                else:
                    st[3, r], st[4, r] = _rotate(st0[3, r], st0[4, r], st[2, r] - st0[2, r])
        for r in range(R):
            Xn[r, 0, n] = st[0, r]
            Xn[r, 1, n] = st[1, r]
            Xn[r, 2, n] = st[2, r]
            Cn[r, n] = st[3, r]
            Sn[r, n] = st[4, r]
            tot += st[0, r] + st[1, r] + st[2, r]
        totals[n] = tot
