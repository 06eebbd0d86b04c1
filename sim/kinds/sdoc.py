"""Separation-distance-to-obstacle control ``S_ijD_0C`` in the simulator: law (12), outputs ``l, delta``."""

from __future__ import annotations

import numpy as np

from ..controllers import relative_geometry, sdoc_law, wrap_angle
from ..kernels import KIND_SDOC
from ..obstacles import nearest_obstacle
from .base import SimKind

__all__ = ["SdocSim"]


class SdocSim(SimKind):
    """The SDoC facet: separation ``l^d`` from the leader and distance ``delta0`` from one obstacle."""

    name = "SDoC"
    kernel_code = KIND_SDOC
    report_quantities = ("l", "cos(gamma_0j-gamma_ij)")

    def controls(self, ctx, ctrl, j, d):
        l, psi, g, _, vi, _ = ctx.pair(ctx.index[ctrl.leader], j)
        ob = ctx.formation.obstacle(ctrl.obstacle)
        poses = ctx.poses
        th = poses[:, j, 2]
        pts = np.stack([poses[:, j, 0] + d * np.cos(th), poses[:, j, 1] + d * np.sin(th)], axis=-1)
        delta, th0, _ = nearest_obstacle([ob], pts)
        vc, wc, det = sdoc_law(l, psi, g, vi, delta, wrap_angle(th0 - th), ctrl.l_d, ctrl.delta0, ctrl.k0, ctrl.k1, d,
                               *ctx.damp)
        return vc, wc, (l, det)

    def kernel_row(self, ctrl, tables, f, c, j, plan, slots):
        i = plan.index[ctrl.leader]
        tables.lead1[f, c], tables.pair1[f, c] = i, plan.pair_index[(i, j)]
        tables.slot_l[f, c] = slots
        tables.kind[f, c] = KIND_SDOC
        tables.par[f, c, :5] = (ctrl.l_d, 0.0, ctrl.k1, ctrl.k0, ctrl.delta0)
        tables.obstacle[f, c] = [o.name for o in plan.formation.obstacles].index(ctrl.obstacle)
        tables.slot_det[f, c] = slots + 1
        return slots + 2

    def outputs(self, ctrl, formation, poses, robot_index, j, d):
        l, _, _, _ = relative_geometry(poses[:, :, robot_index(ctrl.leader)], poses[:, :, j], d)
        th = poses[:, :, j, 2]
        pts = np.stack([poses[:, :, j, 0] + d * np.cos(th), poses[:, :, j, 1] + d * np.sin(th)], axis=-1)
        delta, _, _ = nearest_obstacle([formation.obstacle(ctrl.obstacle)], pts)
        return {"l": l, "delta": delta, "l_d": ctrl.l_d, "delta_d": ctrl.delta0}
