"""Separation-bearing control ``S_ijB_jC`` in the simulator: law (5), outputs ``l, psi``, Monte Carlo state
``(l, psi, e_theta)``."""

from __future__ import annotations

import math

import numpy as np

from ..controllers import relative_geometry, sbc_law, separation_state, wrap_angle
from ..kernels import KIND_SBC
from .base import SimKind

__all__ = ["SbcSim"]


class SbcSim(SimKind):
    """The SBC facet: one leader, separation ``l`` and bearing ``psi`` held at ``l^d, psi^d``."""

    name = "SBC"
    kernel_code = KIND_SBC
    samples = True
    report_quantities = ("l",)

    def controls(self, ctx, ctrl, j, d):
        l, psi, _, e, vi, wi = ctx.pair(ctx.index[ctrl.leader], j)
        vc, wc, det = sbc_law(l, psi, e, vi, wi, ctrl.l_d, ctrl.psi_d, ctrl.k1, ctrl.k2, d)
        return vc, wc, (det,)

    def kernel_row(self, ctrl, tables, f, c, j, plan, slots):
        i = plan.index[ctrl.leader]
        tables.lead1[f, c], tables.pair1[f, c] = i, plan.pair_index[(i, j)]
        tables.slot_l[f, c] = slots
        tables.kind[f, c] = KIND_SBC
        tables.par[f, c, :4] = (ctrl.l_d, ctrl.psi_d, ctrl.k1, ctrl.k2)
        tables.par[f, c, 5:7] = (math.cos(ctrl.psi_d), math.sin(ctrl.psi_d))  # the kernel's bearing frame
        return slots + 1

    def outputs(self, ctrl, formation, poses, robot_index, j, d):
        l, psi, _, _ = relative_geometry(poses[:, :, robot_index(ctrl.leader)], poses[:, :, j], d)
        return {"l": l, "psi": psi, "l_d": ctrl.l_d, "psi_d": ctrl.psi_d}

    def recovery_errors(self, ctrl, outputs):
        return np.abs(outputs["l"] - ctrl.l_d), np.abs(wrap_angle(outputs["psi"] - ctrl.psi_d))

    def bearing_set_points(self, ctrl):
        return (ctrl.psi_d,)

    def state_names(self, ctrl):
        return ("l", "psi", "e_theta")

    def goal_state(self, ctrl):
        return (ctrl.l_d, ctrl.psi_d, 0.0)

    def goal_box(self, ctrl, half):
        e_l, e_psi, e_theta = half
        return (max(ctrl.l_d - e_l, 0.0), ctrl.psi_d - e_psi, -e_theta), (ctrl.l_d + e_l, ctrl.psi_d + e_psi, e_theta)

    def default_bounds(self, ctrl, e_range, half_l, half_angle):
        e_lo, e_hi = e_range
        return ((max(ctrl.l_d - half_l, 0.05), ctrl.psi_d - half_angle, e_lo - half_angle),
                (ctrl.l_d + half_l, ctrl.psi_d + half_angle, e_hi + half_angle))

    def validity_bounds(self, ctrl, r2, d):
        return (max(d, 0.05), ctrl.psi_d - math.pi, -math.pi), (r2, ctrl.psi_d + math.pi, math.pi)

    def outer_floor(self, ctrl):
        return [0.05, -np.inf, -math.pi]

    def coordinates(self, ctrl):
        """``l``, ``psi``, ``e_theta`` and the errors ``e_l = l^d - l``, ``e_psi = wrap(psi^d - psi)`` (the
        paper's ``e1, e2, e3`` for ``SB_13C``)."""
        l_d, psi_d = ctrl.l_d, ctrl.psi_d
        coords = {"l": lambda x: x[..., 0], "psi": lambda x: x[..., 1], "e_theta": lambda x: x[..., 2],
                  "e_l": lambda x: l_d - x[..., 0], "e_psi": lambda x: wrap_angle(psi_d - x[..., 1])}
        coords.update(e1=coords["e_l"], e2=coords["e_psi"], e3=coords["e_theta"])
        return coords

    def place(self, ctrl, poses, states, names, j, d, valid):
        leader = poses[:, names.index(ctrl.leader)]
        l, psi, e = states[:, 0], states[:, 1], states[:, 2]
        th_j = leader[:, 2] - e
        px = leader[:, 0] + l * np.cos(leader[:, 2] + psi)
        py = leader[:, 1] + l * np.sin(leader[:, 2] + psi)
        return th_j, px, py

    def relative_state(self, ctrl, poses, names, j, d):
        i = names.index(ctrl.leader)
        l, psi, e = separation_state(poses[..., i, :], poses[..., j, :], d)
        return np.stack([l, psi, e], axis=-1)

    def goal_test(self, ctrl, tol_l, tol_psi):
        def goal(x):
            return (np.abs(x[:, 0] - ctrl.l_d) < tol_l) & (np.abs(wrap_angle(x[:, 1] - ctrl.psi_d)) < tol_psi)

        return goal
