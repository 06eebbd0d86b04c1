"""A Monte Carlo chunk in sim alone (any object with index, start, size and rng() drives it), and the driver."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hybrid.config import load_config
from sim.montecarlo import ChunkPayload, ChunkRuns, MonteCarloOptions, montecarlo_chunk, validity_box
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
