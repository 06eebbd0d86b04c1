"""Separation-separation control ``S_ikS_jkC`` in the simulator: law (8), outputs ``l_ik, l_jk``, Monte Carlo
state ``(l_ik, l_jk, e_theta)`` (``e_theta`` with respect to the first leader)."""

from __future__ import annotations

import math

import numpy as np

from hybrid.formation import ssc_point

from ..controllers import relative_geometry, separation_state, ssc_law
from ..kernels import KIND_SSC
from .base import SimKind

__all__ = ["SscSim"]


class SscSim(SimKind):
    """The SSC facet: two leaders, both separations held at ``l^d``."""

    name = "SSC"
    kernel_code = KIND_SSC
    samples = True
    report_quantities = ("l", "sin(gamma_jk-gamma_ik)")  # the bearings that define gamma are undefined at l = 0

    def controls(self, ctx, ctrl, j, d):
        i1, i2 = (ctx.index[n] for n in ctrl.leaders)
        l1, psi1, g1, _, v1, _ = ctx.pair(i1, j)
        l2, psi2, g2, _, v2, _ = ctx.pair(i2, j)
        vc, wc, det = ssc_law(l1, psi1, g1, v1, l2, psi2, g2, v2, ctrl.l_d[0], ctrl.l_d[1], ctrl.k1, d, *ctx.damp)
        return vc, wc, (np.minimum(l1, l2), det)

    def kernel_row(self, ctrl, tables, f, c, j, plan, slots):
        i1, i2 = (plan.index[n] for n in ctrl.leaders)
        tables.kind[f, c] = KIND_SSC
        tables.lead1[f, c], tables.lead2[f, c] = i1, i2
        tables.pair1[f, c], tables.pair2[f, c] = plan.pair_index[(i1, j)], plan.pair_index[(i2, j)]
        tables.par[f, c, :3] = (ctrl.l_d[0], ctrl.l_d[1], ctrl.k1)
        tables.slot_l[f, c], tables.slot_det[f, c] = slots, slots + 1
        return slots + 2

    def outputs(self, ctrl, formation, poses, robot_index, j, d):
        out = {}
        for leader, l_d in zip(ctrl.leaders, ctrl.l_d, strict=True):
            l, _, _, _ = relative_geometry(poses[:, :, robot_index(leader)], poses[:, :, j], d)
            out[f"l_{leader}"] = l
            out[f"l_{leader}_d"] = l_d
        return out

    def state_names(self, ctrl):
        return (f"l_{ctrl.leaders[0]}", f"l_{ctrl.leaders[1]}", "e_theta")

    def goal_state(self, ctrl):
        return (ctrl.l_d[0], ctrl.l_d[1], 0.0)

    def goal_box(self, ctrl, half):
        e_l, _, e_theta = half
        return ((max(ctrl.l_d[0] - e_l, 0.0), max(ctrl.l_d[1] - e_l, 0.0), -e_theta),
                (ctrl.l_d[0] + e_l, ctrl.l_d[1] + e_l, e_theta))

    def default_bounds(self, ctrl, e_range, half_l, half_angle):
        e_lo, e_hi = e_range
        return ((max(ctrl.l_d[0] - half_l, 0.05), max(ctrl.l_d[1] - half_l, 0.05), e_lo - half_angle),
                (ctrl.l_d[0] + half_l, ctrl.l_d[1] + half_l, e_hi + half_angle))

    def validity_bounds(self, ctrl, r2, d):
        return (0.05, 0.05, -math.pi), (r2, r2, math.pi)

    def outer_floor(self, ctrl):
        return [0.05, 0.05, -math.pi]

    def coordinates(self, ctrl):
        """``l_<leader>``, ``e_theta``, ``e_l1``, ``e_l2`` (the paper's ``e1, e4, e3`` for ``S_13S_23C``)."""
        a, b = ctrl.leaders
        la, lb = ctrl.l_d
        coords = {f"l_{a}": lambda x: x[..., 0], f"l_{b}": lambda x: x[..., 1], "e_theta": lambda x: x[..., 2],
                  "e_l1": lambda x: la - x[..., 0], "e_l2": lambda x: lb - x[..., 1]}
        coords.update(e1=coords["e_l1"], e4=coords["e_l2"], e3=coords["e_theta"])
        return coords

    def place(self, ctrl, poses, states, names, j, d, valid):
        i1, i2 = (names.index(n_) for n_ in ctrl.leaders)
        n = len(states)
        th_j = poses[:, i1, 2] - states[:, 2]
        px = np.empty(n)
        py = np.empty(n)
        for k in range(n):  # placement only (once per run, not per step)
            p = ssc_point(tuple(poses[k, i1, :2]), tuple(poses[k, i2, :2]), (states[k, 0], states[k, 1]), ctrl.side)
            if p is None:
                valid[k] = False
                p = (poses[k, j, 0] + d, poses[k, j, 1])
            px[k], py[k] = p
        return th_j, px, py

    def relative_state(self, ctrl, poses, names, j, d):
        i1, i2 = (names.index(n_) for n_ in ctrl.leaders)
        l1, _, e = separation_state(poses[..., i1, :], poses[..., j, :], d, bearing=False)
        l2, _, _ = separation_state(poses[..., i2, :], poses[..., j, :], d, bearing=False)
        return np.stack([l1, l2, e], axis=-1)

    def goal_test(self, ctrl, tol_l, tol_psi):
        def goal(x):
            return (np.abs(x[:, 0] - ctrl.l_d[0]) < tol_l) & (np.abs(x[:, 1] - ctrl.l_d[1]) < tol_l)

        return goal
