"""The campaign engine end to end: same results on every executor, worker deaths, failures, resume.

Task functions live at module level so spawned workers and Dask workers can import them. They count
their own calls with marker files (one file per call) because calls made in other processes are not
visible otherwise.
"""

from __future__ import annotations

import io
import os
import signal
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from verify.campaign import (
    CampaignError,
    ChunkStore,
    DaskExecutor,
    InProcessExecutor,
    ProcessPoolExecutor,
    StoreMismatchError,
    run_campaign,
)

N_ITEMS, CHUNK_SIZE, SEED = 600, 50, 20261213  # 12 chunks


# ------------------------------------------------------------------------------------------------- tasks


def _count_call(payload: dict, index: int) -> None:
    calls = Path(payload["calls"])
    calls.mkdir(parents=True, exist_ok=True)
    (calls / f"chunk{index}-{uuid.uuid4().hex}").touch()


def calls_per_chunk(calls_dir: Path, n_chunks: int) -> list[int]:
    names = [p.name.split("-")[0] for p in calls_dir.iterdir()] if calls_dir.exists() else []
    return [names.count(f"chunk{i}") for i in range(n_chunks)]


def toy_monte_carlo(chunk, payload):
    """Estimate pi from random points, returning the raw draws too (for bit-for-bit comparison)."""
    if payload.get("calls"):
        _count_call(payload, chunk.index)
    if chunk.index == 0:
        time.sleep(payload.get("first_chunk_delay", 0.0))  # make chunks finish out of order on pools
    rng = chunk.rng()
    xy = rng.random((chunk.size, 2))
    return {"index": chunk.index, "inside": int((np.sum(xy**2, axis=1) <= 1.0).sum()), "x": xy[:, 0].copy(),
            "noise": rng.standard_normal(chunk.size)}


def dies_once(chunk, payload):
    """Kill the worker process the first time chunk ``payload['victim']`` runs (marker file remembers)."""
    _count_call(payload, chunk.index)
    marker = Path(payload["marker"])
    if chunk.index == payload["victim"] and not marker.exists():
        marker.touch()
        if payload.get("how") == "sigkill":
            os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer would
        os._exit(3)
    return toy_monte_carlo(chunk, {})


def always_dies(chunk, payload):
    if chunk.index == payload["victim"]:
        os._exit(4)
    return toy_monte_carlo(chunk, {})


def raises_on_one_chunk(chunk, payload):
    if chunk.index == payload["bad"]:
        raise ValueError(f"bad sample in chunk {chunk.index}")
    return toy_monte_carlo(chunk, {})


def interrupted_once(chunk, payload):
    """Behave like a Ctrl-C the first time chunk ``payload['stop_at']`` runs."""
    _count_call(payload, chunk.index)
    marker = Path(payload["marker"])
    if chunk.index == payload["stop_at"] and not marker.exists():
        marker.touch()
        raise KeyboardInterrupt("simulated Ctrl-C")
    return toy_monte_carlo(chunk, {})


# ---------------------------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def pool():
    with ProcessPoolExecutor(workers=2) as executor:
        yield executor


@pytest.fixture(scope="module")
def dask_cluster():
    dask = pytest.importorskip("dask")
    distributed = pytest.importorskip("distributed")
    # allowed-failures=0: the scheduler reports a dead worker's task at once, so formcert retries and counts it
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                           dashboard_address=None)
    with cluster, DaskExecutor(cluster) as executor:
        yield executor


@pytest.fixture(params=["in-process", "pool", "dask"])
def any_executor(request):
    if request.param == "in-process":
        return InProcessExecutor()
    return request.getfixturevalue("pool" if request.param == "pool" else "dask_cluster")


def reference():
    return run_campaign(toy_monte_carlo, {}, N_ITEMS, CHUNK_SIZE, SEED, progress=False)


def assert_same_results(result, expected):
    assert result.ok and result.finished == expected.n_chunks
    assert [r["index"] for r in result.results] == list(range(expected.n_chunks))  # each chunk once, in order
    for key in ("x", "noise", "inside"):
        got, want = result.concatenate(key), expected.concatenate(key)
        assert np.array_equal(got, want)
        assert got.dtype == want.dtype and got.tobytes() == want.tobytes()  # bit for bit, not just close


# ------------------------------------------------------------------------------------------------- tests


def test_results_are_bit_identical_across_executors(pool, dask_cluster):
    expected = reference()
    assert expected.n_chunks == 12 and expected.ok
    payload = {"first_chunk_delay": 0.2}
    with ProcessPoolExecutor(workers=1, start_method="forkserver") as one_worker:
        runs = [run_campaign(toy_monte_carlo, payload, N_ITEMS, CHUNK_SIZE, SEED, ex, progress=False)
                for ex in (InProcessExecutor(), one_worker, pool, dask_cluster)]
    for result in runs:
        assert_same_results(result, expected)
        assert result.seed == SEED and result.retried == 0 and result.failed == 0
    assert [r.executor.split()[0] for r in runs] == ["in-process", "process", "process", "dask"]
    assert "forkserver" in runs[1].executor
    assert "2 workers" in runs[2].executor and "2 workers" in runs[3].executor
    pi = 4 * runs[3].concatenate("inside").sum() / N_ITEMS
    assert abs(pi - np.pi) < 0.2


@pytest.mark.parametrize("how", ["os._exit", "sigkill"])
def test_a_worker_killed_mid_chunk_is_retried_in_the_pool(how, pool, tmp_path):
    payload = {"calls": str(tmp_path / "calls"), "marker": str(tmp_path / "killed"), "victim": 5, "how": how}
    result = run_campaign(dies_once, payload, N_ITEMS, CHUNK_SIZE, SEED, pool, progress=False)
    assert (tmp_path / "killed").exists()
    assert result.retried == 1 and result.failed == 0 and result.attempts[5] == 2
    assert_same_results(result, reference())
    assert calls_per_chunk(tmp_path / "calls", 12) == [1] * 5 + [2] + [1] * 6  # nothing else re-ran
    # the pool replaced the dead worker and is still usable
    assert run_campaign(toy_monte_carlo, {}, N_ITEMS, CHUNK_SIZE, SEED, pool, progress=False).ok


def test_a_worker_killed_mid_chunk_is_retried_on_dask(dask_cluster, tmp_path):
    payload = {"calls": str(tmp_path / "calls"), "marker": str(tmp_path / "killed"), "victim": 3}
    result = run_campaign(dies_once, payload, N_ITEMS, CHUNK_SIZE, SEED, dask_cluster, progress=False)
    assert (tmp_path / "killed").exists()
    assert result.retried >= 1 and result.failed == 0
    assert_same_results(result, reference())
    assert calls_per_chunk(tmp_path / "calls", 12)[3] >= 2


def test_a_chunk_that_always_kills_its_worker_fails_after_bounded_retries(pool):
    result = run_campaign(always_dies, {"victim": 2}, 300, CHUNK_SIZE, SEED, pool, progress=False, max_retries=1)
    assert result.finished == 5 and result.failed == 1 and result.retried == 1
    (error,) = result.errors
    assert error.index == 2 and error.kind == "worker-lost" and error.attempts == 2
    assert "exit code 4" in error.message
    assert result.results[2] is None and all(r is not None for i, r in enumerate(result.results) if i != 2)


def test_a_raising_chunk_is_recorded_and_the_rest_finish(any_executor):
    result = run_campaign(raises_on_one_chunk, {"bad": 7}, N_ITEMS, CHUNK_SIZE, SEED, any_executor,
                          progress=False)
    assert result.finished == 11 and result.failed == 1 and result.retried == 0
    (error,) = result.errors
    assert (error.index, error.kind, error.error_type, error.attempts) == (7, "raised", "ValueError", 1)
    assert "bad sample in chunk 7" in error.message
    assert "raises_on_one_chunk" in error.traceback and "ValueError" in error.traceback
    assert result.results[7] is None
    expected = reference()
    for (chunk, value), good in zip(result.successful(), [r for r in expected.results if r["index"] != 7],
                                    strict=True):
        assert chunk.index == value["index"] == good["index"] and np.array_equal(value["x"], good["x"])
    with pytest.raises(CampaignError, match="chunk 7"):
        result.concatenate("x")


@pytest.mark.parametrize("executor_name", ["in-process", "pool"])
def test_an_interrupted_campaign_resumes_without_recomputing(executor_name, request, tmp_path):
    executor = InProcessExecutor() if executor_name == "in-process" else request.getfixturevalue("pool")
    store = ChunkStore(tmp_path / "store")
    payload = {"calls": str(tmp_path / "calls1"), "marker": str(tmp_path / "stopped"), "stop_at": 4}
    with pytest.raises(KeyboardInterrupt):
        run_campaign(interrupted_once, payload, N_ITEMS, CHUNK_SIZE, SEED, executor, store, progress=False)
    kept = {i for i in range(12) if store.chunk_path(i).exists()}
    if executor_name == "in-process":
        assert kept == set(range(4))
    else:  # with 2 chunks in flight, one earlier chunk may still be running when chunk 4 stops the run
        assert 4 not in kept and len(kept & {0, 1, 2, 3}) >= 3

    first_calls = calls_per_chunk(tmp_path / "calls1", 12)
    assert all(first_calls[i] == 1 for i in kept)

    resumed = run_campaign(interrupted_once, payload, N_ITEMS, CHUNK_SIZE, SEED, executor,
                           ChunkStore(tmp_path / "store"), progress=False)
    assert resumed.resumed == len(kept) and resumed.ok and resumed.finished == 12
    # second run: finished chunks were not recomputed, each of the others ran exactly once
    total = calls_per_chunk(tmp_path / "calls1", 12)
    second_calls = [t - f for t, f in zip(total, first_calls, strict=True)]
    assert second_calls == [0 if i in kept else 1 for i in range(12)]
    assert list(resumed.attempts) == second_calls
    assert_same_results(resumed, reference())

    # a third run recomputes nothing
    again = run_campaign(interrupted_once, payload, N_ITEMS, CHUNK_SIZE, SEED, executor,
                         ChunkStore(tmp_path / "store"), progress=False)
    assert again.resumed == 12 and sum(again.attempts) == 0
    assert calls_per_chunk(tmp_path / "calls1", 12) == total
    assert_same_results(again, reference())


def test_resume_counts_calls_exactly(tmp_path):
    """In-process the interruption point is exact, so the call counts are too."""
    store = tmp_path / "store"
    payload = {"calls": str(tmp_path / "calls"), "marker": str(tmp_path / "stopped"), "stop_at": 6}
    with pytest.raises(KeyboardInterrupt):
        run_campaign(interrupted_once, payload, N_ITEMS, CHUNK_SIZE, SEED, None, ChunkStore(store), progress=False)
    assert calls_per_chunk(tmp_path / "calls", 12) == [1] * 7 + [0] * 5
    result = run_campaign(interrupted_once, payload, N_ITEMS, CHUNK_SIZE, SEED, None, str(store), progress=False)
    assert calls_per_chunk(tmp_path / "calls", 12) == [1] * 6 + [2] + [1] * 5
    assert result.resumed == 6 and result.finished == 12
    assert_same_results(result, reference())


def test_failed_chunks_are_not_stored_and_run_again(tmp_path):
    store = ChunkStore(tmp_path / "store")
    first = run_campaign(raises_on_one_chunk, {"bad": 1}, 200, CHUNK_SIZE, SEED, None, store, progress=False)
    assert first.failed == 1 and not store.chunk_path(1).exists()
    second = run_campaign(raises_on_one_chunk, {"bad": 1}, 200, CHUNK_SIZE, SEED, None, store, progress=False)
    assert second.resumed == 3 and second.attempts == (0, 1, 0, 0) and second.failed == 1


@pytest.mark.parametrize(
    "change",
    [{"seed": SEED + 1}, {"n_items": N_ITEMS + 1}, {"chunk_size": 60}, {"payload": {"first_chunk_delay": 1.0}},
     {"fn": raises_on_one_chunk, "payload": {"bad": -1}}, {"spawn_prefix": (1,)}],
)
def test_a_store_refuses_a_different_campaign(change, tmp_path):
    campaign = {"fn": toy_monte_carlo, "payload": {}, "n_items": N_ITEMS, "chunk_size": CHUNK_SIZE, "seed": SEED}
    store = tmp_path / "store"
    run_campaign(**campaign, store=str(store), progress=False)
    before = sorted(p.name for p in store.iterdir())
    with pytest.raises(StoreMismatchError, match="different parameters") as caught:
        run_campaign(**{**campaign, **change}, store=str(store), progress=False)
    assert isinstance(caught.value, ValueError)
    assert sorted(p.name for p in store.iterdir()) == before  # nothing written or lost


def test_a_directory_that_is_not_a_store_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(StoreMismatchError, match="not a campaign store"):
        run_campaign(toy_monte_carlo, {}, 10, 5, 0, store=tmp_path, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_store_needs_an_explicit_seed(tmp_path):
    with pytest.raises(ValueError, match="explicit seed"):
        run_campaign(toy_monte_carlo, {}, 10, 5, None, store=str(tmp_path), progress=False)


def test_result_records_how_it_was_produced(capsys):
    result = run_campaign(toy_monte_carlo, {}, 120, CHUNK_SIZE, None, progress=True)
    assert capsys.readouterr().err == ""  # stderr is not a terminal under pytest: no bar
    assert result.task.endswith(":toy_monte_carlo") and result.executor == "in-process"
    assert result.n_chunks == 3 and result.chunk_size == CHUNK_SIZE and result.n_items == 120
    assert len(result.payload_sha256) == 64 and result.store is None and result.started_at
    assert all(s >= 0 for s in result.chunk_seconds) and result.items_per_second > 0
    replay = run_campaign(toy_monte_carlo, {}, 120, CHUNK_SIZE, result.seed, progress=False)
    assert np.array_equal(replay.concatenate("noise"), result.concatenate("noise"))
    assert "3 finished" in result.summary()


def test_unpicklable_payloads_fail_early_except_in_process(pool, tmp_path):
    payload = {"lock": threading.Lock()}
    with pytest.raises(TypeError, match="picklable"):
        run_campaign(toy_monte_carlo, payload, 10, 5, 0, pool, progress=False)
    with pytest.raises(TypeError, match="picklable"):
        run_campaign(toy_monte_carlo, payload, 10, 5, 0, None, str(tmp_path), progress=False)
    result = run_campaign(toy_monte_carlo, payload, 10, 5, 0, progress=False)
    assert result.ok and result.payload_sha256.startswith("unavailable")


def test_closures_run_on_the_pool_as_on_dask(pool):
    offset = 10.0  # closures are shipped by value (cloudpickle), as Dask does
    result = run_campaign(lambda chunk, payload: chunk.rng().random(chunk.size) + offset, None, 20, 5, 1, pool,
                          progress=False)
    expected = run_campaign(lambda chunk, payload: chunk.rng().random(chunk.size) + offset, None, 20, 5, 1,
                            progress=False)
    assert np.array_equal(result.concatenate(), expected.concatenate())


class _FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("progress", [True, False])
def test_progress_bar_only_on_a_terminal_when_asked(progress, monkeypatch):
    terminal = _FakeTerminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert run_campaign(toy_monte_carlo, {}, 200, CHUNK_SIZE, SEED, progress=progress).ok
    shown = terminal.getvalue()
    assert ("campaign" in shown and "item" in shown) if progress else shown == ""


def hangs_once(chunk, payload):
    marker = Path(payload["marker"])
    if chunk.index == payload["victim"] and not marker.exists():
        marker.touch()
        time.sleep(60)  # a hung solver: only the chunk timeout gets the campaign past it
    return toy_monte_carlo(chunk, {})


def test_a_hung_chunk_is_killed_after_the_chunk_timeout_and_retried(tmp_path):
    with ProcessPoolExecutor(workers=2, chunk_timeout=1.5) as pool:
        began = time.monotonic()
        result = run_campaign(hangs_once, {"marker": str(tmp_path / "hung"), "victim": 1}, 300, CHUNK_SIZE, SEED,
                              pool, progress=False)
    assert time.monotonic() - began < 30
    assert result.ok and result.retried == 1 and result.attempts[1] == 2 and "chunk timeout" in result.executor
    expected = run_campaign(toy_monte_carlo, {}, 300, CHUNK_SIZE, SEED, progress=False)
    assert np.array_equal(result.concatenate("noise"), expected.concatenate("noise"))


def test_an_unreadable_chunk_file_is_recomputed(tmp_path):
    store = ChunkStore(tmp_path / "store")
    run_campaign(toy_monte_carlo, {}, 200, CHUNK_SIZE, SEED, None, store, progress=False)
    store.chunk_path(2).write_bytes(b"not a pickle")
    with pytest.warns(UserWarning, match="unreadable chunk file"):
        result = run_campaign(toy_monte_carlo, {}, 200, CHUNK_SIZE, SEED, None, store, progress=False)
    assert result.resumed == 3 and result.attempts == (0, 0, 1, 0)
    expected = run_campaign(toy_monte_carlo, {}, 200, CHUNK_SIZE, SEED, progress=False)
    assert np.array_equal(result.concatenate("noise"), expected.concatenate("noise"))
    assert not [p for p in (tmp_path / "store").iterdir() if p.name.endswith(".tmp")]  # no temp files left


def test_a_large_payload_is_shipped_once_and_gives_the_same_results(pool, dask_cluster):
    payload = {"table": np.arange(300_000, dtype=np.float64)}  # 2.4 MB: scattered to Dask workers
    expected = run_campaign(toy_monte_carlo, payload, 200, CHUNK_SIZE, SEED, progress=False)
    for executor in (pool, dask_cluster):
        result = run_campaign(toy_monte_carlo, payload, 200, CHUNK_SIZE, SEED, executor, progress=False)
        assert np.array_equal(result.concatenate("noise"), expected.concatenate("noise"))


def mark_warm(directory):
    """A warm-up that leaves a trace of the process it ran in."""
    Path(directory, f"warm-{os.getpid()}").touch()


def fails_to_warm():
    raise RuntimeError("a broken warm-up must not break the campaign")


def test_warm_starts_every_worker_first_and_changes_no_result(tmp_path):
    expected = reference()
    with ProcessPoolExecutor(workers=2) as pool:
        pool.warm(mark_warm, str(tmp_path))
        assert len(pool._workers) == 2
        pids = {w.process.pid for w in pool._workers}
        warmed = run_campaign(toy_monte_carlo, {}, N_ITEMS, CHUNK_SIZE, SEED, pool, progress=False)
        assert {w.process.pid for w in pool._workers} == pids  # the warmed workers ran the chunks
        pool.warm(fails_to_warm)
        again = run_campaign(toy_monte_carlo, {}, N_ITEMS, CHUNK_SIZE, SEED, pool, progress=False)
    assert {p.name for p in tmp_path.iterdir()} == {f"warm-{pid}" for pid in pids}
    assert_same_results(warmed, expected)
    assert_same_results(again, expected)
    InProcessExecutor().warm(mark_warm, str(tmp_path / "none"))  # in-process: nothing to start, nothing run
    assert not (tmp_path / "none").exists()
