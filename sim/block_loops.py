"""The batch simulator's in-place block loops of the EKF sample loop (:func:`sim.batch.simulate`, numpy path).

Both run over ``block`` copies at a time with preallocated temporaries (cache sized), optionally on
``threads`` threads of a pool, and perform the same floating-point operations in the same order as the
plain array code, so results are bit-identical for every block size and thread count.
"""

from __future__ import annotations

import numpy as np

from . import ekf as ekf_mod

__all__ = ["HeldRK4", "ThreadedBank"]


class HeldRK4:
    """:func:`sim.batch._integrate` with ``held_controls`` (the EKF loop), block by block, in place, same
    arithmetic.

    The state is held as ``(robot, component, copy)`` rows so that every operation runs over a long
    contiguous copy axis, all robots at once, with preallocated temporaries of ``block`` copies (cache
    sized). With held follower inputs, stages 2 and 3 of a follower have the same heading, so only the
    reference robot's row of stage 3 is computed. Results are those of :func:`sim.batch._integrate`.
    """

    _NAMES = ("th0", "vv", "ww", "kt1", "kt2", "kt4", "k1x", "k1y", "k2x", "k2y", "k3x", "k3y", "k4x", "k4y",
              "c", "s", "d", "d2", "ts", "tc", "tmp", "th")

    def __init__(self, R: int, block: int, pool=None, threads: int = 1):
        self.R, self.block = R, int(block)
        self.pool, self.threads = pool, max(int(threads), 1)
        self._ws = [np.empty((len(self._NAMES), R, self.block)) for _ in range(self.threads)]

    def __call__(self, plan, t, poses, h, substeps, v, w, trig):
        """Advance ``poses`` (N, R, 3) by ``substeps`` RK4 steps of ``h`` under held ``v, w`` (N, R) from
        ``t``; ``trig`` are the headings' cosines and sines. Returns the poses and their ``(cos, sin)``."""
        N = poses.shape[0]
        ref = plan.ref
        held_ref = plan.held(t)[ref]
        X = poses.transpose(1, 2, 0).copy()  # (R, 3, N), a plain copy when poses are stored that way
        c = trig[0].T.copy()  # (R, N); never the caller's arrays: those are updated in place
        s = trig[1].T.copy()
        vT = np.ascontiguousarray(v.T)
        wT = np.ascontiguousarray(w.T)
        ref_in = []
        for sub in range(substeps):
            t0 = t + sub * h
            inputs = []
            for tt in (t0, t0 + h / 2, t0 + h):
                vr, wr = (0.0, 0.0) if held_ref else (float(plan.v_ref(tt)), float(plan.w_ref(tt)))
                inputs.append((float(np.clip(vr, -plan.v_max[ref], plan.v_max[ref])),
                               float(np.clip(wr, -plan.w_max[ref], plan.w_max[ref]))))
            ref_in.append(inputs)
        B = self.block

        def part(k):
            lo, hi = k * N // self.threads, (k + 1) * N // self.threads
            for b0 in range(lo, hi, B):
                b1 = min(b0 + B, hi)
                sl = slice(b0, b1)
                self._block(X[:, :, sl], c[:, sl], s[:, sl], vT[:, sl], wT[:, sl], ref, ref_in, h, b1 - b0,
                            self._ws[k])

        if self.pool is None or self.threads == 1:
            part(0)
        else:
            list(self.pool.map(part, range(self.threads)))
        return X.transpose(2, 0, 1), (c.T, s.T)

    def _block(self, X, c, s, v, w, ref, ref_in, h, n, work):
        mul, add = np.multiply, np.add
        W = dict(zip(self._NAMES, work[:, :, :n], strict=True))
        th0, vv, ww, kt1, kt2, kt4 = (W[k] for k in ("th0", "vv", "ww", "kt1", "kt2", "kt4"))
        k1x, k1y, k2x, k2y, k3x, k3y, k4x, k4y = (W[k] for k in ("k1x", "k1y", "k2x", "k2y", "k3x", "k3y", "k4x",
                                                                 "k4y"))
        cc, ss, th = W["c"], W["s"], W["th"]
        R = self.R
        if R > 1:
            others = [r for r in range(R) if r != ref]
            w_follow = float(np.abs(w[others]).max()) if n else 0.0
        else:
            w_follow = 0.0
        vv[...] = v
        ww[...] = w
        x, y, theta = X[:, 0], X[:, 1], X[:, 2]
        for inputs in ref_in:
            small = h * (w_follow + max(abs(q[1]) for q in inputs)) < 0.5
            th0[...] = theta
            (v1, w1), (v2, w2), (v4, w4) = inputs
            # stage 1: heading theta0 (delta = 0: the rotation is the identity)
            vv[ref] = v1
            mul(vv, c, out=k1x)
            mul(vv, s, out=k1y)
            kt1[...] = ww
            kt1[ref] = w1
            # stage 2: theta0 + h/2 k1
            vv[ref] = v2
            mul(kt1, h / 2, out=th)
            add(th0, th, out=th)
            self._rotate(c, s, th, th0, cc, ss, small, W)
            mul(vv, cc, out=k2x)
            mul(vv, ss, out=k2y)
            kt2[...] = ww
            kt2[ref] = w2
            # stage 3: theta0 + h/2 k2; equal to stage 2 except on the reference robot's row
            k3x[...] = k2x
            k3y[...] = k2y
            r_ = slice(ref, ref + 1)
            Wr = {k: a[r_] for k, a in W.items()}
            mul(kt2[r_], h / 2, out=th[r_])
            add(th0[r_], th[r_], out=th[r_])
            self._rotate(c[r_], s[r_], th[r_], th0[r_], cc[r_], ss[r_], small, Wr)
            mul(vv[r_], cc[r_], out=k3x[r_])
            mul(vv[r_], ss[r_], out=k3y[r_])
            # stage 4: theta0 + h k3 (k3's heading rate is k2's)
            vv[ref] = v4
            mul(kt2, h, out=th)
            add(th0, th, out=th)
            self._rotate(c, s, th, th0, cc, ss, small, W)
            mul(vv, cc, out=k4x)
            mul(vv, ss, out=k4y)
            kt4[...] = ww
            kt4[ref] = w4
            # new = new + h/6 (k1 + 2 k2 + 2 k3 + k4)
            for out, a1, a2, a3, a4 in ((x, k1x, k2x, k3x, k4x), (y, k1y, k2y, k3y, k4y), (theta, kt1, kt2, kt2, kt4)):
                tmp = W["tmp"]
                mul(a2, 2, out=tmp)
                add(a1, tmp, out=tmp)
                mul(a3, 2, out=th)
                add(tmp, th, out=tmp)
                add(tmp, a4, out=tmp)
                mul(tmp, h / 6, out=tmp)
                add(out, tmp, out=out)
            self._rotate(c, s, theta, th0, cc, ss, small, W)
            c[...] = cc
            s[...] = ss

    @staticmethod
    def _rotate(c0, s0, theta, theta0, out_c, out_s, checked, W):
        """:func:`sim.batch._rotate` of ``delta = theta - theta0`` into ``out_c, out_s``."""
        mul, add, sub = np.multiply, np.add, np.subtract
        d, d2, ts, tc = W["d"], W["d2"], W["ts"], W["tc"]
        sub(theta, theta0, out=d)
        if not checked and not np.all(np.abs(d) < 0.5):
            th = np.arctan2(s0, c0) + d
            np.cos(th, out=out_c)
            np.sin(th, out=out_s)
            return
        mul(d, d, out=d2)
        np.divide(d2, 362880, out=ts)
        sub(1 / 5040, ts, out=ts)
        mul(d2, ts, out=ts)
        sub(1 / 120, ts, out=ts)
        mul(d2, ts, out=ts)
        sub(1 / 6, ts, out=ts)
        mul(d2, ts, out=ts)
        sub(1.0, ts, out=ts)
        mul(d, ts, out=ts)  # sin(delta)
        np.divide(d2, 3628800, out=tc)
        sub(1 / 40320, tc, out=tc)
        mul(d2, tc, out=tc)
        sub(1 / 720, tc, out=tc)
        mul(d2, tc, out=tc)
        sub(1 / 24, tc, out=tc)
        mul(d2, tc, out=tc)
        sub(0.5, tc, out=tc)
        mul(d2, tc, out=tc)
        sub(1.0, tc, out=tc)  # cos(delta)
        mul(c0, tc, out=out_c)
        mul(s0, ts, out=d)
        sub(out_c, d, out=out_c)
        mul(s0, tc, out=out_s)
        mul(c0, ts, out=d)
        add(out_s, d, out=out_s)


class ThreadedBank:
    """:meth:`sim.ekf.ComponentWork.step` on ``threads`` contiguous parts of the bank (same results)."""

    def __init__(self, M: int, block: int, pool=None, threads: int = 1):
        self.M, self.pool, self.threads = M, pool, max(int(threads), 1)
        self.works = [ekf_mod.ComponentWork(block) for _ in range(self.threads)]

    def step(self, X, Pc, v_j, w_j, d, dt, q_diag, z_range, z_bearing, valid, range_var, bearing_var, forward,
             outputs, totals):
        if self.pool is None or self.threads == 1:
            self.works[0].step(X, Pc, v_j, w_j, d, dt, q_diag, z_range, z_bearing, valid, range_var, bearing_var,
                               forward=forward, outputs=outputs, totals=totals)
            return

        def part(k):
            s = slice(k * self.M // self.threads, (k + 1) * self.M // self.threads)
            self.works[k].step(X[:, s], Pc[:, s], v_j[s], w_j[s], d[s], dt, q_diag, z_range[s], z_bearing[s],
                               valid[s], range_var, bearing_var, forward=forward, outputs=outputs[:, s],
                               totals=totals[s])

        list(self.pool.map(part, range(self.threads)))
