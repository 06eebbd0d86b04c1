"""Where chunks run: in this process, on a local pool of worker processes, or on a Dask cluster.

Every executor is used the same way by :func:`verify.campaign.run_campaign`: it opens a *session* for one
task function and payload, submits chunks up to the session's ``capacity`` and waits for outcomes. An
outcome is either a :class:`ChunkOutcome` (the chunk ran; the task returned or raised) or a
:class:`WorkerLost` (the process running the chunk died, so the engine may retry it). Executors never
change what a chunk computes, only where it is computed, which is why results are bit-identical across
executors and worker counts.

Executors hold resources (worker processes, a Dask client), are reused across campaigns, and are closed
with :meth:`Executor.close` or a ``with`` block.
"""

from __future__ import annotations

import argparse
import multiprocessing
import multiprocessing.connection
import os
import pickle
import signal
import socket
import time
import traceback
import uuid
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from .chunks import Chunk
from .errors import CampaignInputError

__all__ = [
    "ChunkOutcome",
    "DaskExecutor",
    "Executor",
    "InProcessExecutor",
    "ProcessPoolExecutor",
    "Session",
    "WorkerLost",
    "add_executor_arguments",
    "executor_from_args",
    "make_executor",
]

#: A campaign task: a picklable top-level function of (chunk, payload) returning a dict or array.
TaskFunction = Callable[[Chunk, Any], Any]

#: Payloads larger than this are shipped to each Dask worker once instead of inside every task.
_DASK_SCATTER_BYTES = 1 << 20


@dataclass(frozen=True)
class ChunkOutcome:
    """What happened when a chunk's task ran to the end (returned or raised).

    Parameters
    ----------
    index : int
        Index of the chunk.
    ok : bool
        True if the task returned, False if it raised.
    value : object
        The task's return value (None when ``ok`` is False).
    error_type, message, traceback : str
        Exception class name, ``str(exc)`` and formatted traceback when the task raised, else "".
    seconds : float
        Wall time the task took on the worker.
    worker : str
        ``host:pid`` of the process that ran the task.
    interrupted : bool
        True if the task raised KeyboardInterrupt; the engine then stops the campaign.
    """

    index: int
    ok: bool
    value: Any
    error_type: str
    message: str
    traceback: str
    seconds: float
    worker: str
    interrupted: bool = False


@dataclass(frozen=True)
class WorkerLost:
    """The process running chunk ``index`` died (crash, ``os._exit``, SIGKILL, OOM killer) mid-chunk."""

    index: int
    reason: str


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _execute_chunk(fn: TaskFunction, chunk: Chunk, payload: Any, catch_interrupt: bool) -> ChunkOutcome:
    """Run one chunk and turn an exception into data, so only a dead process is an executor failure.

    Top level so that worker processes and Dask can import it by name.
    """
    began = time.perf_counter()

    def failed(exc: BaseException, interrupted: bool = False) -> ChunkOutcome:
        return ChunkOutcome(index=chunk.index, ok=False, value=None, error_type=type(exc).__name__, message=str(exc),
                            traceback=traceback.format_exc(), seconds=time.perf_counter() - began,
                            worker=_worker_name(), interrupted=interrupted)

    try:
        value = fn(chunk, payload)
    except Exception as exc:
        return failed(exc)
    except KeyboardInterrupt as exc:
        if not catch_interrupt:
            raise
        # In a worker a KeyboardInterrupt can only come from the task itself (workers ignore SIGINT);
        # hand it to the engine so it stops the campaign as it would in-process.
        return failed(exc, interrupted=True)
    return ChunkOutcome(
        index=chunk.index,
        ok=True,
        value=value,
        error_type="",
        message="",
        traceback="",
        seconds=time.perf_counter() - began,
        worker=_worker_name(),
    )


def _pickle_task(fn: TaskFunction, payload: Any) -> bytes:
    """Pickle (fn, payload) once, failing early with a clear message instead of inside a worker.

    cloudpickle (a dependency of ``distributed``) is used, as Dask does, so that exactly the same tasks
    work on a local pool and on a cluster: importable functions go by reference, functions defined in
    ``__main__`` or a notebook by value.
    """
    try:
        import cloudpickle as serializer
    except ImportError:  # pragma: no cover - distributed always brings cloudpickle
        serializer = pickle
    try:
        return serializer.dumps((fn, payload), protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:
        raise TypeError(
            f"campaign task {getattr(fn, '__qualname__', fn)!r} and its payload must be picklable "
            f"(use a top-level function and plain data such as dicts, numbers and arrays): {exc}"
        ) from exc


class Session(ABC):
    """One task function and payload bound to an executor, for the duration of a campaign."""

    #: How many chunks may be submitted and not yet returned by :meth:`wait`.
    capacity: int

    @abstractmethod
    def submit(self, chunk: Chunk) -> None:
        """Start running ``chunk`` (at most ``capacity`` chunks may be outstanding)."""

    @abstractmethod
    def wait(self) -> list[ChunkOutcome | WorkerLost]:
        """Block until at least one outstanding chunk is done; return the outcomes of those done."""


class Executor(ABC):
    """Base class of the places a campaign can run; see the module docstring."""

    @property
    @abstractmethod
    def description(self) -> str:
        """Human-readable account of where chunks run (recorded in every campaign result)."""

    @abstractmethod
    def session(self, fn: TaskFunction, payload: Any) -> Any:
        """Context manager yielding a :class:`Session` for ``fn`` and ``payload``."""

    def warm(self, fn: Callable[..., Any] | None = None, *args: Any) -> None:  # noqa: B027 - optional
        """Start the workers now and run ``fn(*args)`` once in each (imports, loading compiled code) while the
        caller prepares its campaign, so that their start-up overlaps it. Nothing a chunk computes depends
        on it; a failing ``fn`` is ignored (the task's own set-up reports real errors). A no-op where chunks
        run in this process or on a cluster."""

    def close(self) -> None:  # noqa: B027 - executors without resources need not override it
        """Release worker processes / cluster connections; the executor cannot be used afterwards."""

    def __enter__(self):
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<{type(self).__name__}: {self.description}>"


# --------------------------------------------------------------------------------------------- in process


class _InProcessSession(Session):
    capacity = 1

    def __init__(self, fn: TaskFunction, payload: Any):
        self._fn, self._payload = fn, payload
        self._queue: deque[Chunk] = deque()

    def submit(self, chunk: Chunk) -> None:
        self._queue.append(chunk)

    def wait(self) -> list[ChunkOutcome | WorkerLost]:
        chunk = self._queue.popleft()
        # Ctrl-C propagates unchanged: there is no worker to protect here.
        return [_execute_chunk(self._fn, chunk, self._payload, catch_interrupt=False)]


class InProcessExecutor(Executor):
    """Run chunks one after the other in the calling process (the default; no set-up, easy to debug).

    A task that kills its process (``os._exit``, a segfault) kills the campaign too; use
    :class:`ProcessPoolExecutor` to survive that.
    """

    @property
    def description(self) -> str:
        return "in-process"

    @contextmanager
    def session(self, fn: TaskFunction, payload: Any) -> Iterator[Session]:
        yield _InProcessSession(fn, payload)


# ------------------------------------------------------------------------------------------ process pool


def _pool_worker_main(conn: multiprocessing.connection.Connection) -> None:
    """Loop of a pool worker: receive a task once ("setup"), then run chunks ("run") until "stop"."""
    # Ctrl-C in a terminal reaches the whole process group; only the parent decides what to do with it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    task: tuple[TaskFunction, Any] | None = None
    setup_error: tuple[str, str, str] | None = None
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return  # the parent has gone away
        kind = message[0]
        if kind == "stop":
            return
        if kind == "warm":  # Executor.warm: start-up work before the first task; its outcome is not reported
            try:
                fn, args = pickle.loads(message[1])
                fn(*args)
            except Exception:  # noqa: S110 - a warm-up is an optimisation: the task's set-up reports errors
                pass
            continue
        if kind == "setup":
            try:
                task, setup_error = pickle.loads(message[1]), None
            except Exception as exc:  # e.g. the task's module is not importable in this process
                task = None
                setup_error = (type(exc).__name__, f"could not load the campaign task in a worker: {exc}",
                               traceback.format_exc())
            continue
        chunk: Chunk = message[1]
        if task is None:
            error_type, text, trace = setup_error or ("RuntimeError", "no task was set up", "")
            outcome = ChunkOutcome(chunk.index, False, None, error_type, text, trace, 0.0, _worker_name())
        else:
            try:
                conn.send(("started", chunk.index))  # starts the chunk-timeout clock in the parent
            except (EOFError, OSError):
                return
            outcome = _execute_chunk(task[0], chunk, task[1], catch_interrupt=True)
        try:
            conn.send(outcome)
        except (EOFError, OSError):
            return
        except Exception as exc:  # the result could not be pickled: report it as the chunk's error
            conn.send(ChunkOutcome(chunk.index, False, None, type(exc).__name__,
                                   f"the chunk's result could not be pickled: {exc}",
                                   traceback.format_exc(), outcome.seconds, outcome.worker))


@dataclass(eq=False)  # identity semantics: workers are removed from the pool's list by identity
class _PoolWorker:
    process: multiprocessing.process.BaseProcess
    conn: multiprocessing.connection.Connection
    token: str | None = None  # which session's task this worker has loaded
    busy: Chunk | None = None
    running: bool = False  # the worker has reported starting ``busy``
    started: float = 0.0  # time.monotonic() when it did


class _PoolSession(Session):
    def __init__(self, pool: ProcessPoolExecutor, fn: TaskFunction, payload: Any):
        self._pool = pool
        self._blob = _pickle_task(fn, payload)
        self._token = uuid.uuid4().hex
        self.capacity = pool.workers

    def submit(self, chunk: Chunk) -> None:
        while True:
            worker = self._pool._idle_worker()
            try:
                if worker.token != self._token:
                    worker.conn.send(("setup", self._blob))
                    worker.token = self._token
                worker.conn.send(("run", chunk))
            except (BrokenPipeError, EOFError, OSError):
                self._pool._discard(worker)  # died while idle: not this chunk's fault, try another
                continue
            worker.busy, worker.running = chunk, False
            return

    def wait(self) -> list[ChunkOutcome | WorkerLost]:
        while True:
            busy = [w for w in self._pool._workers if w.busy is not None]
            if not busy:
                raise RuntimeError("wait() called with no chunk outstanding")
            # A chunk's clock starts when its worker says it started it: starting a fresh worker process
            # and loading the task (imports) must not count against the chunk timeout.
            timeout = self._pool.chunk_timeout
            running = [w.started for w in busy if w.running]
            remaining = None if timeout is None or not running else max(0.0, min(running) + timeout - time.monotonic())
            ready = set(multiprocessing.connection.wait([w.conn for w in busy] + [w.process.sentinel for w in busy],
                                                        timeout=remaining))
            now = time.monotonic()
            outcomes: list[ChunkOutcome | WorkerLost] = []
            for worker in busy:
                if worker.conn in ready or worker.process.sentinel in ready:
                    outcome = self._collect(worker)
                    if outcome is not None:
                        outcomes.append(outcome)
                elif timeout is not None and worker.running and now - worker.started > timeout:
                    outcomes.append(self._time_out(worker))
            if outcomes:
                return outcomes

    def _time_out(self, worker: _PoolWorker) -> WorkerLost:
        """Kill a worker whose chunk ran past the pool's ``chunk_timeout`` (hung solver, endless loop)."""
        chunk = worker.busy
        assert chunk is not None
        self._pool._discard(worker)
        return WorkerLost(chunk.index, f"chunk {chunk.index} ran longer than the {self._pool.chunk_timeout:g} s "
                                       f"chunk timeout; its worker process {worker.process.pid} was killed")

    def _collect(self, worker: _PoolWorker) -> ChunkOutcome | WorkerLost | None:
        """Read a busy worker whose pipe or process sentinel is ready: its outcome, or None for a
        mere "started" note."""
        chunk = worker.busy
        assert chunk is not None
        try:
            # A result may already be in the pipe even if the process has since exited.
            while worker.conn.poll():
                message = worker.conn.recv()
                if isinstance(message, ChunkOutcome):
                    worker.busy, worker.running = None, False
                    return message
                worker.running, worker.started = True, time.monotonic()  # the chunk's clock starts now
            if worker.process.is_alive():
                return None
        except (EOFError, OSError):
            pass  # the worker died before or while sending its result
        except Exception as exc:  # complete message that cannot be unpickled here: not worth a retry
            worker.busy, worker.running = None, False
            return ChunkOutcome(chunk.index, False, None, type(exc).__name__,
                                f"could not read the chunk's result from its worker: {exc}",
                                traceback.format_exc(), float("nan"), f"pid {worker.process.pid}")
        worker.process.join(timeout=5)
        code = worker.process.exitcode
        self._pool._discard(worker)
        return WorkerLost(chunk.index, f"worker process {worker.process.pid} died (exit code {code}) "
                                       f"while running chunk {chunk.index}")

    def abandon(self) -> None:
        """Kill workers still running this session's chunks (their results are no longer wanted)."""
        for worker in list(self._pool._workers):
            if worker.busy is not None:
                worker.process.kill()
                self._pool._discard(worker)


class ProcessPoolExecutor(Executor):
    """Run chunks on ``workers`` local worker processes started with ``spawn`` (or ``forkserver``).

    Each worker runs one chunk at a time, so a worker that dies is attributed to exactly one chunk,
    which the engine retries; the other workers carry on and the dead one is replaced. The task and
    payload are sent to each worker once per campaign, not once per chunk.

    Parameters
    ----------
    workers : int
        Number of worker processes (at least 1).
    start_method : {"spawn", "forkserver"}
        Multiprocessing start method. ``fork`` is refused: forking a process that holds threads
        (Dask, BLAS, tqdm's monitor) can deadlock.
    chunk_timeout : float or None
        Seconds a chunk may run before its worker is killed and the chunk treated like one whose worker
        died (retried, then failed as ``"worker-lost"``). None: no limit.
    """

    def __init__(self, workers: int, start_method: str = "spawn", chunk_timeout: float | None = None):
        if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        if start_method not in ("spawn", "forkserver"):
            raise ValueError(f"start_method must be 'spawn' or 'forkserver', got {start_method!r}")
        if chunk_timeout is not None and not chunk_timeout > 0:
            raise ValueError(f"chunk_timeout must be a positive number of seconds or None, got {chunk_timeout!r}")
        self.workers = workers
        self.start_method = start_method
        self.chunk_timeout = chunk_timeout
        self._context = multiprocessing.get_context(start_method)
        self._workers: list[_PoolWorker] = []
        self._closed = False

    @property
    def description(self) -> str:
        limit = "" if self.chunk_timeout is None else f", chunk timeout {self.chunk_timeout:g} s"
        return f"process pool ({self.workers} workers, {self.start_method}{limit})"

    @contextmanager
    def session(self, fn: TaskFunction, payload: Any) -> Iterator[Session]:
        if self._closed:
            raise RuntimeError("this ProcessPoolExecutor has been closed")
        session = _PoolSession(self, fn, payload)
        try:
            yield session
        except BaseException:
            session.abandon()
            raise
        session.abandon()  # nothing is running after a complete campaign; this is a no-op then

    def _idle_worker(self) -> _PoolWorker:
        for worker in self._workers:
            if worker.busy is None and worker.process.is_alive():
                return worker
        for worker in [w for w in self._workers if w.busy is None]:
            self._discard(worker)  # every idle worker left is dead (killed, OOM): replace it
        if len(self._workers) >= self.workers:
            raise RuntimeError("all workers are busy; submit at most `capacity` chunks")
        return self._start_worker()

    def warm(self, fn: Callable[..., Any] | None = None, *args: Any) -> None:
        if self._closed:
            raise RuntimeError("this ProcessPoolExecutor has been closed")
        while len(self._workers) < self.workers:
            self._start_worker()
        if fn is None:
            return
        try:
            blob = pickle.dumps((fn, args), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # noqa: S110 - nothing to warm with; the campaign's own pickling reports errors
            return
        for worker in self._workers:
            try:
                worker.conn.send(("warm", blob))
            except (BrokenPipeError, EOFError, OSError):
                pass  # a dead worker is replaced when a chunk needs it

    def _start_worker(self) -> _PoolWorker:
        parent_conn, child_conn = self._context.Pipe(duplex=True)
        process = self._context.Process(
            target=_pool_worker_main, args=(child_conn,), name="formcert-campaign-worker", daemon=True
        )
        process.start()
        child_conn.close()  # so the parent sees EOF if the child dies
        worker = _PoolWorker(process, parent_conn)
        self._workers.append(worker)
        return worker

    def _discard(self, worker: _PoolWorker) -> None:
        if worker.process.is_alive():
            worker.process.kill()
        worker.process.join(timeout=5)
        worker.conn.close()
        self._workers.remove(worker)

    def close(self) -> None:
        """Stop the worker processes (politely, then by force after a few seconds)."""
        self._closed = True
        for worker in self._workers:
            try:
                worker.conn.send(("stop",))
            except (BrokenPipeError, EOFError, OSError):
                pass
        deadline = time.monotonic() + 5
        for worker in list(self._workers):
            worker.process.join(timeout=max(0.0, deadline - time.monotonic()))
            self._discard(worker)


# -------------------------------------------------------------------------------------------------- dask


class _DaskSession(Session):
    def __init__(self, client: Any, fn: TaskFunction, payload: Any, tasks_per_thread: int):
        from distributed import as_completed

        self._client = client
        self._fn = fn
        blob = _pickle_task(fn, payload)
        # Big payloads go to every worker once; small ones ride along with each task (which also keeps
        # them safe from the loss of the worker holding a scattered copy).
        self._payload = client.scatter([payload], broadcast=True, hash=False)[0] if len(blob) > _DASK_SCATTER_BYTES \
            else payload
        threads = sum(client.nthreads().values())
        self.capacity = max(2, tasks_per_thread * threads)
        self._futures: dict[Any, Chunk] = {}
        self._completed = as_completed(with_results=True, raise_errors=False)
        self._campaign = uuid.uuid4().hex[:12]

    def submit(self, chunk: Chunk) -> None:
        future = self._client.submit(
            _execute_chunk, self._fn, chunk, self._payload, True,
            key=f"formcert-chunk-{self._campaign}-{chunk.index}-{uuid.uuid4().hex[:8]}", pure=False,
        )
        self._futures[future] = chunk
        self._completed.add(future)

    def wait(self) -> list[ChunkOutcome | WorkerLost]:
        from distributed.scheduler import KilledWorker

        # as_completed fetches finished results on the client's event loop in the background, so this
        # thread does not pay a round trip to the cluster per chunk.
        outcomes: list[ChunkOutcome | WorkerLost] = []
        for future, value in self._completed.next_batch(block=True):
            chunk = self._futures.pop(future)
            if future.status == "finished":
                if isinstance(value, ChunkOutcome):
                    outcomes.append(value)
                else:  # its result was lost with a worker before it could be fetched
                    outcomes.append(WorkerLost(chunk.index, f"dask: result of {future.key} was lost ({value!r})"))
            elif future.status == "error":
                exc = future.exception()
                if isinstance(exc, KilledWorker):
                    outcomes.append(WorkerLost(chunk.index, f"dask: {exc}"))
                else:  # e.g. the task could not be unpickled on the worker
                    trace = "".join(traceback.format_exception(type(exc), exc, future.traceback()))
                    outcomes.append(ChunkOutcome(chunk.index, False, None, type(exc).__name__, str(exc),
                                                 trace, 0.0, "dask"))
            else:  # cancelled, e.g. the scheduler restarted
                outcomes.append(WorkerLost(chunk.index, f"dask: task {future.key} was {future.status}"))
            future.release()
        return outcomes

    def abandon(self) -> None:
        if self._futures:
            self._client.cancel(list(self._futures))
            self._futures.clear()


class DaskExecutor(Executor):
    """Run chunks on a Dask ``distributed`` cluster.

    Parameters
    ----------
    scheduler : str or distributed.Client or distributed cluster
        A scheduler address (``"tcp://HOST:PORT"``), an existing client (used as is and left open), or a
        cluster object such as ``distributed.LocalCluster`` (a client is opened on it and closed with
        the executor).
    tasks_per_thread : int
        Chunks kept queued per worker thread, so workers never wait for the next chunk.
    connect_timeout : float
        Seconds to wait for the scheduler at an address before giving up with a
        :class:`~verify.campaign.errors.CampaignInputError`.

    Notes
    -----
    The Dask scheduler itself reruns a task whose worker died, up to its
    ``distributed.scheduler.allowed-failures`` setting, before reporting ``KilledWorker``; those reruns
    are invisible to formcert. Only after ``KilledWorker`` does the engine retry the chunk and count it
    in ``CampaignResult.retried``. :meth:`local` starts a cluster with ``allowed-failures = 0`` so every
    worker death is counted by formcert.
    """

    def __init__(self, scheduler: Any, *, tasks_per_thread: int = 4, connect_timeout: float = 10.0):
        self._scheduler = scheduler
        self._connect_timeout = connect_timeout
        self._tasks_per_thread = tasks_per_thread
        self._client: Any = None
        self._owns_client = False
        self._owned_cluster: Any = None

    @classmethod
    def local(cls, n_workers: int = 2, threads_per_worker: int = 1, **cluster_kwargs: Any) -> DaskExecutor:
        """Start a ``LocalCluster`` of worker processes owned (and closed) by the returned executor."""
        import dask
        from distributed import LocalCluster

        with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=threads_per_worker, processes=True,
                                   dashboard_address=None, **cluster_kwargs)
        executor = cls(cluster)
        executor._owned_cluster = cluster
        return executor

    @property
    def client(self) -> Any:
        """The ``distributed.Client`` (opened on first use)."""
        if self._client is None:
            from distributed import Client

            if isinstance(self._scheduler, Client):
                self._client = self._scheduler
            else:
                try:
                    self._client = Client(self._scheduler, timeout=self._connect_timeout)
                except (OSError, TimeoutError) as exc:
                    if not isinstance(self._scheduler, str):
                        raise
                    # an unreachable address is a bad --scheduler flag, not a crash
                    raise CampaignInputError(f"--scheduler {self._scheduler}: cannot connect to a Dask scheduler "
                                     f"({type(exc).__name__}: {exc})") from None
                self._owns_client = True
        return self._client

    @property
    def description(self) -> str:
        if self._client is None and isinstance(self._scheduler, str):
            return f"dask {self._scheduler}"
        client = self.client
        nthreads = client.nthreads()
        return f"dask {client.scheduler.address} ({len(nthreads)} workers, {sum(nthreads.values())} threads)"

    @contextmanager
    def session(self, fn: TaskFunction, payload: Any) -> Iterator[Session]:
        session = _DaskSession(self.client, fn, payload, self._tasks_per_thread)
        try:
            yield session
        finally:
            session.abandon()

    def close(self) -> None:
        if self._client is not None and self._owns_client:
            self._client.close()
        self._client = None
        if self._owned_cluster is not None:
            self._owned_cluster.close()
            self._owned_cluster = None


# ----------------------------------------------------------------------------------------- CLI helpers


def make_executor(workers: int | None = None, scheduler: str | None = None) -> Executor:
    """Build the executor asked for by the ``--workers N`` / ``--scheduler ADDR`` command-line flags.

    Parameters
    ----------
    workers : int or None
        Number of local worker processes; None means run in-process.
    scheduler : str or None
        Address of a Dask scheduler, e.g. ``tcp://10.0.0.5:8786``.

    Returns
    -------
    Executor
        :class:`InProcessExecutor`, :class:`ProcessPoolExecutor` or :class:`DaskExecutor`; close it
        (or use it in a ``with`` block) when done.

    Raises
    ------
    CampaignInputError
        If both flags are given, ``workers`` is smaller than 1, or the address is empty.
    """
    if scheduler is not None and workers is not None:
        raise CampaignInputError("--workers and --scheduler are mutually exclusive (a Dask cluster sizes itself)")
    if scheduler is not None:
        if not scheduler.strip():
            raise CampaignInputError("--scheduler: empty scheduler address")
        return DaskExecutor(scheduler.strip())
    if workers is None:
        return InProcessExecutor()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise CampaignInputError(f"--workers: must be an integer >= 1, got {workers!r}")
    return ProcessPoolExecutor(workers)


def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--workers N`` and ``--scheduler ADDR`` to a verb's parser (see :func:`executor_from_args`)."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--workers", type=int, default=None, metavar="N",
                       help="run chunks on N local worker processes (default: in this process)")
    group.add_argument("--scheduler", default=None, metavar="ADDR",
                       help="run chunks on the Dask cluster whose scheduler is at ADDR (tcp://HOST:PORT)")


def executor_from_args(args: argparse.Namespace) -> Executor:
    """The executor for parsed ``--workers`` / ``--scheduler`` flags (see :func:`make_executor`)."""
    return make_executor(getattr(args, "workers", None), getattr(args, "scheduler", None))
