"""The Python side of the compiled sample loop: the formation as kernel tables, and the per-simulation state.

:func:`sim.batch.simulate` builds one :class:`KernelLoop` per simulation and calls its ``camera``,
``clearance``, ``ekf`` and ``step`` once per sample (see :mod:`sim.kernels`).
"""

from __future__ import annotations

import numpy as np

from hybrid.formation import CircleObstacle

from .kernels import camera, clearance, ekf_step, sample_step
from .kinds import SIM_KINDS, KernelTables

__all__ = ["Program", "KernelLoop", "build_program", "stage_tables"]


class Program:
    """The formation as integer and float tables the kernels read (built once per simulation).

    Attributes are numpy arrays; see :func:`build_program`.
    """

    def __init__(self, **tables):
        self.__dict__.update(tables)

    def args(self):
        """The packed tables, in the order :func:`sample_step` takes them."""
        order = np.ascontiguousarray(np.stack([self.order_j, self.order_f]))
        itab = np.ascontiguousarray(np.stack([self.kind, self.lead1, self.lead2, self.pair1, self.pair2,
                                              self.obstacle, self.slot_l, self.slot_det], axis=-1))
        nav = np.ascontiguousarray(np.stack([self.nav_lead, self.nav_pair], axis=-1))
        ob_i = np.ascontiguousarray(np.stack([self.ob_kind, self.ob_off, self.ob_cnt], axis=-1).reshape(-1, 3))
        rob = np.ascontiguousarray(np.stack([self.d, self.v_max, self.w_max, 1.0 / self.d]))
        damp = np.array([self.damp_below, self.damping])
        return (order, itab, self.par, nav, ob_i, np.ascontiguousarray(self.ob_circle), self.ob_verts, rob,
                int(self.ref), damp)


def build_program(plan) -> Program:
    """The controller palettes, pairs, obstacles and limits of a :class:`sim.batch._Plan` as kernel tables."""
    formation = plan.formation
    followers = plan.followers
    F = len(followers)
    palettes = [formation.palette(r) for r in followers]
    width = max([len(p) for p in palettes] + [1])
    shape = (max(F, 1), width)
    kind = np.full(shape, -1, dtype=np.int64)
    lead1, lead2, pair1, pair2, obstacle = (np.zeros(shape, dtype=np.int64) for _ in range(5))
    slot_l, slot_det = np.zeros(shape, dtype=np.int64), np.zeros(shape, dtype=np.int64)
    par = np.zeros(shape + (7,))
    n_lead = max([len(v) for v in plan.palette_leaders.values()] + [1])
    nav_lead = np.full(shape + (n_lead,), -1, dtype=np.int64)
    nav_pair = np.zeros(shape + (n_lead,), dtype=np.int64)
    tables = KernelTables(kind, lead1, lead2, pair1, pair2, obstacle, slot_l, slot_det, par, nav_lead, nav_pair)
    slots = 0
    for f, robot in enumerate(followers):
        j = plan.index[robot]
        for c, ctrl in enumerate(palettes[f]):
            slots = SIM_KINDS[ctrl.kind].kernel_row(ctrl, tables, f, c, j, plan, slots)
    obs = formation.obstacles
    ob_kind = np.array([0 if isinstance(o, CircleObstacle) else 1 for o in obs], dtype=np.int64)
    ob_circle = np.array([[*o.center, o.radius] if isinstance(o, CircleObstacle) else [0.0, 0.0, 0.0]
                          for o in obs], dtype=float).reshape(len(obs), 3)
    verts = [np.asarray(o.vertices, dtype=float).reshape(-1, 2) if ob_kind[k] else np.zeros((0, 2))
             for k, o in enumerate(obs)]
    ob_cnt = np.array([len(v) for v in verts], dtype=np.int64)
    ob_off = np.concatenate([[0], np.cumsum(ob_cnt)[:-1]]).astype(np.int64) if len(obs) else np.zeros(0, np.int64)
    ob_verts = np.concatenate(verts) if len(obs) else np.zeros((0, 2))
    order = [r for r in plan.order if r in plan.follower_pos]
    return Program(order_j=np.array([plan.index[r] for r in order], dtype=np.int64),
                   order_f=np.array([plan.follower_pos[r] for r in order], dtype=np.int64),
                   npal=np.array([len(p) for p in palettes] or [0], dtype=np.int64), kind=kind, lead1=lead1,
                   lead2=lead2, pair1=pair1, pair2=pair2, par=par, obstacle=obstacle, nav_lead=nav_lead,
                   nav_pair=nav_pair, ob_kind=ob_kind, ob_circle=ob_circle, ob_off=ob_off, ob_cnt=ob_cnt,
                   ob_verts=np.ascontiguousarray(ob_verts), d=np.asarray(plan.d, dtype=float),
                   v_max=np.asarray(plan.v_max, dtype=float), w_max=np.asarray(plan.w_max, dtype=float),
                   slot_l=slot_l, slot_det=slot_det, ref=int(plan.ref), damp_below=0.0, damping=0.0,
                   slots=slots, palettes=palettes)


def stage_tables(plan, references, times, substeps: int, h: float):
    """Reference inputs ``(S+1, G, substeps, 3, 2)`` of each reference and held masks ``(S+1, substeps, 3, R)``
    at the RK4 stage times ``t + s h + (0, h/2, h)`` of every sample time ``t``."""
    t0 = times[:, None] + np.arange(substeps)[None, :] * h
    T = np.stack([t0, t0 + h / 2, t0 + h], axis=-1)
    ref = np.empty((len(times), len(references), substeps, 3, 2))
    for g, reference in enumerate(references):
        v_fn, w_fn = reference.numeric()
        ref[:, g, :, :, 0] = np.broadcast_to(np.asarray(v_fn(T), dtype=float), T.shape)
        ref[:, g, :, :, 1] = np.broadcast_to(np.asarray(w_fn(T), dtype=float), T.shape)
    held = np.zeros(T.shape + (plan.R,), dtype=np.bool_)
    for r, start, end in plan.holds:
        held[..., r] |= (start <= T) & (T < end)
    return ref, held


class KernelLoop:
    """The per-simulation state of the kernels: tables, per-copy options, heading cosines ``C, S`` (R, N)."""

    def __init__(self, plan, sopts, times, substeps: int, h: float, N: int, P: int, use_ekf: bool, references=None,
                 reference_index=None, ekf_copies=None):
        prog = build_program(plan)
        prog.damp_below, prog.damping = float(sopts.damp_below), float(sopts.damping)
        self.prog, self.args = prog, prog.args()
        refs = [plan.formation.reference] if references is None else list(references)
        self.ref_all, self.held_all = stage_tables(plan, refs, np.asarray(times, dtype=float), substeps, h)
        if reference_index is None:
            self.profile = np.zeros(N, dtype=np.int64)
        else:
            self.profile = np.ascontiguousarray(reference_index, dtype=np.int64)
            if self.profile.shape != (N,) or (N and (self.profile.min() < 0 or self.profile.max() >= len(refs))):
                raise ValueError(f"reference_index must have shape ({N},) and index the {len(refs)} references")
        if ekf_copies is None:
            self.use_est = np.full(N, bool(use_ekf))
        else:
            self.use_est = np.ascontiguousarray(ekf_copies, dtype=np.bool_) & bool(use_ekf)
            if self.use_est.shape != (N,):
                raise ValueError(f"ekf_copies must have shape ({N},)")
        self.N, self.R, self.P, self.h = N, plan.R, P, float(h)
        self.d = np.asarray(plan.d, dtype=float)
        self.pair_follower = np.asarray(plan.pair_follower, dtype=np.int64)
        self.d_pair = self.d[self.pair_follower] if P else np.zeros(0)
        self.dets = np.zeros((N, max(prog.slots, 1)))
        self.items = []  # the singularity report of sim.batch._controls, in its order
        for robot in plan.order:
            if robot not in plan.follower_pos:
                continue
            f = plan.follower_pos[robot]
            for c, ctrl in enumerate(prog.palettes[f]):
                for m, kind_name in enumerate(SIM_KINDS[ctrl.kind].report_quantities):
                    slot = prog.slot_l[f, c] if m == 0 else prog.slot_det[f, c]
                    self.items.append((f, ctrl.name, kind_name, int(slot), c))
        self._no_est, self._no_X = np.zeros((4, 1, 1)), np.zeros((5, 1, 1))
        #: the copies whose camera readings something reads (the caller narrows it: EKF copies, no guards)
        self.sensed = np.ones(N, dtype=np.bool_)
        self.C = self.S = None

    def clearance(self, poses_st):
        """``sim.batch._obstacle_clearance`` of the current poses, (N, R)."""
        out = np.empty((self.N, self.R))
        order, itab, par, nav, ob_i, ob_f, ob_verts, rob, ref, damp = self.args
        clearance(poses_st, self.C, self.S, self.d, ob_i, ob_f, ob_verts, out)
        return out

    def camera(self, poses_st, rng, sensors, observers, targets):
        """:func:`sim.sensors.observe_pairs` (the same draws in the same order) for the copies in :attr:`sensed`."""
        from .sensors import CameraReading

        shape = (self.N, len(observers))
        noise_r = rng.standard_normal(shape)
        noise_b = rng.standard_normal(shape)
        keep = rng.random(shape) >= sensors.dropout
        out_r, out_b, det = np.empty(shape), np.empty(shape), np.empty(shape, dtype=np.bool_)
        camera(poses_st, self.C, self.S, self.d, np.asarray(observers, dtype=np.int64),
               np.asarray(targets, dtype=np.int64), noise_r, noise_b, keep, float(sensors.r2),
               float(sensors.range_noise), float(sensors.bearing_noise), out_r, out_b, det, self.sensed)
        return CameraReading(out_r, out_b, det)

    def ekf(self, X_est, P_est, prev_vw, dt, q_diag, reading, Rm, forward, outputs, totals):
        ekf_step(X_est, P_est, np.ascontiguousarray(prev_vw[0]), np.ascontiguousarray(prev_vw[1]),
                 self.pair_follower, self.N, self.d_pair, float(dt), np.asarray(q_diag, dtype=float), reading.range,
                 reading.bearing, reading.detected, float(Rm[0, 0]), float(Rm[1, 1]), bool(forward), 2.0, outputs,
                 totals, self.use_est)

    def step(self, k, poses_st, active, X_est, est_buf, report):
        """Controls of sample ``k`` and the poses at sample ``k + 1``: ``(v, w, X_new, (C, S), totals)``."""
        N, R = self.N, self.R
        Xn, Cn, Sn = np.empty_like(poses_st), np.empty_like(self.C), np.empty_like(self.S)
        v, w, totals = np.empty((N, R)), np.empty((N, R)), np.empty(N)
        if X_est is None:
            est, Xe = self._no_est, self._no_X
        else:
            est, Xe = est_buf.reshape(4, self.P, N), X_est.reshape(5, self.P, N)
        act = np.ascontiguousarray(active, dtype=np.int64)
        sample_step(poses_st, self.C, self.S, Xn, Cn, Sn, act, self.use_est, est, Xe, self.ref_all[k], self.profile,
                    self.held_all[k], self.h, v, w, self.dets, totals, *self.args)
        for f, cname, kind_name, slot, c in self.items:
            mask = act[:, f] == c
            if mask.any():
                report.append((f, cname, kind_name, self.dets[:, slot], mask))
        return v, w, Xn, (Cn, Sn), totals
