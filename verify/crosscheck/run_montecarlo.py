"""Run a whole-run Monte Carlo campaign (:mod:`sim.run_montecarlo`) on any executor (:mod:`verify.campaign`).

Chunk ``c`` draws from ``SeedSequence(seed, spawn_key=(c,))`` (:func:`sim.run_montecarlo.chunk_generator`), so
the rows are identical in-process, on local workers or on a Dask cluster, and any run is re-simulated from
``(seed, chunk size, run)`` alone (:func:`sim.run_montecarlo.reproduce_run`).
"""

from __future__ import annotations

from hybrid.formation import Formation
from sim.run_montecarlo import (
    GoalTarget,
    RunChunkPayload,
    RunMonteCarloOptions,
    RunMonteCarloResult,
    combine,
    run_chunk,
)
from verify.campaign import Executor, run_campaign

__all__ = ["run_whole_montecarlo"]


def run_whole_montecarlo(formation: Formation, targets: tuple[GoalTarget, ...], certified: bool,
                         options: RunMonteCarloOptions = RunMonteCarloOptions(), executor: Executor | None = None,
                         progress: bool = False) -> RunMonteCarloResult:
    """Simulate ``options.n_runs`` initial states of the whole hybrid system and check each run.

    Parameters
    ----------
    formation : Formation
        The formation, run under its own switching rules.
    targets : tuple of GoalTarget
        The desired mode's followers' certified goals (what "reached" means).
    certified : bool
        Whether the run claim is CERTIFIED: then a failing ideal run is a soundness alarm.
    options : RunMonteCarloOptions
        Runs, seed, duration, chunk size, EKF variant.
    executor : verify.campaign.Executor, optional
        Where the chunks run (default in-process); the results do not depend on it.
    progress : bool
        A progress bar on stderr (when it is a terminal).

    Returns
    -------
    RunMonteCarloResult
    """
    payload = RunChunkPayload(formation, tuple(targets), certified, options)
    campaign = run_campaign(run_chunk, payload, n_items=options.n_runs, chunk_size=options.chunk, seed=options.seed,
                            executor=executor, progress=progress)
    campaign.raise_for_failures()
    return combine(campaign.results, payload)
