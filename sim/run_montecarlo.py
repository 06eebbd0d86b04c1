"""Whole-run Monte Carlo: sample the initial set, run the whole hybrid system, check the run claim's outcome.

Each run starts at a pose drawn uniformly in every robot's initial box (the config's ``initial_set``), runs
the config's own switching rules through the batch simulator (:func:`sim.batch.simulate`), with the ideal
state and with the EKF in the loop, and is checked for what the whole-run claim promises:

* ``reached``: at the end the desired mode runs and every follower is in its controller's certified goal
  (output errors, bearing, orientation error), the SSC followers on the certified side;
* ``side``: each SSC follower's determinant has the certified sign at the end;
* ``separation``: at every sample, every pair of centres is at least ``r_i + r_j + clearance`` apart.

When the run claim is CERTIFIED an ideal run that fails any of these is a soundness alarm (its seed and
initial poses are reported). The goals and the required distances come from the caller (the CLI reads
them from the certificates), so this module does not depend on :mod:`verify`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hybrid.formation import Formation

from .batch import SimulationOptions, simulate
from .kinds import SIM_KINDS

__all__ = ["GoalTarget", "RunMonteCarloOptions", "RunChunkPayload", "RunMonteCarloResult", "sample_initial_set",
           "chunk_generator", "run_chunk", "is_alarm", "combine", "reproduce_run", "goal_checks", "goal_target"]


@dataclass(frozen=True)
class GoalTarget:
    """A follower's certified goal in the desired mode (angles in radians)."""

    robot: str
    controller: str
    kind: str  # the controller's kind ("SBC", "SSC")
    leaders: tuple[str, ...]
    l_d: tuple[float, ...]
    e_l: float
    e_theta: float
    psi_d: float = 0.0
    e_psi: float = math.pi
    side: str | None = None


@dataclass(frozen=True)
class RunMonteCarloOptions:
    """How a whole-run campaign runs.

    ``n_runs`` initial states, campaign ``seed``, simulated seconds (None: the config's), initial states per
    chunk (results depend on it, never on the executor) and whether every initial state is also run with the
    EKF in the loop.
    """

    n_runs: int = 200
    seed: int = 0
    duration: float | None = None
    chunk: int = 250
    ekf: bool = True


@dataclass(frozen=True)
class RunChunkPayload:
    """What every chunk of a whole-run campaign shares (picklable: chunks may run in worker processes)."""

    formation: Formation
    targets: tuple[GoalTarget, ...]
    certified: bool
    options: RunMonteCarloOptions


@dataclass(frozen=True)
class RunMonteCarloResult:
    """Per-run rows (ideal and EKF), their summary, the soundness alarms and how the campaign ran."""

    runs: tuple[dict, ...]
    summary: dict
    alarms: tuple[dict, ...]
    certified: bool
    options: RunMonteCarloOptions = field(default_factory=RunMonteCarloOptions)


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def goal_target(robot: str, ctrl, e_l: float, e_psi: float, e_theta: float) -> GoalTarget | None:
    """``ctrl``'s certified goal (half-widths ``e_l``, ``e_psi``, ``e_theta`` [rad]) as a :class:`GoalTarget`;
    None for a kind without a Monte Carlo region.

    The first coordinates of a kind's sampled state are its separations from its leaders, in order
    (:meth:`sim.kinds.SimKind.goal_state`); a kind with a bearing set point has its bearing checked too.
    """
    kind = SIM_KINDS.get(ctrl.kind)
    if kind is None or not kind.samples:
        return None
    l_d = tuple(kind.goal_state(ctrl)[: len(ctrl.leaders)])
    bearings = kind.bearing_set_points(ctrl)
    bearing = (bearings[0], e_psi) if bearings else (0.0, math.pi)
    return GoalTarget(robot, ctrl.name, ctrl.kind, tuple(ctrl.leaders), l_d, e_l, e_theta, *bearing,
                      side=getattr(ctrl, "side", None))


def sample_initial_set(formation: Formation, n: int, rng: np.random.Generator) -> np.ndarray:
    """``(n, R, 3)`` poses drawn uniformly in every robot's initial box (world frame)."""
    out = np.empty((n, len(formation.robots), 3))
    for i, r in enumerate(formation.robots):
        centre = np.array([r.x, r.y, r.theta])
        half = np.array(r.initial_set)
        out[:, i, :] = centre + half * rng.uniform(-1.0, 1.0, size=(n, 3))
    return out


def goal_checks(formation: Formation, poses: np.ndarray, targets: tuple[GoalTarget, ...]) -> tuple[np.ndarray, ...]:
    """``(in_goal, side_ok)`` per copy for final poses ``(N, R, 3)``."""
    index = {r.name: i for i, r in enumerate(formation.robots)}
    n = poses.shape[0]
    in_goal = np.ones(n, dtype=bool)
    side_ok = np.ones(n, dtype=bool)
    for t in targets:
        k = index[t.robot]
        d = formation.robot(t.robot).d
        px = poses[:, k, 0] + d * np.cos(poses[:, k, 2])
        py = poses[:, k, 1] + d * np.sin(poses[:, k, 2])
        lead = [index[ld] for ld in t.leaders]
        for j, ld in zip(lead, t.l_d, strict=True):
            dist = np.hypot(px - poses[:, j, 0], py - poses[:, j, 1])
            in_goal &= np.abs(dist - ld) <= t.e_l
        e = _wrap(poses[:, lead[0], 2] - poses[:, k, 2])
        in_goal &= np.abs(e) <= t.e_theta
        if t.e_psi < math.pi:  # a bounded bearing (SBC); |wrap(psi - psi_d)| <= pi holds anyway
            j = lead[0]
            psi = np.arctan2(py - poses[:, j, 1], px - poses[:, j, 0]) - poses[:, j, 2]
            in_goal &= np.abs(_wrap(psi - t.psi_d)) <= t.e_psi
        if t.side is not None:
            i, j = lead
            cross = ((poses[:, j, 0] - poses[:, i, 0]) * (py - poses[:, i, 1])
                     - (poses[:, j, 1] - poses[:, i, 1]) * (px - poses[:, i, 0]))
            ok = cross > 0 if t.side == "left" else cross < 0
            side_ok &= ok
            in_goal &= ok
    return in_goal, side_ok


def _required(formation: Formation) -> np.ndarray:
    radii = np.array([r.radius for r in formation.robots])
    return radii[:, None] + radii[None, :] + formation.clearance


def chunk_generator(seed: int, chunk_index: int) -> np.random.Generator:
    """The stream chunk ``chunk_index`` of a campaign with ``seed`` draws from (as ``verify.campaign`` makes it)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(chunk_index,))))


def run_chunk(chunk, payload: RunChunkPayload) -> dict:
    """Simulate one chunk of initial states (ideal, then EKF) and check each run (see the module docstring).

    ``chunk`` is a :class:`verify.campaign.Chunk` (anything with ``rng()``, ``index``, ``start`` and
    ``size``): its stream draws the initial poses, then the simulation seed shared by both variants.
    """
    formation, opts = payload.formation, payload.options
    rng = chunk.rng()
    poses0 = sample_initial_set(formation, chunk.size, rng)
    sim_seed = int(rng.integers(0, 2**31 - 1))
    need = _required(formation)
    iu = np.triu_indices(len(formation.robots), 1)
    desired = formation.mode(formation.desired_mode)
    names = [r.name for r in formation.robots]
    rows = []
    for ekf in (False, True) if opts.ekf else (False,):
        margin = np.full(chunk.size, np.inf)

        def observer(step, t, poses, est, active, v, w, margin=margin):
            dx = poses[:, :, None, 0] - poses[:, None, :, 0]
            dy = poses[:, :, None, 1] - poses[:, None, :, 1]
            slack = np.hypot(dx, dy) - need[None]
            np.minimum(margin, slack[:, iu[0], iu[1]].min(axis=1), out=margin)

        res = simulate(formation, SimulationOptions(n_copies=chunk.size, seed=sim_seed, ekf=ekf,
                                                    duration=opts.duration, record=False), poses0, observer=observer)
        in_goal, side_ok = goal_checks(formation, res.final_poses, payload.targets)
        mode_ok = np.ones(chunk.size, dtype=bool)
        for f, robot in enumerate(res.followers):
            mode_ok &= res.final_active[:, f] == res.palettes[f].index(desired.controller_of(robot))
        reached = in_goal & mode_ok & ~res.nonfinite
        for i in range(chunk.size):
            rows.append({"run": chunk.start + i, "chunk": chunk.index, "index_in_chunk": i, "sim_seed": sim_seed,
                         "ekf": ekf, "reached": bool(reached[i]), "side": bool(side_ok[i]),
                         "separation": bool(margin[i] >= 0), "min_separation_margin": float(margin[i]),
                         "final_mode_desired": bool(mode_ok[i]), "nonfinite": bool(res.nonfinite[i]),
                         "initial_poses": {nm: [float(x) for x in poses0[i, k]] for k, nm in enumerate(names)}})
    return {"rows": rows}


def is_alarm(row: dict, certified: bool) -> bool:
    """A soundness alarm: the run claim is CERTIFIED and an ideal run missed the goal or came too close."""
    return certified and not row["ekf"] and not (row["reached"] and row["separation"])


def combine(chunk_results, payload: RunChunkPayload) -> RunMonteCarloResult:
    """The campaign's result from its chunks' results, in chunk order."""
    runs = [row for r in chunk_results for row in r["rows"]]
    summary = {}
    for ekf in (False, True) if payload.options.ekf else (False,):
        rows = [r for r in runs if r["ekf"] == ekf]
        summary["ekf" if ekf else "ideal"] = {
            "runs": len(rows), "reached": sum(r["reached"] for r in rows), "side": sum(r["side"] for r in rows),
            "separation": sum(r["separation"] for r in rows),
            "min_separation_margin": min((r["min_separation_margin"] for r in rows), default=None)}
    alarms = tuple(r for r in runs if is_alarm(r, payload.certified))
    return RunMonteCarloResult(tuple(runs), summary, alarms, payload.certified, payload.options)


@dataclass(frozen=True)
class _Chunk:
    """A chunk as :mod:`verify.campaign` plans it (this floor does not import the campaign engine)."""

    index: int
    start: int
    size: int
    seed: int

    def rng(self) -> np.random.Generator:
        return chunk_generator(self.seed, self.index)


def reproduce_run(payload: RunChunkPayload, run: int) -> dict:
    """Re-simulate the chunk that ran initial state ``run`` and return that run's rows (ideal, EKF).

    The guards read noisy sensors, so a run depends on its chunk's whole random stream: the chunk is
    re-run as the campaign ran it (same seed, same chunk size), which reproduces every row exactly.
    """
    opts = payload.options
    if not 0 <= run < opts.n_runs:
        raise ValueError(f"run {run} is not in 0..{opts.n_runs - 1}")
    index = run // opts.chunk
    start = index * opts.chunk
    chunk = _Chunk(index, start, min(opts.chunk, opts.n_runs - start), opts.seed)
    return {"rows": [r for r in run_chunk(chunk, payload)["rows"] if r["run"] == run]}
