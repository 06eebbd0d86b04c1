"""Chunk planning and per-chunk random streams of the campaign engine."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from verify.campaign import (
    CampaignInputError,
    DaskExecutor,
    InProcessExecutor,
    ProcessPoolExecutor,
    add_executor_arguments,
    executor_from_args,
    fingerprint,
    make_executor,
    plan_chunks,
    resolve_seed,
)


def test_chunks_cover_every_item_once_in_order():
    chunks = plan_chunks(n_items=103, chunk_size=10, seed=5)
    assert len(chunks) == 11
    assert [c.index for c in chunks] == list(range(11))
    assert [i for c in chunks for i in c.items] == list(range(103))
    assert chunks[-1].size == 3 and chunks[-1].stop == 103
    assert plan_chunks(0, 10, 5) == ()


def test_chunk_stream_is_the_spawned_child_of_the_campaign_seed():
    chunks = plan_chunks(n_items=40, chunk_size=8, seed=2026)
    children = np.random.SeedSequence(2026).spawn(len(chunks))
    for chunk, child in zip(chunks, children, strict=True):
        assert np.array_equal(chunk.seed_sequence().generate_state(8), child.generate_state(8))
    # the stream depends on (seed, index) only, and a fresh generator restarts it
    assert np.array_equal(chunks[3].rng().random(5), chunks[3].rng().random(5))
    assert not np.array_equal(chunks[3].rng().random(5), chunks[4].rng().random(5))
    assert np.array_equal(plan_chunks(80, 8, 2026)[3].rng().random(5), chunks[3].rng().random(5))


def test_a_spawn_prefix_gives_independent_reproducible_streams():
    chunks = plan_chunks(n_items=30, chunk_size=10, seed=11, spawn_prefix=(4,))
    assert [c.spawn_key for c in chunks] == [(4, 0), (4, 1), (4, 2)]
    children = np.random.SeedSequence(11, spawn_key=(4,)).spawn(3)
    for chunk, child in zip(chunks, children, strict=True):
        assert np.array_equal(chunk.seed_sequence().generate_state(4), child.generate_state(4))
    assert not np.array_equal(chunks[0].rng().random(4), plan_chunks(30, 10, 11)[0].rng().random(4))
    with pytest.raises(ValueError):
        plan_chunks(30, 10, 11, spawn_prefix=(-1,))


@pytest.mark.parametrize(("n_items", "chunk_size", "seed"), [(-1, 5, 0), (10, 0, 0), (10, 5, -3), (10, 5, 1.5)])
def test_bad_plans_are_refused(n_items, chunk_size, seed):
    with pytest.raises(ValueError):
        plan_chunks(n_items, chunk_size, seed)


def test_unseeded_campaigns_get_a_recordable_seed():
    assert resolve_seed(np.int64(9)) == 9
    drawn = resolve_seed(None)
    assert isinstance(drawn, int) and drawn >= 0


def test_fingerprint_is_canonical():
    a = {"b": np.arange(3.0), "a": {1, 2, 3}, "c": [1, 2.0]}
    b = {"c": [1, 2.0], "a": {3, 2, 1}, "b": np.arange(3.0)}
    assert fingerprint(a) == fingerprint(b)
    assert fingerprint({"x": 1}) != fingerprint({"x": 1.0})
    assert fingerprint(np.arange(3.0)) != fingerprint(np.arange(3.0).astype(np.float32))


def test_make_executor_follows_the_cli_flags():
    assert isinstance(make_executor(None, None), InProcessExecutor)
    with make_executor(2, None) as pool:  # workers start lazily: nothing to clean up here
        assert isinstance(pool, ProcessPoolExecutor) and pool.workers == 2
    dask = make_executor(None, "tcp://127.0.0.1:1")  # connects lazily
    assert isinstance(dask, DaskExecutor) and "tcp://127.0.0.1:1" in dask.description
    for workers, scheduler in [(2, "tcp://127.0.0.1:1"), (0, None), (-2, None), (None, " ")]:
        with pytest.raises(CampaignInputError):
            make_executor(workers, scheduler)


def test_executor_flags_on_a_parser():
    parser = argparse.ArgumentParser()
    add_executor_arguments(parser)
    with executor_from_args(parser.parse_args(["--workers", "3"])) as executor:
        assert isinstance(executor, ProcessPoolExecutor) and executor.workers == 3
    assert isinstance(executor_from_args(parser.parse_args([])), InProcessExecutor)
    assert parser.parse_args(["--scheduler", "tcp://h:8786"]).scheduler == "tcp://h:8786"


def test_an_unreachable_scheduler_is_a_bad_flag():
    executor = DaskExecutor("tcp://127.0.0.1:9", connect_timeout=1)
    with pytest.raises(CampaignInputError, match="cannot connect"):
        executor.client  # noqa: B018 - connecting is the point
