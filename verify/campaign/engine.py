"""The campaign loop: plan chunks, run them on an executor, retry lost ones, keep results in order."""

from __future__ import annotations

import os
import sys
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

import numpy as np

from .chunks import Chunk, plan_chunks, resolve_seed
from .executors import ChunkOutcome, Executor, InProcessExecutor, Session, TaskFunction, WorkerLost
from .store import ChunkStore, StoredChunk, campaign_parameters

__all__ = ["CampaignError", "CampaignResult", "ChunkError", "run_campaign"]


class CampaignError(RuntimeError):
    """Raised by :meth:`CampaignResult.raise_for_failures` when some chunks failed."""


@dataclass(frozen=True)
class ChunkError:
    """Why a chunk has no result.

    Parameters
    ----------
    index : int
        Index of the chunk.
    kind : {"raised", "worker-lost"}
        ``"raised"``: the task raised an exception; ``"worker-lost"``: the process running it died (or
        was killed for exceeding a chunk timeout) on every allowed attempt.
    error_type, message : str
        Exception class name and message (for ``"worker-lost"``, why the last worker died).
    traceback : str
        The task's formatted traceback ("" for ``"worker-lost"``).
    attempts : int
        How many times the chunk was started.
    """

    index: int
    kind: str
    error_type: str
    message: str
    traceback: str
    attempts: int

    def __str__(self) -> str:
        return f"chunk {self.index} ({self.kind}, {self.attempts} attempt(s)): {self.error_type}: {self.message}"


@dataclass(frozen=True)
class CampaignResult:
    """Everything a campaign produced, and how.

    Parameters
    ----------
    results : tuple
        One entry per chunk in chunk-index order: the task's return value, or None if the chunk failed.
    chunks : tuple of Chunk
        The chunks, in index order.
    errors : tuple of ChunkError
        The failed chunks, in index order.
    finished : int
        Chunks with a result (including ``resumed``).
    failed : int
        Chunks without a result (``len(errors)``).
    retried : int
        Re-submissions after a worker died mid-chunk or a chunk timed out (one chunk may be retried
        several times).
    resumed : int
        Chunks read back from the store instead of being computed.
    attempts : tuple of int
        Per chunk, how many times it was started (0 for resumed chunks in this run).
    chunk_seconds : tuple of float
        Per chunk, wall time of its successful (or last failed) run on its worker; for resumed chunks
        the time recorded in the store; NaN if the worker died.
    wall_seconds : float
        Wall time of this run of the campaign.
    n_items, chunk_size, seed : int
        The campaign's size and (resolved) seed: rerunning with these reproduces every result.
    spawn_prefix : tuple of int
        Prefix of every chunk's spawn key (``()`` by default).
    task : str
        ``module:qualname`` of the task function.
    payload_sha256 : str
        Fingerprint of the payload (see :func:`verify.campaign.store.fingerprint`).
    executor : str
        Description of the executor that ran the chunks.
    store : str or None
        Directory of the chunk store, if any.
    started_at : str
        UTC start time, ISO 8601.
    """

    results: tuple[Any, ...]
    chunks: tuple[Chunk, ...]
    errors: tuple[ChunkError, ...]
    finished: int
    failed: int
    retried: int
    resumed: int
    attempts: tuple[int, ...]
    chunk_seconds: tuple[float, ...]
    wall_seconds: float
    n_items: int
    chunk_size: int
    seed: int
    spawn_prefix: tuple[int, ...]
    task: str
    payload_sha256: str
    executor: str
    store: str | None
    started_at: str

    @property
    def n_chunks(self) -> int:
        return len(self.chunks)

    @property
    def ok(self) -> bool:
        """True if every chunk has a result."""
        return self.failed == 0

    @property
    def items_per_second(self) -> float:
        """Throughput of this run over the items it computed (resumed chunks excluded)."""
        computed = sum(c.size for c, a in zip(self.chunks, self.attempts, strict=True) if a > 0)
        return computed / self.wall_seconds if self.wall_seconds > 0 else float("inf")

    def successful(self) -> Iterator[tuple[Chunk, Any]]:
        """Yield ``(chunk, result)`` for every chunk with a result, in chunk order."""
        for chunk, result, error_free in zip(self.chunks, self.results, self._has_result(), strict=True):
            if error_free:
                yield chunk, result

    def _has_result(self) -> list[bool]:
        failed = {e.index for e in self.errors}
        return [c.index not in failed for c in self.chunks]

    def concatenate(self, key: str | None = None) -> np.ndarray:
        """Join the chunks' arrays (or ``result[key]`` of dict results) in chunk order.

        Raises
        ------
        CampaignError
            If some chunks failed (a silent gap would bias any estimate made from the array).
        """
        self.raise_for_failures()
        parts = [np.asarray(r if key is None else r[key]) for r in self.results]
        if not parts:
            return np.empty(0)
        return np.concatenate([p.reshape(1) if p.ndim == 0 else p for p in parts])

    def raise_for_failures(self) -> None:
        """Raise :class:`CampaignError` listing the failed chunks, if any."""
        if self.errors:
            shown = "; ".join(str(e) for e in self.errors[:5])
            more = f" (and {len(self.errors) - 5} more)" if len(self.errors) > 5 else ""
            raise CampaignError(f"{self.failed} of {self.n_chunks} chunks failed: {shown}{more}")

    def summary(self) -> str:
        """One line: counts, throughput and where it ran."""
        return (f"{self.n_chunks} chunks ({self.n_items} items): {self.finished} finished "
                f"({self.resumed} resumed), {self.failed} failed, {self.retried} retried; "
                f"{self.wall_seconds:.2f} s ({self.items_per_second:,.0f} items/s) on {self.executor}; "
                f"seed {self.seed}")


def _progress_bar(enabled: bool, n_items: int, already_done: int) -> Any:
    from tqdm import tqdm

    # Only a human watching a terminal wants a bar; logs and pipes get nothing.
    show = enabled and n_items > 0 and sys.stderr.isatty()
    return tqdm(total=n_items, initial=already_done, unit="item", unit_scale=True, file=sys.stderr,
                disable=not show, desc="campaign", leave=False, dynamic_ncols=True)


def run_campaign(
    fn: TaskFunction,
    payload: Any,
    n_items: int,
    chunk_size: int,
    seed: int | None,
    executor: Executor | None = None,
    store: ChunkStore | str | os.PathLike[str] | None = None,
    progress: bool = True,
    *,
    max_retries: int = 2,
    spawn_prefix: tuple[int, ...] = (),
) -> CampaignResult:
    """Run ``fn(chunk, payload)`` over ``n_items`` items cut into chunks, on any executor.

    Parameters
    ----------
    fn : callable
        Picklable top-level function ``fn(chunk, payload) -> result``. It must take its randomness from
        ``chunk.rng()`` (or ``chunk.seed_sequence()``) and its items from ``chunk.items``; results should
        be dicts or arrays.
    payload : object
        Picklable data shared by all chunks (model parameters, sweep grid, ...).
    n_items : int
        Total number of items (samples, sweep points).
    chunk_size : int
        Items per chunk. Results depend on it (it decides which stream draws which item), so keep it
        fixed to reproduce a campaign; they do not depend on the executor or worker count.
    seed : int or None
        Campaign seed; None draws one from the OS (recorded in the result).
    executor : Executor, optional
        Where chunks run; default :class:`InProcessExecutor`. Not closed by this function.
    store : ChunkStore or path, optional
        Keep finished chunks there and skip the ones already finished by an earlier run of the same
        campaign. Requires an explicit ``seed``.
    progress : bool
        Show a progress bar on stderr (only when stderr is a terminal).
    max_retries : int
        How many times a chunk is re-submitted after its worker died; a task that raises is not
        retried (it would raise again).
    spawn_prefix : tuple of int
        Prepended to each chunk's spawn key (see :func:`verify.campaign.plan_chunks`): campaigns with
        the same seed and different prefixes (e.g. ``(controller_index,)``) draw independent streams.

    Returns
    -------
    CampaignResult
        Results in chunk order, bit-identical for every executor and worker count.

    Raises
    ------
    StoreMismatchError
        If ``store`` was made by a campaign with different parameters.
    KeyboardInterrupt
        If interrupted (or a task raised KeyboardInterrupt); chunks finished so far are in the store.
    """
    if max_retries < 0:
        raise ValueError(f"max_retries must be >= 0, got {max_retries}")
    if store is not None and seed is None:
        raise ValueError("a campaign with a store needs an explicit seed, or it could never be resumed")
    started_at = datetime.now(UTC).isoformat(timespec="seconds")
    began = time.perf_counter()
    seed = resolve_seed(seed)
    chunks = plan_chunks(n_items, chunk_size, seed, spawn_prefix)
    executor = InProcessExecutor() if executor is None else executor
    if store is not None and not isinstance(store, ChunkStore):
        store = ChunkStore(store)
    try:
        parameters = campaign_parameters(fn, payload, n_items, chunk_size, seed, spawn_prefix)
    except TypeError:
        if store is not None:
            raise  # a store must recognise its payload on resume
        # in-process runs may use payloads that cannot be pickled (an open solver, a lock): fine here
        parameters = {"task": f"{getattr(fn, '__module__', '?')}:{getattr(fn, '__qualname__', repr(fn))}",
                      "payload_sha256": "unavailable (payload not picklable)"}

    ledger = _Ledger(chunks, store, max_retries)
    if store is not None:
        store.open(parameters)
        ledger.resume(store.load(len(chunks)))
    # described before running: a cluster may lose workers during the campaign
    executor_description = executor.description
    todo = deque(c for c in chunks if not ledger.done[c.index])
    bar = _progress_bar(progress, n_items, sum(c.size for c in chunks if ledger.done[c.index]))
    try:
        if todo:
            with executor.session(fn, payload) as session:
                _drive(session, todo, ledger, bar)
    finally:
        bar.close()

    return CampaignResult(
        results=tuple(ledger.results),
        chunks=chunks,
        errors=tuple(ledger.errors[i] for i in sorted(ledger.errors)),
        finished=sum(ledger.has_result),
        failed=len(ledger.errors),
        retried=ledger.retried,
        resumed=ledger.resumed,
        attempts=tuple(ledger.attempts),
        chunk_seconds=tuple(ledger.seconds),
        wall_seconds=time.perf_counter() - began,
        n_items=n_items,
        chunk_size=chunk_size,
        seed=seed,
        spawn_prefix=tuple(spawn_prefix),
        task=parameters["task"],
        payload_sha256=parameters["payload_sha256"],
        executor=executor_description,
        store=None if store is None else str(store.directory),
        started_at=started_at,
    )


class _Ledger:
    """The engine's bookkeeping: per chunk its result or error, attempts and time; retry decisions."""

    def __init__(self, chunks: tuple[Chunk, ...], store: ChunkStore | None, max_retries: int):
        n = len(chunks)
        self.chunks, self.store, self.max_retries = chunks, store, max_retries
        self.results: list[Any] = [None] * n
        self.has_result = [False] * n
        self.done = [False] * n  # has a result or a final error
        self.attempts = [0] * n
        self.seconds = [float("nan")] * n
        self.errors: dict[int, ChunkError] = {}
        self.retried = self.resumed = 0

    def resume(self, stored: dict[int, StoredChunk]) -> None:
        for index, chunk in stored.items():
            self.results[index], self.seconds[index] = chunk.value, chunk.seconds
            self.has_result[index] = self.done[index] = True
            self.resumed += 1

    def started(self, chunk: Chunk) -> None:
        self.attempts[chunk.index] += 1

    def lost(self, outcome: WorkerLost) -> bool:
        """File a worker death; return True if the chunk should be submitted again."""
        index = outcome.index
        if self.attempts[index] <= self.max_retries:
            self.retried += 1
            return True
        self.errors[index] = ChunkError(index, "worker-lost", "WorkerLost", outcome.reason, "", self.attempts[index])
        self.done[index] = True
        return False

    def finished(self, outcome: ChunkOutcome) -> None:
        """File a chunk that ran: its result (written to the store first) or its error."""
        index = outcome.index
        self.seconds[index] = outcome.seconds
        self.done[index] = True
        if not outcome.ok:
            self.errors[index] = ChunkError(index, "raised", outcome.error_type, outcome.message,
                                            outcome.traceback, self.attempts[index])
            return
        if self.store is not None:
            self.store.save(index, outcome.value, outcome.seconds, self.attempts[index], outcome.worker)
        self.results[index] = outcome.value
        self.has_result[index] = True


def _drive(session: Session, todo: deque[Chunk], ledger: _Ledger, bar: Any) -> None:
    """Keep the session full until every chunk in ``todo`` has a result or a final error."""
    outstanding = 0
    while todo or outstanding:
        while todo and outstanding < session.capacity:
            chunk = todo.popleft()
            ledger.started(chunk)
            session.submit(chunk)
            outstanding += 1
        interrupted: ChunkOutcome | None = None
        for outcome in session.wait():
            outstanding -= 1
            chunk = ledger.chunks[outcome.index]
            if ledger.done[chunk.index]:
                continue  # a late duplicate can never replace (or double) a result
            if isinstance(outcome, WorkerLost):
                if ledger.lost(outcome):
                    todo.appendleft(chunk)  # first in line, so finished chunks stay near-contiguous
                    continue
            elif outcome.interrupted:
                interrupted = outcome  # file the rest of this batch first: never lose a finished result
                continue
            else:
                ledger.finished(outcome)
            bar.update(chunk.size)
            if ledger.errors or ledger.retried:
                bar.set_postfix(failed=len(ledger.errors), retried=ledger.retried, refresh=False)
        if interrupted is not None:
            raise KeyboardInterrupt(f"chunk {interrupted.index}: {interrupted.message}")
