"""Monte Carlo runs of each controller from sampled initial states (ideal state and EKF in the loop).

For every SBC and SSC controller of a formation the engine samples initial *relative* states of the
controlled robot (SBC: ``(l, psi, e_theta)``; SSC: ``(l_ik, l_jk, e_theta)``, with
``e_theta = theta_leader - theta_follower`` of the first leader) uniformly inside a region and inside
a box around it, places the leader(s), simulates the follower under that controller (no switching),
once with the true state and once with the EKF in the loop, and scores each run (stayed in the region,
reached the goal, EKF errors; :mod:`sim.montecarlo_report` turns the scores into statistics and
soundness alarms).

Regions are data (:class:`sim.regions.SampleRegion`: a box, a sublevel set); where certified ones come
from is the cross-check layer's business (:mod:`verify.crosscheck`), which also drives the campaign.
A :class:`ControllerSetup` makes the runs check a certificate under its own assumptions: the
leaders start at states drawn in their certified goals (the cascade assumption), the reference
robot's inputs are drawn inside the assumed bounds (:class:`ReferenceInputs`: piecewise constant, or
the config's own inputs when inside them), and "reached the goal" means every sample of the last
``settle_window`` seconds lies in the certified goal. Without a setup the leaders sit at their
desired places, the config's inputs drive the reference, and the goal is the outputs within
``tol_l`` / ``tol_psi`` (averaged over that window).

Work is cut into chunks: :func:`montecarlo_chunk` simulates ``chunk.size`` runs together (every input
profile and both loops in one batched simulation) drawing from ``chunk.rng()``. Any object with the
:class:`ChunkSpec` fields does: :func:`verify.crosscheck.montecarlo.run_montecarlo` passes the chunks of
:func:`verify.campaign.run_campaign` (chunk ``c`` of the ``k``-th controller draws from
``Generator(PCG64(SeedSequence(seed, spawn_key=(k, c))))``), so results are identical whatever the
executor, a run is reproduced from ``(seed, controller, chunk, index)`` alone (:func:`reproduce_alarm`;
alarms also record the initial poses and input profile) and memory is bounded by the chunk size.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import sympy as sp

from hybrid.errors import InputError
from hybrid.formation import Formation, Reference, T

from .batch import SimulationOptions, ekf_pairs, simulate
from .controllers import wrap_angle
from .ekf import EKFOptions
from .kinds import SIM_KINDS, SimKind, sampled_kinds
from .regions import BoxRegion, SampleRegion
from .robust_check import RobustClaim, RobustRecorder, RobustRuns
from .supervisor import SupervisorOptions

__all__ = ["MonteCarloOptions", "ReferenceInputs", "ControllerSetup", "ChunkSpec", "ChunkPayload", "ChunkSimulation",
           "ChunkRuns", "montecarlo_chunk", "auto_chunk_size", "sampled_kind", "state_names",
           "equilibrium_heading_range", "default_region", "validity_box", "outer_region", "montecarlo_controllers",
           "place_initial_states", "relative_state", "with_reference", "reproduce_alarm", "warm_up"]


def sampled_kind(controller) -> SimKind:
    """The simulator facet of ``controller``'s kind, which must have a Monte Carlo region.

    Raises
    ------
    InputError
        If the kind has none (SDoC, AutonNavig).
    """
    kind = SIM_KINDS.get(controller.kind)
    if kind is None or not kind.samples:
        raise InputError(f"controller '{controller.name}' ({controller.kind}) has no Monte Carlo region "
                         f"({'/'.join(sampled_kinds())} only)")
    return kind


def state_names(controller) -> tuple[str, ...]:
    """Names of the relative-state coordinates sampled for ``controller``."""
    return sampled_kind(controller).state_names(controller)


def equilibrium_heading_range(formation: Formation, controller, duration: float = 20.0) -> tuple[float, float]:
    """Range of ``e_theta`` along the ideal closed loop started at the goal (second half of ``duration``).

    The orientation error is the internal dynamics (14); it settles at zero only on straight lines
    (on the circle of Fig. 8 it settles near 30 deg), so a box about the goal must be centred there.
    """
    goal = np.array([sampled_kind(controller).goal_state(controller)])
    poses0, _ = place_initial_states(formation, controller, goal)
    names = [r.name for r in formation.robots]
    d = formation.robot(controller.robot).d
    e_seen: list[float] = []
    half = int(round(duration * formation.sensors.rate / 2))

    def observer(k, t, poses, est, active, v, w):
        if k >= half:
            e_seen.append(float(relative_state(controller, poses, names, d)[0, 2]))

    opts = SimulationOptions(ekf=False, duration=duration, record=False,
                             fixed_controllers=_fixed_assignment(formation, controller))
    quiet = dataclasses.replace(formation, sensors=dataclasses.replace(formation.sensors, range_noise=0.0,
                                                                       bearing_noise=0.0, dropout=0.0))
    simulate(quiet, opts, poses0=poses0, observer=observer)
    return min(e_seen), max(e_seen)


def default_region(formation: Formation, controller, half_l: float = 0.25,
                   half_angle: float = math.radians(30)) -> BoxRegion:
    """A box about the controller's goal: ``l^d +- half_l``, ``psi^d +- half_angle`` and ``e_theta``
    within ``half_angle`` of its range along the ideal closed loop at the goal
    (:func:`equilibrium_heading_range`)."""
    names = state_names(controller)
    e_range = equilibrium_heading_range(formation, controller)
    lo, hi = sampled_kind(controller).default_bounds(controller, e_range, half_l, half_angle)
    return BoxRegion(names, lo, hi, False, "default box")


@dataclass(frozen=True)
class MonteCarloOptions:
    """How to run the campaign; results record all of it.

    ``n_runs`` initial states per controller (half inside the region, half in the outer box), each
    simulated with the true state and with the EKF. The outer box is ``outer_factor`` times as wide as
    the region (``outer="scaled"``) or the controller's whole validity box (``outer="validity"``: the
    leaders within ``r2``, any bearing and heading error), where the empirical basin's volume, and so
    the conservatism ratio empirical / certified, is not capped by the box.
    """

    n_runs: int = 1000
    seed: int = 0
    duration: float = 20.0
    chunk_size: int | None = None  # runs per chunk; None: auto_chunk_size(n_runs) (results depend on it)
    outer_factor: float = 2.0
    outer: str = "scaled"  # "scaled" (outer_factor x the region) or "validity" (see validity_box)
    tol_l: float = 0.05
    tol_psi: float = math.radians(5.0)
    settle_window: float = 1.0  # goal/estimate errors are averaged over the last seconds
    ekf_tol_v: float = 0.1
    ekf_tol_w: float = 0.15
    ekf_tol_heading: float = math.radians(10.0)
    max_alarms: int = 100
    #: EKF runs against a sampled-loop claim (:mod:`sim.robust_check`): the latest time [s] from which the
    #: assumptions must hold for the run to be checked (the EKF's warm-up; later runs count as violations)
    robust_warmup: float = 10.0
    plot_samples: int = 5000
    controllers: tuple[str, ...] = ()  # empty: every SBC and SSC
    progress: bool = True
    supervisor: SupervisorOptions = field(default_factory=SupervisorOptions)
    ekf_options: EKFOptions = field(default_factory=EKFOptions)


def auto_chunk_size(n_runs: int) -> int:
    """Runs per chunk when none is given: about an eighth of the runs, between 32 and 1000.

    Eight chunks per controller keep every worker of a small pool busy from a few hundred runs on, and
    1000 runs (2000 simulated copies, true state and EKF) amortise the simulator's per-sample cost. It
    depends on ``n_runs`` only, never on the executor, so results are the same on every executor.
    """
    return int(min(1000, max(32, math.ceil(n_runs / 8))))


@dataclass(frozen=True)
class ReferenceInputs:
    """How the reference robot's inputs are drawn: ``v in [v_min, v_max]``, ``|w| <= w_max``.

    Each chunk's runs are cut into ``profiles_per_chunk`` consecutive groups, each simulated under
    its own input profile: piecewise constant, ``segment`` seconds per piece, ``v`` and ``w`` uniform
    in the bounds. With ``include_config`` the first group of every chunk runs the config's own
    ``v(t), w(t)`` instead, when it stays inside the bounds over the horizon.

    Attributes
    ----------
    v_min, v_max : float
        Bounds on the reference speed [m/s].
    w_max : float
        Bound on the reference turn rate [rad/s].
    segment : float
        Length of a constant piece [s].
    profiles_per_chunk : int
        Input profiles (groups of runs) per chunk.
    include_config : bool
        Use the config's own inputs for the first group (if inside the bounds).
    """

    v_min: float
    v_max: float
    w_max: float
    segment: float = 5.0
    profiles_per_chunk: int = 4
    include_config: bool = True


@dataclass(frozen=True)
class ControllerSetup:
    """What a certified campaign adds to a controller's region (see :mod:`sim.certified_regions`).

    Attributes
    ----------
    goal : BoxRegion or None
        The certified goal in the controller's coordinates. When given, an ideal run *reaches the goal*
        when every sample of the last ``settle_window`` seconds lies in it (otherwise: outputs within
        the options' tolerances, averaged over that window).
    leader_goals : tuple of (str, BoxRegion)
        ``(controller, goal)`` for each (transitive) leader that is itself a follower, leaders first:
        the leader is placed at a state drawn uniformly in the goal of the controller it runs in the
        desired mode (the cascade assumption of the certificates).
    reference : ReferenceInputs or None
        Draw the reference robot's inputs inside these bounds (None: the config's inputs).
    robust : RobustClaim or None
        The controller's sampled-loop certificate: every EKF run is checked against it
        (:mod:`sim.robust_check`); None when there is none.
    robust_note : str
        Why there is no ``robust`` claim (reported beside the EKF runs).
    """

    goal: BoxRegion | None = None
    leader_goals: tuple[tuple[str, BoxRegion], ...] = ()
    reference: ReferenceInputs | None = None
    robust: RobustClaim | None = None
    robust_note: str = ""


def _shape_poses(formation: Formation) -> np.ndarray:
    """Poses with every robot at its desired place (desired mode, straight-line steady state)."""
    ref = formation.robot(formation.reference.robot)
    shape = formation.desired_shape()
    c, s = math.cos(ref.theta), math.sin(ref.theta)
    poses = []
    for r in formation.robots:
        if r.name in shape:
            x, y = shape[r.name]
            poses.append([ref.x + c * x - s * y, ref.y + s * x + c * y, ref.theta])
        else:
            poses.append([r.x, r.y, r.theta])
    return np.array(poses)


def place_initial_states(formation: Formation, controller, states: np.ndarray,
                         base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Initial poses (n, R, 3) realising relative states (n, 3) of ``controller``'s robot.

    ``base`` (n, R, 3) gives the other robots' poses (default: every robot at its desired place).
    Returns ``(poses, valid)``; ``valid`` is False where an SSC state violates the triangle inequality.
    """
    names = [r.name for r in formation.robots]
    j = names.index(controller.robot)
    d = formation.robot(controller.robot).d
    n = len(states)
    poses = np.repeat(_shape_poses(formation)[None], n, axis=0) if base is None else np.array(base, dtype=float)
    valid = np.ones(n, dtype=bool)
    th_j, px, py = sampled_kind(controller).place(controller, poses, states, names, j, d, valid)
    poses[:, j, 0] = px - d * np.cos(th_j)
    poses[:, j, 1] = py - d * np.sin(th_j)
    poses[:, j, 2] = th_j
    return poses, valid


def relative_state(controller, poses: np.ndarray, names: Sequence[str], d: float) -> np.ndarray:
    """The sampled coordinates of ``controller``'s robot from poses (..., R, 3), shape (..., 3)."""
    return sampled_kind(controller).relative_state(controller, poses, names, names.index(controller.robot), d)


def _unwrap_near(x: np.ndarray, region_center: np.ndarray, angular: Sequence[bool]) -> np.ndarray:
    """Put angular coordinates on the branch nearest the region's centre (psi^d = 180 deg vs -180)."""
    x = x.copy()
    for k, is_angle in enumerate(angular):
        if is_angle:
            x[..., k] = region_center[k] + wrap_angle(x[..., k] - region_center[k])
    return x


def _fixed_assignment(formation: Formation, controller) -> tuple[tuple[str, str], ...]:
    desired = formation.mode(formation.desired_mode)
    out = []
    for robot, cname in desired.assignment:
        out.append((robot, controller.name if robot == controller.robot else cname))
    return tuple(out)


def _goal(controller, opts: MonteCarloOptions):
    return sampled_kind(controller).goal_test(controller, opts.tol_l, opts.tol_psi)


def _tolerant_goal(goal: BoxRegion, opts: MonteCarloOptions) -> BoxRegion:
    """The certified goal widened to the campaign's tolerances (the EKF cannot beat sensor noise)."""
    lo, hi = goal.bounding_box()
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    for k, name in enumerate(goal.names):
        if name == "e_theta":
            half[k] += opts.tol_psi
        else:
            half[k] = max(half[k], opts.tol_psi if name == "psi" else opts.tol_l)
    return BoxRegion(goal.names, tuple(mid - half), tuple(mid + half), False, f"tolerant {goal.source}")


def _config_inputs_inside(formation: Formation, ref: ReferenceInputs, duration: float) -> bool:
    v_fn, w_fn = formation.reference.numeric()
    ts = np.linspace(0.0, duration, max(int(duration * 100), 2))
    v = np.broadcast_to(np.asarray(v_fn(ts), dtype=float), ts.shape)
    w = np.broadcast_to(np.asarray(w_fn(ts), dtype=float), ts.shape)
    eps = 1e-9
    return bool(np.all(v >= ref.v_min - eps) and np.all(v <= ref.v_max + eps) and np.all(np.abs(w) <= ref.w_max + eps))


def _draw_profiles(rng: np.random.Generator, ref: ReferenceInputs, config_ok: bool, duration: float) -> list:
    """Input profiles of one chunk: ``"config"`` or a list of ``(until, v, w)`` pieces (last until = None)."""
    pieces = max(1, math.ceil(duration / ref.segment))
    out: list = []
    for k in range(ref.profiles_per_chunk):
        if k == 0 and ref.include_config and config_ok:
            out.append("config")
            continue
        v = ref.v_min + (ref.v_max - ref.v_min) * rng.random(pieces)
        w = ref.w_max * (2 * rng.random(pieces) - 1)
        out.append([((m + 1) * ref.segment if m < pieces - 1 else None, float(v[m]), float(w[m]))
                    for m in range(pieces)])
    return out


def with_reference(formation: Formation, profile) -> Formation:
    """``formation`` with the reference inputs of ``profile`` (``"config"`` or pieces ``(until, v, w)``)."""
    if profile == "config" or profile is None:
        return formation

    def piecewise(col):
        return sp.Piecewise(*[(sp.Float(p[col]), sp.true if p[0] is None else sp.StrictLessThan(T, sp.Float(p[0])))
                              for p in profile])

    ref = Reference(formation.reference.robot, piecewise(1), piecewise(2), "piecewise")
    return dataclasses.replace(formation, reference=ref)


def _place_with_leaders(formation: Formation, controller, states: np.ndarray,
                        leader_states: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Leaders at their drawn goal states (leaders first), then the follower at ``states``."""
    base = None
    valid = np.ones(len(states), dtype=bool)
    for cname, ls in leader_states.items():
        base, ok = place_initial_states(formation, formation.controller(cname), ls, base)
        valid &= ok
    poses, ok = place_initial_states(formation, controller, states, base)
    return poses, valid & ok


def _simulate_chunk(formation, controller, poses0, references, group, region, goal, goal_box,
                    opts: MonteCarloOptions, sim_seed: int, robust: RobustClaim | None = None) -> ChunkSimulation:
    """Simulate a chunk's runs once with the true state and once with the EKF, all input profiles together.

    One batched simulation of ``2 n`` copies: copy ``k < n`` is run ``k`` in the true-state loop, copy
    ``n + k`` the same run with the EKF in the loop (``ekf_copies``); copy ``k`` drives the reference with
    ``references[group[k]]``. The scores are vectorised over all copies and over batches of samples.
    """
    names = [r.name for r in formation.robots]
    d = formation.robot(controller.robot).d
    n = len(poses0)
    m = 2 * n
    lo, hi = region.bounding_box()
    center = (lo + hi) / 2
    angular = [nm in ("psi", "e_theta") for nm in region.names]
    stayed = np.ones(m, dtype=bool)
    in_goal = np.ones(m, dtype=bool)
    saturated = np.zeros(m, dtype=bool)  # the follower's command reached its v_max / w_max at some sample
    rob = formation.robot(controller.robot)
    v_lim = np.inf if rob.v_max is None else rob.v_max
    w_lim = np.inf if rob.w_max is None else rob.w_max
    rate = formation.sensors.rate
    n_steps = int(round(opts.duration * rate))
    window_start = n_steps - max(int(round(opts.settle_window * rate)), 1)
    acc_state = np.zeros((m, 3))
    acc_err = np.zeros((n, 3))  # |v|, |w|, |heading| errors of the EKF copies' first pair
    count = [0]
    first_leader = names.index(controller.leaders[0])
    j = names.index(controller.robot)
    # which EKF pair is (first leader -> robot): the simulator's pair order is palette-driven
    pair = ekf_pairs(formation).index((first_leader, j))
    recorder = None
    if robust is not None:
        robust_pair = ekf_pairs(formation).index((names.index(robust.leader), j))
        recorder = RobustRecorder(robust, names, controller.robot, d, robust_pair, n_steps, n, angular)

    # the scores are taken on batches of samples: the poses and the follower's inputs of up to `batch` samples
    # are buffered and scored with one numpy call per quantity (per-sample calls on 2 n copies cost more in
    # dispatch than in arithmetic); the settle window's sums are still added sample by sample, in order
    batch = 32
    buf_poses = np.empty((len(names), 3, batch, m)).transpose(2, 3, 0, 1)  # each coordinate's block contiguous
    buf_vw = np.empty((2, batch, m))
    buf_k: list[int] = []
    window: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def score():
        b = len(buf_k)
        x = _unwrap_near(relative_state(controller, buf_poses[:b], names, d), center, angular)  # (b, m, 3)
        stayed[:] &= region.contains(x.reshape(b * m, 3)).reshape(b, m).all(axis=0)
        saturated[:] |= ((np.abs(buf_vw[0, :b]) >= v_lim) | (np.abs(buf_vw[1, :b]) >= w_lim)).any(axis=0)
        for r, k in enumerate(buf_k):
            if k < window_start:
                continue
            acc_state[:] += x[r]
            count[0] += 1
            if goal_box is not None:
                in_goal[:] &= goal_box.contains(x[r])
            est_k, v_lead, w_lead = window.pop(k)
            th = buf_poses[r, n:, first_leader, 2] - buf_poses[r, n:, j, 2]
            acc_err[:, 0] += np.abs(est_k[:, 3] - v_lead)
            acc_err[:, 1] += np.abs(est_k[:, 4] - w_lead)
            acc_err[:, 2] += np.abs(wrap_angle(est_k[:, 2] - th))
        buf_k.clear()

    def observer(k, t, poses, est, active, v, w):
        if recorder is not None:
            recorder.observe(k, poses, est, v, w, relative_state(controller, poses[n:], names, d))
        r = len(buf_k)
        buf_poses[r] = poses
        buf_vw[0, r], buf_vw[1, r] = v[:, j], w[:, j]
        buf_k.append(k)
        if k >= window_start:  # the EKF copies' estimates of the first leader, against its applied inputs
            window[k] = (est[n:, pair].copy(), v[n:, first_leader].copy(), w[n:, first_leader].copy())
        if len(buf_k) == batch or k == n_steps:
            score()

    sim_opts = SimulationOptions(n_copies=m, seed=sim_seed, ekf=True, duration=opts.duration, record=False,
                                 fixed_controllers=_fixed_assignment(formation, controller),
                                 supervisor=opts.supervisor, ekf_options=opts.ekf_options, clearance=False)
    res = simulate(formation, sim_opts, poses0=np.concatenate([poses0, poses0]), observer=observer,
                   references=references, reference_index=np.concatenate([group, group]),
                   ekf_copies=np.arange(m) >= n)
    final = acc_state / max(count[0], 1)
    nf = res.nonfinite
    if goal_box is None:
        reached_i, reached_e = goal(final[:n]), goal(final[n:])
    else:
        reached_i = in_goal[:n] & (count[0] > 0)
        reached_e = _tolerant_goal(goal_box, opts).contains(final[n:])
    robust_runs = None
    if recorder is not None:
        robust_runs = recorder.finish(1.0 / rate, int(round(opts.robust_warmup * rate)), window_start,
                                      nf[n:])
    return ChunkSimulation(stayed_ideal=stayed[:n] & ~nf[:n], reached_ideal=reached_i & ~nf[:n],
                           final_ideal=final[:n], saturated_ideal=saturated[:n], stayed_ekf=stayed[n:] & ~nf[n:],
                           reached_ekf=reached_e & ~nf[n:], errors_ekf=acc_err / max(count[0], 1),
                           nonfinite=nf[:n] | nf[n:], final_ekf=final[n:], saturated_ekf=saturated[n:],
                           robust=robust_runs)


@dataclass(frozen=True)
class ChunkSimulation:
    """What the two loops of a chunk's runs did, one entry per run (arrays of length ``chunk.size``).

    Attributes
    ----------
    stayed_ideal, reached_ideal : ndarray of bool
        The true-state run never left the region / reached the goal (False when it became non-finite).
    final_ideal : ndarray, shape (n, 3)
        The true-state run's relative state averaged over the settle window.
    saturated_ideal : ndarray of bool
        The true-state run's command reached the robot's ``v_max`` / ``w_max`` at some sample.
    stayed_ekf, reached_ekf : ndarray of bool
        The same for the run with the EKF in the loop (goal widened by the tolerances).
    errors_ekf : ndarray, shape (n, 3)
        Mean ``|v|``, ``|w|`` and heading errors of the first leader's estimate over the settle window.
    nonfinite : ndarray of bool
        Either run became non-finite.
    final_ekf : ndarray, shape (n, 3)
        The EKF run's relative state averaged over the settle window.
    saturated_ekf : ndarray of bool
        The EKF run's command reached the robot's ``v_max`` / ``w_max`` at some sample.
    robust : RobustRuns or None
        The EKF runs against the controller's sampled-loop claim (:mod:`sim.robust_check`), when it has one.
    """

    stayed_ideal: np.ndarray
    reached_ideal: np.ndarray
    final_ideal: np.ndarray
    saturated_ideal: np.ndarray
    stayed_ekf: np.ndarray
    reached_ekf: np.ndarray
    errors_ekf: np.ndarray
    nonfinite: np.ndarray
    final_ekf: np.ndarray | None = None
    saturated_ekf: np.ndarray | None = None
    robust: RobustRuns | None = None


class ChunkSpec(Protocol):
    """A chunk of a campaign: runs ``start .. start + size - 1``, drawing from ``rng()``
    (:class:`verify.campaign.Chunk` is one)."""

    index: int
    start: int
    size: int

    def rng(self) -> np.random.Generator: ...


@dataclass(frozen=True)
class ChunkPayload:
    """Everything one controller's chunks need (picklable: shipped to worker processes)."""

    formation: Formation
    controller: str
    region: SampleRegion
    outer: BoxRegion
    setup: ControllerSetup | None
    options: MonteCarloOptions


@dataclass(frozen=True)
class ChunkRuns:
    """One chunk of one controller's runs: what was drawn and what the simulations did.

    Attributes
    ----------
    index, start : int
        The chunk's index and its first run's number.
    states : ndarray, shape (n, 3)
        Initial relative states: the first ``n // 2`` drawn in the region, the others in the outer box.
    inside, valid, from_outer : ndarray of bool
        The state lies in the region / has a geometric realisation / was drawn in the outer box.
    poses0 : ndarray, shape (n, R, 3)
        Initial poses of every robot.
    group : ndarray of int
        Each run's input profile (index into ``profiles``).
    profiles : tuple
        Input profiles: ``"config"``, a list of pieces ``(until, v, w)`` or None (the config's inputs).
    sim_seed : int
        Seed of the chunk's simulation (sensor noise).
    leader_states : tuple of (str, ndarray)
        Per leader controller, the states its robot started at (drawn in its certified goal).
    simulation : ChunkSimulation
        Both loops' outcomes.
    """

    index: int
    start: int
    states: np.ndarray
    inside: np.ndarray
    valid: np.ndarray
    from_outer: np.ndarray
    poses0: np.ndarray
    group: np.ndarray
    profiles: tuple
    sim_seed: int
    leader_states: tuple[tuple[str, np.ndarray], ...]
    simulation: ChunkSimulation


def montecarlo_chunk(chunk: ChunkSpec, payload: ChunkPayload) -> ChunkRuns:
    """One chunk of one controller's runs (a :func:`verify.campaign.run_campaign` task).

    Draws ``chunk.size // 2`` initial states in the region and the others in the outer box, the leaders'
    states in their goals and the reference input profiles from ``chunk.rng()``, then simulates them all.
    """
    formation, opts, region, setup = payload.formation, payload.options, payload.region, payload.setup
    ctrl = formation.controller(payload.controller)
    rng = chunk.rng()
    size = chunk.size
    n_in = size // 2
    states = np.concatenate([region.sample(rng, n_in), payload.outer.sample(rng, size - n_in)])
    inside = region.contains(states)
    sim_seed = int(rng.integers(2 ** 62))
    leader_states = {}
    profiles: list = [None]
    if setup is not None:
        leader_states = {cname: goal.sample(rng, size) for cname, goal in setup.leader_goals}
        if setup.reference is not None:
            config_ok = _config_inputs_inside(formation, setup.reference, opts.duration)
            profiles = _draw_profiles(rng, setup.reference, config_ok, opts.duration)
    poses0, valid = _place_with_leaders(formation, ctrl, states, leader_states)
    group = np.arange(size) * len(profiles) // max(size, 1)
    goal_fn = _goal(ctrl, opts)
    goal_box = setup.goal if setup is not None else None
    references = [with_reference(formation, profile).reference for profile in profiles]
    simulation = _simulate_chunk(formation, ctrl, poses0, references, group, region, goal_fn, goal_box, opts,
                                 sim_seed, setup.robust if setup is not None else None)
    return ChunkRuns(index=chunk.index, start=chunk.start, states=states, inside=inside, valid=valid,
                     from_outer=np.arange(size) >= n_in, poses0=poses0, group=group, profiles=tuple(profiles),
                     sim_seed=sim_seed, leader_states=tuple(leader_states.items()), simulation=simulation)


def warm_up(formation: Formation) -> None:
    """Load this process's compiled simulator code the way a chunk uses it (two copies, one with the EKF, for
    two samples): a campaign's worker processes run it while the campaign is being prepared
    (:meth:`verify.campaign.Executor.warm`)."""
    opts = SimulationOptions(n_copies=2, duration=2 / formation.sensors.rate, record=False,
                             fixed_controllers=formation.mode(formation.desired_mode).assignment)
    simulate(formation, opts, references=[formation.reference], reference_index=np.zeros(2, dtype=np.int64),
             ekf_copies=np.array([False, True]))


def reproduce_alarm(formation: Formation, alarm: dict, duration: float | None = None):
    """Re-simulate one alarm's run (true state, recorded) from what the alarm records.

    Uses the alarm's ``initial_poses`` (all robots, leaders in their goals) and ``reference`` input
    profile when present, else places the follower from ``initial_state`` with the others at their
    desired places. Ideal runs of a fixed controller do not depend on the random stream (noise only
    enters the guards, which a fixed controller ignores), so this reproduces the campaign's run exactly.
    """
    ctrl = formation.controller(alarm["controller"])
    if alarm.get("initial_poses") is not None:
        poses0 = np.array([alarm["initial_poses"][r.name] for r in formation.robots], dtype=float)[None]
    else:
        state = np.array([[alarm["initial_state"][n] for n in state_names(ctrl)]])
        poses0, _ = place_initial_states(formation, ctrl, state)
    profile = alarm.get("reference")
    if isinstance(profile, list):
        profile = [tuple(p) for p in profile]
    duration = alarm.get("duration", 20.0) if duration is None else duration
    opts = SimulationOptions(ekf=False, duration=duration, fixed_controllers=_fixed_assignment(formation, ctrl),
                             seed=alarm.get("seed"))
    return simulate(with_reference(formation, profile), opts, poses0=poses0)


def validity_box(formation: Formation, controller) -> BoxRegion:
    """The box of every relative state a controller can run from: leaders seen (``l`` in (d, r2]), any
    bearing (SBC: ``psi`` within pi of ``psi^d``) and any heading error (``|e_theta| <= pi``).

    Uniform samples in it estimate the volume of the empirical basin without a cap (the conservatism
    ratio of a certified domain is that volume over the domain's).
    """
    lo, hi = sampled_kind(controller).validity_bounds(controller, formation.sensors.r2,
                                                      formation.robot(controller.robot).d)
    return BoxRegion(state_names(controller), lo, hi, False, "validity box")


def outer_region(formation: Formation, controller, region: SampleRegion, opts: MonteCarloOptions) -> BoxRegion:
    """Where the other half of a controller's runs start (``opts.outer``, see :class:`MonteCarloOptions`)."""
    if opts.outer == "validity":
        return validity_box(formation, controller)
    if opts.outer == "scaled":
        lo, hi = region.bounding_box()
        floor = sampled_kind(controller).outer_floor(controller)
        ceiling = [formation.sensors.r2, np.inf, math.pi]
        return BoxRegion(region.names, tuple(lo), tuple(hi)).scaled(opts.outer_factor, floor, ceiling)
    raise InputError(f"outer '{opts.outer}': expected 'scaled' or 'validity'")


def montecarlo_controllers(formation: Formation, opts: MonteCarloOptions,
                           regions: dict[str, SampleRegion] | None = None) -> list:
    """The controllers a campaign runs (every SBC/SSC, or ``opts.controllers``), checking ``regions``' variables.

    Raises
    ------
    InputError
        If a requested controller is not an SBC/SSC controller, or a region's variables are not the
        controller's :func:`state_names`.
    """
    selected = [c for c in formation.controllers if c.kind in sampled_kinds()]
    if opts.controllers:
        known = {c.name for c in selected}
        for name in opts.controllers:
            if name not in known:
                raise InputError(f"controller '{name}': not an {'/'.join(sampled_kinds())} controller of "
                                 f"{formation.name}")
        selected = [c for c in selected if c.name in opts.controllers]
    for name, region in (regions or {}).items():
        ctrl = next((c for c in selected if c.name == name), None)
        if ctrl is not None and tuple(region.names) != state_names(ctrl):
            raise InputError(f"region of '{name}' has variables {list(region.names)}, expected "
                             f"{list(state_names(ctrl))}")
    return selected
