"""Run a Monte Carlo campaign of every selected controller on any executor (:mod:`verify.campaign`).

The simulator side (sampling, batched runs, scores) is :mod:`sim.montecarlo` and :mod:`sim.montecarlo_report`;
this module cuts each controller's runs into chunks and hands them to :func:`verify.campaign.run_campaign`:
chunk ``c`` of the ``k``-th controller draws from ``Generator(PCG64(SeedSequence(seed, spawn_key=(k, c))))``
(``spawn_prefix=(k,)``), so results are identical whatever the executor and a run is reproduced from
``(seed, controller, chunk, index)`` alone (:func:`sim.montecarlo.reproduce_alarm`).
"""

from __future__ import annotations

import sys

from hybrid.formation import Formation
from sim.montecarlo import (
    ChunkPayload,
    ControllerSetup,
    MonteCarloOptions,
    auto_chunk_size,
    default_region,
    montecarlo_chunk,
    montecarlo_controllers,
    outer_region,
)
from sim.montecarlo_report import MonteCarloResult, montecarlo_result, score_controller
from sim.regions import SampleRegion
from verify.campaign import Executor, run_campaign

__all__ = ["run_montecarlo"]


def run_montecarlo(formation: Formation, options: MonteCarloOptions | None = None,
                   regions: dict[str, SampleRegion] | None = None, setups: dict[str, ControllerSetup] | None = None,
                   executor: Executor | None = None) -> MonteCarloResult:
    """Run the campaign for every selected controller (see :mod:`sim.montecarlo`).

    Parameters
    ----------
    formation : Formation
        The formation model.
    options : MonteCarloOptions, optional
        Campaign options (number of runs, seed, horizon, tolerances, ...).
    regions : dict of str to SampleRegion, optional
        Region to sample per controller (default: :func:`sim.montecarlo.default_region`, not certified).
    setups : dict of str to ControllerSetup, optional
        Certified goal, leader goals and reference input bounds per controller
        (see :func:`verify.crosscheck.certified_regions.certified_campaign`).
    executor : verify.campaign.Executor, optional
        Where chunks run (default in-process); results are identical on every executor.

    Returns
    -------
    MonteCarloResult
    """
    opts = options or MonteCarloOptions()
    regions = dict(regions or {})
    setups = dict(setups or {})
    selected = montecarlo_controllers(formation, opts, regions)
    reports = []
    chunk_size = opts.chunk_size or auto_chunk_size(opts.n_runs)
    for c_index, ctrl in enumerate(selected):
        region = regions.get(ctrl.name) or default_region(formation, ctrl)
        outer = outer_region(formation, ctrl, region, opts)
        if opts.progress:
            sys.stderr.write(f"{ctrl.name}: {opts.n_runs} runs ({region.source})\n")
            sys.stderr.flush()
        payload = ChunkPayload(formation, ctrl.name, region, outer, setups.get(ctrl.name), opts)
        campaign = run_campaign(montecarlo_chunk, payload, n_items=opts.n_runs, chunk_size=chunk_size,
                                seed=opts.seed, executor=executor, progress=opts.progress,
                                spawn_prefix=(c_index,))
        campaign.raise_for_failures()
        reports.append(score_controller(formation, payload, c_index, campaign.results, campaign.wall_seconds,
                                        campaign.executor))
    return montecarlo_result(formation, opts, chunk_size, reports)
