"""A Monte Carlo chunk in sim alone (any object with index, start, size and rng() drives it), and the driver."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hybrid.config import load_config
from sim.batch import SimulationOptions, simulate
from sim.controllers import wrap_angle
from sim.montecarlo import (
    ChunkPayload,
    ChunkRuns,
    MonteCarloOptions,
    montecarlo_chunk,
    relative_state,
    validity_box,
    with_reference,
)
from sim.montecarlo_report import score_controller
from verify.campaign import plan_chunks
from verify.crosscheck.montecarlo import run_montecarlo

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@dataclasses.dataclass(frozen=True)
class _Chunk:
    index: int
    start: int
    size: int
    seed: int

    def rng(self) -> np.random.Generator:
        return np.random.default_rng(self.seed)


def _payload(n_runs: int):
    f = load_config(EXAMPLES / "sbc_experiment.yaml")
    ctrl = f.controller("SB12")
    opts = MonteCarloOptions(n_runs=n_runs, seed=3, duration=2.0, chunk_size=8, outer="validity", progress=False,
                             controllers=("SB12",))
    box = validity_box(f, ctrl)
    return f, ChunkPayload(f, "SB12", box, box, None, opts)


def test_a_chunk_needs_no_campaign_engine_and_is_frozen():
    f, payload = _payload(12)
    runs = montecarlo_chunk(_Chunk(0, 0, 12, seed=5), payload)
    again = montecarlo_chunk(_Chunk(0, 0, 12, seed=5), payload)
    other = montecarlo_chunk(_Chunk(0, 0, 12, seed=6), payload)
    assert isinstance(runs, ChunkRuns) and runs.states.shape == (12, 3) and runs.simulation.reached_ideal.shape == (12,)
    np.testing.assert_array_equal(runs.states, again.states)
    np.testing.assert_array_equal(runs.simulation.final_ideal, again.simulation.final_ideal)
    assert not np.array_equal(runs.states, other.states)
    assert runs.from_outer.sum() == 6 and runs.profiles == (None,) and runs.leader_states == ()
    with pytest.raises(dataclasses.FrozenInstanceError):
        runs.sim_seed = 0  # type: ignore[misc]


def test_the_crosscheck_driver_is_the_chunks_of_the_campaign_scored_in_order():
    f, payload = _payload(16)
    chunks = plan_chunks(16, 8, seed=3, spawn_prefix=(0,))
    by_hand = score_controller(f, payload, 0, [montecarlo_chunk(c, payload) for c in chunks])
    driven = run_montecarlo(f, payload.options, {"SB12": payload.region}).reports[0]
    assert by_hand.runs == driven.runs == 16
    assert by_hand.ideal == driven.ideal and by_hand.ekf == driven.ekf and by_hand.volume_ratio == driven.volume_ratio
    assert by_hand.ideal["inside_runs"] + by_hand.ideal["outer_runs"] + by_hand.invalid == 16


def test_a_chunks_scores_are_its_simulation_scored_sample_by_sample():
    """The chunk scores batches of samples; a plain per-sample observer of the same simulation agrees (the
    61 samples of 2 s are two batches, and the settle window straddles them)."""
    f, payload = _payload(12)
    runs = montecarlo_chunk(_Chunk(0, 0, 12, seed=5), payload)
    ctrl, opts, region = f.controller("SB12"), payload.options, payload.region
    names, d, n = [r.name for r in f.robots], f.robot(ctrl.robot).d, 12
    lo, hi = region.bounding_box()
    center = (lo + hi) / 2
    j, lead = names.index(ctrl.robot), names.index(ctrl.leader)
    rate = f.sensors.rate
    n_steps = int(round(opts.duration * rate))
    window_start = n_steps - int(round(opts.settle_window * rate))
    stayed, saturated = np.ones(2 * n, bool), np.zeros(2 * n, bool)
    acc, err, count = np.zeros((2 * n, 3)), np.zeros((n, 3)), [0]
    rob = f.robot(ctrl.robot)
    v_lim, w_lim = (np.inf if x is None else x for x in (rob.v_max, rob.w_max))

    def observer(k, t, poses, est, active, v, w):
        x = relative_state(ctrl, poses, names, d)
        for a, name in enumerate(region.names):
            if name in ("psi", "e_theta"):
                x[:, a] = center[a] + wrap_angle(x[:, a] - center[a])
        stayed[:] &= region.contains(x)
        saturated[:] |= (np.abs(v[:, j]) >= v_lim) | (np.abs(w[:, j]) >= w_lim)
        if k >= window_start:
            acc[:] += x
            count[0] += 1
            th = poses[n:, lead, 2] - poses[n:, j, 2]
            err[:, 0] += np.abs(est[n:, 0, 3] - v[n:, lead])
            err[:, 1] += np.abs(est[n:, 0, 4] - w[n:, lead])
            err[:, 2] += np.abs(wrap_angle(est[n:, 0, 2] - th))

    fixed = tuple((r, ctrl.name if r == ctrl.robot else c) for r, c in f.mode(f.desired_mode).assignment)
    sim_opts = SimulationOptions(n_copies=2 * n, seed=runs.sim_seed, duration=opts.duration, record=False,
                                 fixed_controllers=fixed, supervisor=opts.supervisor, ekf_options=opts.ekf_options)
    res = simulate(f, sim_opts, poses0=np.concatenate([runs.poses0, runs.poses0]), observer=observer,
                   references=[with_reference(f, p).reference for p in runs.profiles],
                   reference_index=np.concatenate([runs.group, runs.group]), ekf_copies=np.arange(2 * n) >= n)
    got, ok = runs.simulation, ~res.nonfinite
    assert count[0] == n_steps - window_start + 1 and ok.all()
    np.testing.assert_array_equal(got.stayed_ideal, stayed[:n])
    np.testing.assert_array_equal(got.stayed_ekf, stayed[n:])
    np.testing.assert_array_equal(got.saturated_ideal, saturated[:n])
    np.testing.assert_array_equal(got.final_ideal, acc[:n] / count[0])
    np.testing.assert_array_equal(got.final_ekf, acc[n:] / count[0])
    np.testing.assert_array_equal(got.errors_ekf, err / count[0])
    assert got.final_ideal.std(axis=0).min() > 0 and got.errors_ekf.min() > 0  # scores of distinct runs
