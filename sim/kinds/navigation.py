"""Autonomous navigation ``AutonNavig`` in the simulator: constant speed, turn towards the nearest palette
leader (no outputs, no singularities, no Monte Carlo region)."""

from __future__ import annotations

import numpy as np

from ..controllers import auton_navig_law
from ..kernels import KIND_NAV
from .base import SimKind

__all__ = ["NavigationSim"]


class NavigationSim(SimKind):
    """The AutonNavig facet: heads for the nearest leader of the robot's palette."""

    name = "AutonNavig"
    kernel_code = KIND_NAV
    report_quantities = ()

    def controls(self, ctx, ctrl, j, d):
        poses = ctx.poses
        N = poses.shape[0]
        best_r = np.full(N, np.inf)
        best_b = np.zeros(N)
        for i in ctx.palette_leaders[ctrl.robot]:
            if not ctx.estimated:
                th = poses[:, j, 2]
                dx = poses[:, i, 0] - poses[:, j, 0] - d * np.cos(th)
                dy = poses[:, i, 1] - poses[:, j, 1] - d * np.sin(th)
                rng_, bear = np.hypot(dx, dy), np.arctan2(dy, dx) - th
            else:
                l, _, g, _, _, _ = ctx.pair(i, j)
                rng_, bear = l, g + np.pi  # the leader is seen opposite to P_j - C_i
            closer = rng_ < best_r
            best_r = np.where(closer, rng_, best_r)
            best_b = np.where(closer, bear, best_b)
        vc, wc, _ = auton_navig_law(best_b, ctrl.speed, ctrl.k)
        return vc, wc, ()

    def kernel_row(self, ctrl, tables, f, c, j, plan, slots):
        tables.kind[f, c] = KIND_NAV
        tables.par[f, c, :2] = (ctrl.speed, ctrl.k)
        for m, i in enumerate(plan.palette_leaders[ctrl.robot]):
            tables.nav_lead[f, c, m], tables.nav_pair[f, c, m] = i, plan.pair_index[(i, j)]
        return slots
