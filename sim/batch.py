"""Batch simulation of N independent copies of a formation (numpy arrays with a batch axis).

Every sample (period ``dt = 1 / rate``) the simulator

1. takes a camera reading of every robot by every robot (:mod:`sim.sensors`),
2. runs the per-pair EKFs (predict with last sample's odometry, update with the reading),
3. lets the supervisor choose each follower's controller from measured values,
4. computes the controls and integrates the unicycles with ``substeps`` fixed RK4 steps.

With ``ekf=False`` the controllers use the true state and are re-evaluated at every RK4 stage (the
continuous-time closed loop of the paper, so that ``l' = k1 (l^d - l)`` holds to integration
accuracy). With ``ekf=True`` they use the estimates and are held over the sample (zero-order hold),
as on the real robots. The reference robot's inputs ``v(t), w(t)`` are evaluated at every stage.
Inputs are saturated to ``v_max, w_max``; a held robot (``simulation.disturbances``) has ``v = w = 0``.

A copy whose state or estimates become NaN/inf is frozen at its last finite state and flagged.

Speed (``benchmarks/bench_sim.py``): poses are stored ``(robot, component, copy)`` so that every
per-robot column is contiguous over copies; the EKF bank is pair-major; the EKF and the held-input RK4
(the EKF loop) run in place on cache-sized blocks of copies (``SimulationOptions.block_size``,
optionally on ``threads``) with preallocated temporaries. All of it performs the same floating-point
operations in the same order as the plain array code, so results are bit-identical for every block
size and thread count.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from hybrid.formation import CircleObstacle, Formation, toposort
from hybrid.provenance import versions

from . import ekf as ekf_mod
from .block_loops import HeldRK4, ThreadedBank
from .controllers import relative_geometry, wrap_angle
from .kernel_loop import KernelLoop
from .kinds import SIM_KINDS, ControlContext
from .obstacles import obstacle_distance
from .sensors import observe_pairs
from .supervisor import ChatterEvent, SingularityEvent, Supervisor, SupervisorOptions, SwitchEvent

__all__ = ["SimulationOptions", "SimulationResult", "simulate", "initial_poses", "ekf_pairs"]


# copies per block of the EKF and RK4 loops: large enough that numpy's per-call cost is small against the
# work of a call, small enough that the block's temporaries stay in cache (best measured by bench_sim.py)
_DEFAULT_BLOCK = 4096


@dataclass(frozen=True)
class SimulationOptions:
    """How to simulate.

    ``None`` fields take the config's value (``seed``, ``sensors.rate``, ``simulation.duration``,
    ``simulation.substeps``). ``fixed_controllers`` pins robots to one controller (rules ignored).
    """

    n_copies: int = 1
    seed: int | None = None
    ekf: bool = True
    duration: float | None = None
    rate: float | None = None
    substeps: int | None = None
    record: bool = True
    integrator: str = "rk4"  # or "solve_ivp": scipy RK45 per copy (the reference loop of the benchmark)
    fixed_controllers: tuple[tuple[str, str], ...] = ()
    block_size: int | None = None  # copies per cache block of the hot loops (None: _DEFAULT_BLOCK); same results
    threads: int = 1  # threads sharing the blocks of the EKF and RK4 loops; same results
    kernel: str = "numba"  # "numba": the compiled sample loop (sim.kernels); "numpy": the reference array code
    clearance: bool = True  # track min_clearance (else inf); the guards' obstacle distances are taken regardless
    supervisor: SupervisorOptions = field(default_factory=SupervisorOptions)
    ekf_options: ekf_mod.EKFOptions = field(default_factory=ekf_mod.EKFOptions)


@dataclass(frozen=True)
class SimulationResult:
    """Everything a simulation produced, and how (``seed``, ``dt``, ``substeps``, ``ekf``, ``versions``).

    Arrays with a time axis have ``len(times)`` rows (the state at each sample, the controller and
    controls applied from it); they are ``None`` unless ``record`` was set.
    """

    formation: str
    robots: tuple[str, ...]
    followers: tuple[str, ...]
    palettes: tuple[tuple[str, ...], ...]
    pairs: tuple[tuple[str, str], ...]  # (leader, follower) of every EKF
    mode_names: tuple[str, ...]
    times: np.ndarray
    final_poses: np.ndarray  # (N, R, 3)
    final_active: np.ndarray  # (N, F)
    poses: np.ndarray | None  # (S+1, N, R, 3)
    active: np.ndarray | None  # (S+1, N, F) controller index into palettes[f]
    mode_index: np.ndarray | None  # (S+1, N) index into mode_names
    controls: np.ndarray | None  # (S+1, N, R, 2)
    estimates: np.ndarray | None  # (S+1, N, P, 5), see sim.ekf.STATE_NAMES
    truth: np.ndarray | None  # (S+1, N, P, 5)
    switches: tuple[SwitchEvent, ...]
    chattering: tuple[ChatterEvent, ...]
    singularities: tuple[SingularityEvent, ...]
    event_counts: dict[str, int]
    nonfinite: np.ndarray  # (N,) bool: the copy hit NaN/inf and was frozen
    nonfinite_time: np.ndarray  # (N,) time of detection, NaN when never
    min_clearance: np.ndarray  # (N, R) smallest signed obstacle distance of the controlled point (inf: untracked)
    seed: int
    dt: float
    substeps: int
    ekf: bool
    n_copies: int
    versions: dict[str, str]

    def robot_index(self, name: str) -> int:
        return self.robots.index(name)

    def separation(self, leader: str, follower: str, d: float) -> tuple[np.ndarray, np.ndarray]:
        """True ``(l, psi)`` over time, shape (S+1, N), from recorded poses."""
        if self.poses is None:
            raise ValueError("simulate with record=True to get time histories")
        i, j = self.robot_index(leader), self.robot_index(follower)
        l, psi, _, _ = relative_geometry(self.poses[:, :, i], self.poses[:, :, j], d)
        return l, psi

    def mode_sequence(self, copy: int = 0) -> list[tuple[float, str]]:
        """``[(time entered, mode name), ...]`` of one copy."""
        if self.mode_index is None:
            raise ValueError("simulate with record=True to get the mode sequence")
        codes = self.mode_index[:, copy]
        change = np.flatnonzero(np.diff(codes)) + 1
        starts = np.concatenate([[0], change])
        return [(float(self.times[k]), self.mode_names[int(codes[k])]) for k in starts]


def initial_poses(formation: Formation, n_copies: int = 1) -> np.ndarray:
    """The config's initial poses repeated over copies, shape (N, R, 3)."""
    base = np.array([[r.x, r.y, r.theta] for r in formation.robots], dtype=float)
    return np.repeat(base[None], n_copies, axis=0)


def ekf_pairs(formation: Formation, followers=None) -> list[tuple[int, int]]:
    """The simulator's EKF pairs ``(leader index, follower index)`` in its order (palette-driven).

    ``followers`` are the follower robots in the supervisor's order (default ``formation.followers``, which
    is the supervisor's).
    """
    index = {r.name: k for k, r in enumerate(formation.robots)}
    if followers is None:
        followers = formation.followers
    pairs: list[tuple[int, int]] = []
    for robot in followers:
        for ld in (ld for c in formation.palette(robot) for ld in c.leaders):
            p = (index[ld], index[robot])
            if p not in pairs:
                pairs.append(p)
    return pairs


class _Plan:
    """Index tables precomputed from the formation (no per-step dictionary lookups of names)."""

    def __init__(self, formation: Formation, fixed: dict[str, str]):
        self.formation = formation
        names = [r.name for r in formation.robots]
        self.names = names
        self.index = {n: k for k, n in enumerate(names)}
        self.R = len(names)
        self.d = np.array([r.d for r in formation.robots])
        self.v_max = np.array([np.inf if r.v_max is None else r.v_max for r in formation.robots])
        self.w_max = np.array([np.inf if r.w_max is None else r.w_max for r in formation.robots])
        self.ref = self.index[formation.reference.robot]
        self.supervisor = Supervisor(formation, fixed)
        self.followers = list(self.supervisor.followers)
        self.follower_pos = {n: f for f, n in enumerate(self.followers)}
        palette_edges = [(ld, c.robot) for c in formation.controllers for ld in c.leaders]
        self.order = [r for r in toposort(names, palette_edges) if r != formation.reference.robot]
        pairs = ekf_pairs(formation, self.followers)
        self.pairs = pairs
        self.pair_index = {p: k for k, p in enumerate(pairs)}
        self.pair_leader = np.array([p[0] for p in pairs], dtype=int)
        self.pair_follower = np.array([p[1] for p in pairs], dtype=int)
        self.palette_leaders = {robot: sorted({self.index[ld] for c in formation.palette(robot) for ld in c.leaders})
                                for robot in self.followers}
        self.obstacle_names = [o.name for o in formation.obstacles]
        self.holds = [(self.index[h.robot], h.start, h.start + h.duration) for h in formation.simulation.disturbances]
        self.v_ref, self.w_ref = formation.reference.numeric()

    def held(self, t: float) -> np.ndarray:
        mask = np.zeros(self.R, dtype=bool)
        for r, start, end in self.holds:
            if start <= t < end:
                mask[r] = True
        return mask


def _reference_inputs(plan: _Plan, t: float) -> tuple[float, float]:
    return float(plan.v_ref(t)), float(plan.w_ref(t))


def _controls(plan: _Plan, t, poses, active, est, opts: SupervisorOptions, report=None):
    """Controls (N, R) of every robot; ``est`` are EKF outputs per pair or None for true state.

    ``report`` (a list) receives ``(f, controller name, kind, det array, mask)`` for singularity checks.
    """
    N = poses.shape[0]
    v = np.zeros((N, plan.R))
    w = np.zeros((N, plan.R))
    held = plan.held(t)
    vr, wr = _reference_inputs(plan, t)
    v[:, plan.ref] = 0.0 if held[plan.ref] else np.clip(vr, -plan.v_max[plan.ref], plan.v_max[plan.ref])
    w[:, plan.ref] = 0.0 if held[plan.ref] else np.clip(wr, -plan.w_max[plan.ref], plan.w_max[plan.ref])
    cache: dict[int, tuple] = {}

    def pair(i, j):
        p = plan.pair_index[(i, j)]
        if p not in cache:
            if est is None:
                l, psi, gamma, e = relative_geometry(poses[:, i], poses[:, j], plan.d[j])
                cache[p] = (l, psi, gamma, e, v[:, i], w[:, i])
            else:
                cache[p] = tuple(a[p] for a in est)  # (P, N): contiguous rows
        return cache[p]

    ctx = ControlContext(plan.formation, plan.index, plan.palette_leaders, poses, est is not None, pair,
                         (opts.damp_below, opts.damping))
    for robot in plan.order:
        j = plan.index[robot]
        f = plan.follower_pos[robot]
        d = plan.d[j]
        vj = np.zeros(N)
        wj = np.zeros(N)
        for c_idx, ctrl in enumerate(plan.formation.palette(robot)):
            mask = active[:, f] == c_idx
            if not mask.any():
                continue
            kind = SIM_KINDS[ctrl.kind]
            vc, wc, dets = kind.controls(ctx, ctrl, j, d)
            if mask.all():  # the usual case: one controller for every copy
                vj, wj = np.asarray(vc, dtype=float), np.asarray(wc, dtype=float)
            else:
                vj = np.where(mask, vc, vj)
                wj = np.where(mask, wc, wj)
            if report is not None:
                for quantity, det in zip(kind.report_quantities, dets, strict=True):
                    report.append((f, ctrl.name, quantity, det, mask))
        if held[j]:
            vj = np.zeros(N)
            wj = np.zeros(N)
        v[:, j] = np.clip(vj, -plan.v_max[j], plan.v_max[j]) if np.isfinite(plan.v_max[j]) else vj
        w[:, j] = np.clip(wj, -plan.w_max[j], plan.w_max[j]) if np.isfinite(plan.w_max[j]) else wj
    return v, w


def _unicycle(poses, v, w):
    th = poses[..., 2]
    out = np.empty_like(poses)
    out[..., 0] = v * np.cos(th)
    out[..., 1] = v * np.sin(th)
    out[..., 2] = w
    return out


def _controlled_points(poses, d, trig=None):
    c, s = trig if trig is not None else (np.cos(poses[..., 2]), np.sin(poses[..., 2]))
    out = np.empty(poses.shape[:-1] + (2,))
    out[..., 0] = poses[..., 0] + d * c
    out[..., 1] = poses[..., 1] + d * s
    return out


def _obstacle_clearance(obstacles, poses, d, trig):
    """``nearest_obstacle(obstacles, _controlled_points(poses, d, trig))[0]``, (N, R), without the tangents.

    The guards need only the distance: circles are done here with the same arithmetic (``hypot`` of
    ``P - centre``, minus the radius), polygons by :func:`sim.obstacles.obstacle_distance`.
    """
    c, s = trig
    px = poses[..., 0] + d * c
    py = poses[..., 1] + d * s
    best = np.full(px.shape, np.inf)
    pts = None
    for ob in obstacles:
        if isinstance(ob, CircleObstacle):
            delta = np.hypot(px - ob.center[0], py - ob.center[1])
            delta -= ob.radius
        else:
            if pts is None:
                pts = np.stack([px, py], axis=-1)
            delta = obstacle_distance(ob, pts)[0]
        best = np.where(delta < best, delta, best)
    return best


def _pair_truth(plan: _Plan, poses, v, w):
    """True EKF state ``[q_x, q_y, e, v_i, w_i]`` per pair, shape (N, P, 5)."""
    i, j = plan.pair_leader, plan.pair_follower
    th_j = poses[:, j, 2]
    pj = _controlled_points(poses[:, j], plan.d[j])
    dx = poses[:, i, 0] - pj[..., 0]
    dy = poses[:, i, 1] - pj[..., 1]
    c, s = np.cos(th_j), np.sin(th_j)
    out = np.empty(poses.shape[:1] + (len(plan.pairs), 5))
    out[..., 0] = c * dx + s * dy
    out[..., 1] = -s * dx + c * dy
    out[..., 2] = wrap_angle(poses[:, i, 2] - th_j)
    out[..., 3] = v[:, i]
    out[..., 4] = w[:, i]
    return out



def _integrate(plan: _Plan, t, poses, h, substeps, v, w, active, held_controls: bool, sopts, trig=None):
    """``substeps`` classical RK4 steps of length ``h`` from ``t``; returns ``(poses, (cos, sin))``.

    With ``held_controls`` the followers keep ``v, w`` (zero-order hold) and only the reference
    input varies; otherwise the true-state closed loop is re-evaluated at every stage.

    Every stage's heading is ``theta_0 + delta`` with ``|delta| <= h max|w|``, so its cosine and sine
    are ``cos(theta_0)`` and ``sin(theta_0)`` rotated by ``delta`` (Taylor series to ``delta^9``,
    exact to 1e-13 for ``|delta| < 0.5``), and so are those of the new heading, which the caller
    reuses next step: no transcendental call at all in the step instead of eight, which cost ~50x a
    multiplication here. Larger ``delta`` falls back to ``np.cos``.
    """
    ref = plan.ref
    held_ref = plan.held(t)[ref]
    new = poses.copy(order="K")
    if trig is None:
        trig = (np.cos(poses[..., 2]), np.sin(poses[..., 2]))
    c0, s0 = trig
    for s in range(substeps):
        t0 = t + s * h
        th0 = new[..., 2]
        ref_in = {}
        if held_controls:
            for tt in (t0, t0 + h / 2, t0 + h):
                vr, wr = (0.0, 0.0) if held_ref else _reference_inputs(plan, tt)
                ref_in[tt] = (float(np.clip(vr, -plan.v_max[ref], plan.v_max[ref])),
                              float(np.clip(wr, -plan.w_max[ref], plan.w_max[ref])))
            w_follow = np.abs(np.delete(w, ref, axis=1)).max() if w.shape[1] > 1 else 0.0
            small = h * (w_follow + max(abs(x[1]) for x in ref_in.values())) < 0.5
        else:
            small = False  # stage controls unknown in advance: check every stage

        def stage(tt, X, c0=c0, s0=s0, th0=th0, small=small, ref_in=ref_in):
            if held_controls:
                vv, ww = v.copy(), w.copy()
                vv[:, ref], ww[:, ref] = ref_in[tt]
            else:
                vv, ww = _controls(plan, tt, X, active, None, sopts)
            cth, sth = _rotate(c0, s0, X[..., 2] - th0, checked=small)
            out = np.empty_like(X)
            out[..., 0] = vv * cth
            out[..., 1] = vv * sth
            out[..., 2] = ww
            return out

        k1 = stage(t0, new)
        k2 = stage(t0 + h / 2, new + h / 2 * k1)
        k3 = stage(t0 + h / 2, new + h / 2 * k2)
        k4 = stage(t0 + h, new + h * k3)
        new = new + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        c0, s0 = _rotate(c0, s0, new[..., 2] - th0, checked=small)
    return new, (c0, s0)


def _integrate_scipy(plan: _Plan, t, poses, dt, v, w, active, held_controls: bool, sopts, rtol=1e-8,
                     atol=1e-10):
    """One sample with :func:`scipy.integrate.solve_ivp` (RK45), one copy at a time (the loop baseline)."""
    from scipy.integrate import solve_ivp

    ref = plan.ref
    held_ref = plan.held(t)[ref]
    out = poses.copy()
    for n in range(poses.shape[0]):
        def rhs(tt, y, n=n):
            X = y.reshape(1, plan.R, 3)
            if held_controls:
                vv, ww = v[n:n + 1].copy(), w[n:n + 1].copy()
                vr, wr = (0.0, 0.0) if held_ref else _reference_inputs(plan, tt)
                vv[:, ref] = np.clip(vr, -plan.v_max[ref], plan.v_max[ref])
                ww[:, ref] = np.clip(wr, -plan.w_max[ref], plan.w_max[ref])
            else:
                vv, ww = _controls(plan, tt, X, active[n:n + 1], None, sopts)
            return _unicycle(X, vv, ww).ravel()

        sol = solve_ivp(rhs, (t, t + dt), poses[n].ravel(), method="RK45", rtol=rtol, atol=atol)
        out[n] = sol.y[:, -1].reshape(plan.R, 3)
    return out


def _rotate(c0, s0, delta, checked=False):
    """``(cos(theta0 + delta), sin(theta0 + delta))`` from ``cos/sin(theta0)`` for small ``delta``.

    ``checked`` says the caller has already bounded ``|delta| < 0.5``.
    """
    if not checked and not np.all(np.abs(delta) < 0.5):  # also catches NaN: use the library functions
        th = np.arctan2(s0, c0) + delta
        return np.cos(th), np.sin(th)
    d2 = delta * delta
    sin_d = delta * (1.0 - d2 * (1 / 6 - d2 * (1 / 120 - d2 * (1 / 5040 - d2 / 362880))))
    cos_d = 1.0 - d2 * (0.5 - d2 * (1 / 24 - d2 * (1 / 720 - d2 * (1 / 40320 - d2 / 3628800))))
    return c0 * cos_d - s0 * sin_d, s0 * cos_d + c0 * sin_d


def simulate(formation: Formation, options: SimulationOptions | None = None, poses0: np.ndarray | None = None,
             observer: Callable | None = None, disturb: Callable | None = None, references=None,
             reference_index: np.ndarray | None = None, ekf_copies: np.ndarray | None = None) -> SimulationResult:
    """Simulate ``options.n_copies`` copies of ``formation`` together.

    Parameters
    ----------
    formation : Formation
    options : SimulationOptions, optional
    poses0 : ndarray, shape (N, R, 3), optional
        Initial poses per copy (default: the config's, repeated).
    observer : callable, optional
        ``observer(step, t, poses, estimates_or_None, active, v, w)`` after every sample's controls
        ``v, w`` (N, R) are chosen; ``estimates`` are the EKF states (N, P, 5) in ``result.pairs`` order.
    disturb : callable, optional
        ``disturb(step, t, poses)`` may modify the poses in place after each integration step
        (fault injection, e.g. to check that NaN is caught).
    references : sequence of hybrid.formation.Reference, optional
        Reference-robot inputs per copy (numba kernel only): copy ``n`` runs ``references[reference_index[n]]``
        instead of the config's.
    reference_index : ndarray of int, shape (N,), optional
    ekf_copies : ndarray of bool, shape (N,), optional
        With ``options.ekf`` (numba kernel only): the copies that run the EKF loop; the others run the
        true-state loop in the same simulation (as with ``ekf=False``); their filters are not run (nothing
        reads them: their estimates stay the initial ones).

    Returns
    -------
    SimulationResult
    """
    options = options or SimulationOptions()
    plan = _Plan(formation, dict(options.fixed_controllers))
    sup = plan.supervisor
    sopts = options.supervisor
    seed = formation.seed if options.seed is None else int(options.seed)
    rng = np.random.default_rng(seed)
    rate = options.rate or formation.sensors.rate
    dt = 1.0 / rate
    substeps = options.substeps or formation.simulation.substeps
    h = dt / substeps
    duration = formation.simulation.duration if options.duration is None else options.duration
    n_steps = int(round(duration * rate))
    if poses0 is None:
        poses = initial_poses(formation, options.n_copies)
    else:
        poses = np.array(poses0, dtype=float)
    # poses are stored (robot, component, copy) and viewed (copy, robot, component): every poses[:, r, k]
    # the per-robot code reads is contiguous over copies (the values, and so the results, are the same)
    poses = np.ascontiguousarray(poses.transpose(1, 2, 0)).transpose(2, 0, 1)
    N = poses.shape[0]
    R, F, P = plan.R, len(plan.followers), len(plan.pairs)
    sensors = formation.sensors
    obstacles = formation.obstacles
    times = np.arange(n_steps + 1) * dt

    active = np.repeat(sup.initial[None], N, axis=0)
    needed_l = [v for v in sup.variables if v.startswith("l_")]
    # the camera is read only for the (observer, target) pairs some EKF or guard uses; EKF pairs first
    sense = [(j, i) for i, j in plan.pairs]
    guard_pair = {}
    for name in needed_l:
        _, a, b = name.split("_", 2) if name.count("_") == 2 else (None, *_split_pair(name, plan.names))
        key = (plan.index[b], plan.index[a])  # robot b's camera sees robot a
        if key not in sense:
            sense.append(key)
        guard_pair[name] = sense.index(key)
    sense_obs = np.array([o for o, _ in sense], dtype=int)
    sense_tgt = np.array([t_ for _, t_ in sense], dtype=int)
    needed_delta = [v for v in sup.variables if v.startswith("delta_")]
    last_range = np.full((N, len(sense)), np.inf)
    age = np.zeros((N, len(sense)), dtype=np.int64)

    use_ekf = options.ekf and P > 0
    eopts = options.ekf_options
    Q = ekf_mod.process_noise(eopts, dt)
    Rm = ekf_mod.measurement_noise(eopts, sensors.range_noise, sensors.bearing_noise)
    v_prior = 0.5 * (formation.assumptions.V_min + formation.assumptions.V_max)
    # the filter bank is pair-major (filter p * N + n): a pair's estimates are contiguous rows
    d_pair = np.repeat(plan.d[plan.pair_follower], N)
    est_buf = np.empty((4, N * P)) if P else None
    ekf_totals = np.empty(N * P) if P else None
    q_diag = np.diag(Q).copy()
    X_est = P_est = None
    prev_vw = None
    block = options.block_size or _DEFAULT_BLOCK
    threads = max(int(options.threads or 1), 1)
    pool = ThreadPoolExecutor(threads) if threads > 1 else None  # numpy releases the GIL in its loops
    ekf_bank = ThreadedBank(N * P, min(block * max(P, 1), N * max(P, 1)), pool, threads) if use_ekf else None
    held_rk4 = HeldRK4(R, min(block, N), pool, threads) if use_ekf else None
    fast = options.kernel == "numba" and options.integrator == "rk4"
    if not fast and (references is not None or ekf_copies is not None):
        raise ValueError("per-copy references and ekf_copies need SimulationOptions(kernel='numba', integrator='rk4')")
    if fast:
        kern = KernelLoop(plan, sopts, times, substeps, h, N, P, use_ekf, references, reference_index, ekf_copies)
        if not guard_pair:  # without range guards only the EKF reads the camera: the true-state copies skip it
            kern.sensed = kern.use_est.copy()
        poses_st = poses.transpose(1, 2, 0)  # (R, 3, N), contiguous

    rec = options.record
    poses_h = np.empty((n_steps + 1, N, R, 3)) if rec else None
    active_h = np.empty((n_steps + 1, N, F), dtype=np.int16) if rec else None
    controls_h = np.empty((n_steps + 1, N, R, 2)) if rec else None
    est_h = np.empty((n_steps + 1, N, P, 5)) if rec and use_ekf else None
    truth_h = np.empty((n_steps + 1, N, P, 5)) if rec and use_ekf else None

    switches: list[SwitchEvent] = []
    chatter: list[ChatterEvent] = []
    singular: list[SingularityEvent] = []
    counts = {"switches": 0, "chattering": 0, "singularities": 0}
    K = sopts.chatter_switches
    recent = np.full((N, F, K + 1), -np.inf)  # ring buffer of the last K+1 switch times
    ring = np.zeros((N, F), dtype=np.int64)
    chattering_now = np.zeros((N, F), dtype=bool)
    was_singular: dict = {}  # (follower, controller, kind) -> bool (N,) at the previous sample
    frozen = np.zeros(N, dtype=bool)
    frozen_time = np.full(N, np.nan)
    min_clear = np.full((N, R), np.inf)
    trig = None  # (cos, sin) of the headings, carried from step to step
    follower_names = plan.followers

    for k in range(n_steps + 1):
        t = float(times[k])
        # -- sensing ------------------------------------------------------------------------------
        if fast:
            if k % 64 == 0:
                kern.C, kern.S = np.cos(poses_st[:, 2]), np.sin(poses_st[:, 2])
            trig = (kern.C.T, kern.S.T)
            reading = kern.camera(poses_st, rng, sensors, sense_obs, sense_tgt)
        else:
            if trig is None or k % 64 == 0:  # rotated forward between steps; refreshed to bound round-off
                trig = (np.cos(poses[..., 2]), np.sin(poses[..., 2]))
            reading = observe_pairs(poses, plan.d, sensors, rng, sense_obs, sense_tgt, trig)
        if guard_pair:  # the guards' last seen ranges (nothing else reads them)
            age = np.where(reading.detected, 0, age + 1)
            last_range = np.where(reading.detected, reading.range,
                                  np.where(age > sopts.lost_after, np.inf, last_range))
        values = {}
        for name, k_pair in guard_pair.items():
            values[name] = last_range[:, k_pair]
        if obstacles and (options.clearance or needed_delta):
            delta = kern.clearance(poses_st) if fast else _obstacle_clearance(obstacles, poses, plan.d, trig)
            if options.clearance and frozen.any():
                min_clear = np.minimum(min_clear, np.where(frozen[:, None], np.inf, delta))
            elif options.clearance:
                np.minimum(min_clear, delta, out=min_clear)
            if needed_delta:
                delta_meas = delta + sensors.range_noise * rng.standard_normal(delta.shape)
                for name in needed_delta:
                    values[name] = delta_meas[:, plan.index[name[len("delta_"):]]]
        elif not obstacles:
            for name in needed_delta:
                values[name] = np.full(N, np.inf)

        # -- estimation ---------------------------------------------------------------------------
        est_out = None
        x_est = None
        if use_ekf:
            if X_est is None or not fast:  # the kernel reads the camera arrays themselves
                z_r = reading.range[:, :P].T.ravel()  # the first P sensed pairs are the EKF pairs, in order
                z_b = reading.bearing[:, :P].T.ravel()
                valid = reading.detected[:, :P].T.ravel()
            if X_est is None:
                x0, P0 = ekf_mod.initial_state(np.stack([z_r, z_b], axis=-1), valid, v_prior, eopts)
                X_est, P_est = ekf_mod.to_components(x0, P0)
                est_buf[:] = ekf_mod.outputs_from_components(X_est)[:4]
                ekf_totals[:] = np.ones(5) @ X_est + np.ones(15) @ P_est
            elif fast:
                kern.ekf(X_est, P_est, prev_vw, dt, q_diag, reading, Rm, eopts.forward_leader, est_buf, ekf_totals)
            else:
                vj = prev_vw[0][:, plan.pair_follower].T.ravel()
                wj = prev_vw[1][:, plan.pair_follower].T.ravel()
                # in place, = predict, update, forward and outputs_from_components
                ekf_bank.step(X_est, P_est, vj, wj, d_pair, dt, q_diag, z_r, z_b, valid, Rm[0, 0], Rm[1, 1],
                              forward=eopts.forward_leader, outputs=est_buf, totals=ekf_totals)
            if not fast:
                est_out = tuple(a.reshape(P, N) for a in (*est_buf, X_est[3], X_est[4]))
            if rec or observer is not None:
                x_est = X_est.reshape(5, P, N).transpose(2, 1, 0).copy()  # (N, P, 5)

        # -- supervision --------------------------------------------------------------------------
        new_active = sup.select(values, active) if values or any(sup.rules) else active
        new_active[frozen] = active[frozen]
        changed = new_active != active
        if changed.any():
            codes = sup.mode_code(new_active)
            for n, f in zip(*np.nonzero(changed), strict=True):
                counts["switches"] += 1
                if len(switches) < sopts.max_events:
                    switches.append(SwitchEvent(t, int(n), follower_names[f], sup.palettes[f][active[n, f]],
                                                sup.palettes[f][new_active[n, f]], sup.mode_names[codes[n]]))
            cn, cf = np.nonzero(changed)
            recent[cn, cf, ring[cn, cf]] = t
            ring[cn, cf] = (ring[cn, cf] + 1) % (K + 1)
            oldest = recent[cn, cf, ring[cn, cf]]  # after advancing, the slot holds the oldest time
            burst = (t - oldest) <= sopts.chatter_window
            for n, f, b in zip(cn, cf, burst, strict=True):
                if b and not chattering_now[n, f]:
                    counts["chattering"] += 1
                    if len(chatter) < sopts.max_events:
                        chatter.append(ChatterEvent(t, int(n), follower_names[f], K + 1, sopts.chatter_window))
                chattering_now[n, f] = b
        active = new_active

        # -- control ------------------------------------------------------------------------------
        report: list = []
        if fast:  # the sample's controls, and the integration to the next sample, in one kernel call
            v, w, new_st, new_trig, kernel_totals = kern.step(k, poses_st, active, X_est, est_buf, report)
        else:
            v, w = _controls(plan, t, poses, active, est_out, sopts, report)
        is_singular: dict = {}
        for f, cname, kind, det, mask in report:
            thr = sopts.min_separation if kind == "l" else sopts.singular_threshold
            hit = mask & (np.abs(det) < thr) & ~frozen
            is_singular[(f, cname, kind)] = hit
            before = was_singular.get((f, cname, kind))
            entering = hit if before is None else hit & ~before  # report entries, not every sample
            for n in np.flatnonzero(entering):
                counts["singularities"] += 1
                if len(singular) < sopts.max_events:
                    singular.append(SingularityEvent(t, int(n), follower_names[f], cname, kind, float(det[n])))
        was_singular = is_singular
        if observer is not None:
            observer(k, t, poses, x_est if use_ekf else None, active, v, w)
        if rec:
            poses_h[k] = poses
            active_h[k] = active
            controls_h[k, :, :, 0] = v
            controls_h[k, :, :, 1] = w
            if use_ekf:
                est_h[k] = x_est
                truth_h[k] = _pair_truth(plan, poses, v, w)
        if k == n_steps:
            break

        # -- integration --------------------------------------------------------------------------
        if fast:
            new = new_st.transpose(2, 0, 1)
        elif options.integrator == "solve_ivp":
            new = _integrate_scipy(plan, t, poses, dt, v, w, active, use_ekf, sopts)
            new_trig = None
        else:
            if use_ekf:
                new, new_trig = held_rk4(plan, t, poses, h, substeps, v, w, trig)
            else:
                new, new_trig = _integrate(plan, t, poses, h, substeps, v, w, active, use_ekf, sopts, trig)
        if disturb is not None:
            disturb(k, t + dt, new)
        # NaN/inf never propagates: freeze the copy at its last finite state and flag it
        # a sum is NaN/inf when any term is; matrix-vector sums are far cheaper than isfinite per entry
        total = kernel_totals if fast and disturb is None else new.sum(axis=(1, 2)) + v.sum(axis=1) + w.sum(axis=1)
        if use_ekf:
            total = total + ekf_totals.reshape(P, N).sum(axis=0)
        bad = ~np.isfinite(total)
        newly = bad & ~frozen
        frozen_time[newly] = t + dt
        frozen |= bad
        any_frozen = bool(frozen.any())
        poses = np.where(frozen[:, None, None], poses, new) if any_frozen else new
        if fast:
            poses_st = np.ascontiguousarray(poses.transpose(1, 2, 0))
            poses = poses_st.transpose(2, 0, 1)
            kern.C, kern.S = new_trig
            if any_frozen:
                kern.C = np.where(frozen[None, :], trig[0].T, kern.C)
                kern.S = np.where(frozen[None, :], trig[1].T, kern.S)
        elif new_trig is None:
            trig = None
        elif any_frozen:  # frozen copies keep the headings they hold, the others move on
            trig = tuple(np.where(frozen[:, None], old, new_) for old, new_ in zip(trig, new_trig, strict=True))
        else:
            trig = new_trig
        prev_vw = (np.where(frozen[:, None], 0.0, v), np.where(frozen[:, None], 0.0, w)) if any_frozen else (v, w)
        if use_ekf and any_frozen:
            X_est = np.where(np.isfinite(X_est), X_est, 0.0)
            P_est = np.where(np.isfinite(P_est), P_est, 0.0)

    if pool is not None:
        pool.shutdown()
    return SimulationResult(
        formation=formation.name, robots=tuple(plan.names), followers=tuple(plan.followers),
        palettes=sup.palettes, pairs=tuple((plan.names[i], plan.names[j]) for i, j in plan.pairs),
        mode_names=sup.mode_names, times=times, final_poses=np.ascontiguousarray(poses), final_active=active,
        poses=poses_h, active=active_h, mode_index=None if not rec else sup.mode_code(
            active_h.reshape(-1, F).astype(np.int64)).reshape(n_steps + 1, N),
        controls=controls_h, estimates=est_h, truth=truth_h, switches=tuple(switches),
        chattering=tuple(chatter), singularities=tuple(singular), event_counts=dict(counts),
        nonfinite=frozen, nonfinite_time=frozen_time, min_clearance=min_clear, seed=seed, dt=dt,
        substeps=substeps, ekf=use_ekf, n_copies=N, versions=versions(),
    )


def _split_pair(name: str, robot_names) -> tuple[str, str]:
    """Split ``l_<a>_<b>`` when robot names themselves contain underscores."""
    body = name[2:]
    for a in robot_names:
        if body.startswith(a + "_") and body[len(a) + 1:] in robot_names:
            return a, body[len(a) + 1:]
    raise KeyError(name)
