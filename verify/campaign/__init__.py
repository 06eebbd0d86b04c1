"""Campaign engine: Monte Carlo runs and parameter sweeps, chunked, resumable, on any executor.

A campaign applies a task ``fn(chunk, payload) -> result`` to ``n_items`` items cut into chunks. Each chunk
draws from its own stream ``SeedSequence(seed, spawn_key=(index,))`` and results are combined in chunk
order, so a campaign gives bit-identical results in-process, on a local process pool or on a Dask cluster,
whatever the number of workers::

    from verify.campaign import ChunkStore, make_executor, run_campaign

    def estimate_pi(chunk, payload):              # top level, so workers can import it
        xy = chunk.rng().random((chunk.size, 2))
        return {"inside": int(((xy ** 2).sum(axis=1) <= 1).sum())}

    with make_executor(workers=2, scheduler=None) as executor:
        result = run_campaign(estimate_pi, None, n_items=10**6, chunk_size=10**4, seed=7,
                              executor=executor, store=ChunkStore("runs/pi"))
    result.raise_for_failures()
    pi = 4 * sum(r["inside"] for r in result.results) / result.n_items

Faults: a chunk whose worker process dies (or, with ``ProcessPoolExecutor(chunk_timeout=...)``, hangs)
is retried up to ``max_retries`` times; a chunk whose task raises is recorded in ``result.errors`` with
its traceback and the others go on. With a :class:`ChunkStore`, every finished chunk is written
atomically as it arrives; rerunning the same campaign on the same store computes only the missing
chunks, and a store made by a different campaign is refused (:class:`StoreMismatchError`).
"""

from .chunks import Chunk, plan_chunks, resolve_seed
from .engine import CampaignError, CampaignResult, ChunkError, run_campaign
from .errors import CampaignInputError
from .executors import (
    ChunkOutcome,
    DaskExecutor,
    Executor,
    InProcessExecutor,
    ProcessPoolExecutor,
    Session,
    WorkerLost,
    add_executor_arguments,
    executor_from_args,
    make_executor,
)
from .store import ChunkStore, StoredChunk, StoreMismatchError, campaign_parameters, fingerprint

__all__ = [
    "CampaignError",
    "CampaignInputError",
    "CampaignResult",
    "Chunk",
    "ChunkError",
    "ChunkOutcome",
    "ChunkStore",
    "DaskExecutor",
    "Executor",
    "InProcessExecutor",
    "ProcessPoolExecutor",
    "Session",
    "StoreMismatchError",
    "StoredChunk",
    "WorkerLost",
    "add_executor_arguments",
    "campaign_parameters",
    "executor_from_args",
    "fingerprint",
    "make_executor",
    "plan_chunks",
    "resolve_seed",
    "run_campaign",
]
