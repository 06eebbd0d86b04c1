"""Running a sweep: one composition check (and optional Monte Carlo) per point, through a campaign."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

from hybrid.config import ConfigError
from verify.campaign import (
    ChunkOutcome,
    ChunkStore,
    Executor,
    Session,
    campaign_parameters,
    run_campaign,
)
from verify.composition import check_composition

from .design import point_config
from .spec import CAMPAIGN_STREAM, PointResult, SweepDesign, SweepPayload, SweepResult

# ------------------------------------------------------------------------------------------ per point


def evaluate_point(chunk, payload: SweepPayload) -> PointResult:
    """The campaign task: check one point (``chunk.start``). Top level so that workers can import it.

    An invalid point config is a result (``status="invalid"``), not an error; anything the check raises
    propagates, so the engine records it as a failed chunk and a resumed sweep tries the point again.
    """
    began = time.perf_counter()
    point = payload.points[chunk.start]
    try:
        formation = point_config(payload, point)
    except ConfigError as exc:
        return PointResult(point.index, point.values, "invalid", f"{exc.key or '<root>'}: {exc.reason}",
                           seconds=time.perf_counter() - began)
    options = replace(payload.options, seed=formation.seed)
    report = check_composition(formation, payload.config, options)
    rows = tuple((r.id, r.verdict, None if r.margin is None else float(r.margin), bool(r.required))
                 for r in report.rows)
    montecarlo = {}
    if payload.montecarlo_runs > 0:
        # the point's own stream, so its Monte Carlo runs do not depend on which points ran before it
        mc_seed = int(chunk.seed_sequence().generate_state(1)[0])
        montecarlo = _montecarlo(formation, report, payload.montecarlo_runs, payload.montecarlo_duration, mc_seed)
    sampled = tuple((name, loop["sampled_loop"]["verdict"], loop.get("t_star"))
                    for name, loop in getattr(report, "loops", {}).items() if loop.get("sampled_loop") is not None)
    return PointResult(point.index, point.values, "ok", "", bool(report.ok), rows, formation.seed, montecarlo,
                       time.perf_counter() - began, sampled)


def _montecarlo(formation, report, runs: int, duration: float, seed: int) -> dict:
    """Monte Carlo cross-check of the point's certified domains (in this worker, in-process)."""
    from sim.montecarlo import MonteCarloOptions
    from verify.crosscheck.certified_regions import certified_campaign, sets_from_results
    from verify.crosscheck.montecarlo import run_montecarlo

    regions, setups, _notes = certified_campaign(formation, sets_from_results(report.controllers))
    options = MonteCarloOptions(n_runs=runs, seed=seed, duration=duration, progress=False)
    result = run_montecarlo(formation, options, regions, setups)
    per = {r.controller: {"certified": r.certified, "alarms": r.alarm_count, "success": r.success_fraction}
           for r in result.reports}
    successes = [r.success_fraction for r in result.reports if r.certified and r.success_fraction is not None]
    return {"runs": runs, "seed": seed, "duration": duration, "alarms": result.alarm_count,
            "success_min": min(successes) if successes else None, "controllers": per}


# ------------------------------------------------------------------------------------------ running


class _ProgressSession(Session):
    def __init__(self, inner: Session, on_outcome: Callable[[Any], None]):
        self._inner, self._on_outcome = inner, on_outcome
        self.capacity = inner.capacity

    def submit(self, chunk) -> None:
        self._inner.submit(chunk)

    def wait(self):
        outcomes = self._inner.wait()
        for outcome in outcomes:
            self._on_outcome(outcome)
        return outcomes


class _ProgressExecutor(Executor):
    """Wraps an executor to report each point as it comes back (the engine only draws a tty bar)."""

    def __init__(self, inner: Executor, on_outcome: Callable[[Any], None]):
        self._inner, self._on_outcome = inner, on_outcome

    @property
    def description(self) -> str:
        return self._inner.description

    @contextmanager
    def session(self, fn, payload) -> Iterator[Session]:
        with self._inner.session(fn, payload) as inner:
            yield _ProgressSession(inner, self._on_outcome)


def make_payload(design: SweepDesign, montecarlo_runs: int = 0, montecarlo_duration: float = 30.0) -> SweepPayload:
    return SweepPayload(design.config, design.base, design.axes, design.points, design.options,
                        int(montecarlo_runs), float(montecarlo_duration))


def open_store(design: SweepDesign, payload: SweepPayload, directory: str | Path) -> tuple[ChunkStore, int]:
    """Bind the store to this sweep (refusing another sweep's store) and count the points already in it."""
    store = ChunkStore(directory)
    params = campaign_parameters(evaluate_point, payload, len(design.points), 1, design.seed, (CAMPAIGN_STREAM,))
    store.open(params)
    return store, len(store.load(len(design.points)))


def describe_point(design: SweepDesign, result: PointResult) -> str:
    values = ", ".join(f"{k}={v:.6g}" for k, v in result.values)
    if result.status == "invalid":
        return f"({values}): invalid config: {result.reason}"
    if result.status == "error":
        return f"({values}): ERROR {result.reason}"
    verdict = "CERTIFIED" if result.ok else "NOT CERTIFIED"
    mc = ""
    if result.montecarlo:
        mc = f"; Monte Carlo {result.montecarlo['alarms']} alarm(s)"
    return (f"({values}): {verdict}, {result.count('CERTIFIED', True)}/{result.required_total} required certified"
            f"{mc}, {result.seconds:.1f} s")


def run_sweep(design: SweepDesign, executor: Executor, store_dir: str | Path | None,
              montecarlo_runs: int = 0, montecarlo_duration: float = 30.0,
              say: Callable[[str], None] | None = None) -> SweepResult:
    """Run every point of ``design`` on ``executor``, one point per chunk, resuming from ``store_dir``.

    Parameters
    ----------
    design : SweepDesign
    executor : verify.campaign.Executor
        Not closed here.
    store_dir : path or None
        The campaign store (a directory of its own); None runs without one (nothing resumes).
    montecarlo_runs : int
        Monte Carlo runs per controller per point (0: no Monte Carlo).
    montecarlo_duration : float
        Simulated seconds per Monte Carlo run.
    say : callable, optional
        Receives one progress line per finished point.

    Returns
    -------
    SweepResult
    """
    payload = make_payload(design, montecarlo_runs, montecarlo_duration)
    n = len(design.points)
    store = None
    already = 0
    if store_dir is not None:
        store, already = open_store(design, payload, store_dir)
    done = [already]

    def on_outcome(outcome) -> None:
        if say is None or (isinstance(outcome, ChunkOutcome) and outcome.interrupted):
            return
        if not isinstance(outcome, ChunkOutcome):  # a worker died: the engine retries the point
            say(f"point {outcome.index + 1}/{n}: {outcome.reason}")
            return
        done[0] += 1
        point = design.points[outcome.index]
        if outcome.ok:
            text = describe_point(design, outcome.value)
        else:
            text = describe_point(design, PointResult(point.index, point.values, "error",
                                                      f"{outcome.error_type}: {outcome.message}"))
        say(f"point {outcome.index + 1}/{n} [{done[0]}/{n} done] {text}")

    if say is not None and already:
        say(f"resuming: {already} of {n} points already in {store_dir}")
    campaign = run_campaign(evaluate_point, payload, n_items=n, chunk_size=1, seed=design.seed,
                            executor=_ProgressExecutor(executor, on_outcome), store=store, progress=False,
                            spawn_prefix=(CAMPAIGN_STREAM,))
    errors = {e.index: e for e in campaign.errors}
    points = []
    for point, value in zip(design.points, campaign.results, strict=True):
        if point.index in errors:
            e = errors[point.index]
            points.append(PointResult(point.index, point.values, "error", f"{e.kind}: {e.error_type}: {e.message}",
                                      seconds=campaign.chunk_seconds[point.index]))
        else:
            points.append(value)
    computed = sum(1 for a in campaign.attempts if a > 0)
    return SweepResult(design, tuple(points), campaign, int(montecarlo_runs), computed)
