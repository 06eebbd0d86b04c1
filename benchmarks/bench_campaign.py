"""Campaign engine throughput and overhead.

Prints

* throughput (items/s) of a toy Monte Carlo campaign on 1 and 2 local worker processes, and the ratio
  (the speed-up from the second worker; at most ~2 and lower on a busy machine), with in-process for
  reference;
* the per-chunk overhead of the process pool and of the Dask path over the in-process path, measured in
  this same process with a task that does (almost) nothing;
* the simulator inside a Monte Carlo chunk (``sim.montecarlo``: every input profile and both loops in one
  batched simulation, observer included) against the same simulation alone (``bench_sim``'s measure):
  robot-steps per CPU-second and their ratio (target: within 1.5x).

Worker start-up is excluded (each executor is warmed up first): it is paid once per executor, not per
campaign. Run ``python benchmarks/bench_campaign.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from verify.campaign import DaskExecutor, InProcessExecutor, ProcessPoolExecutor, plan_chunks, run_campaign


def monte_carlo_task(chunk, payload):
    """Fraction of random planar formations of ``robots`` robots with all pairwise distances > ``d_min``."""
    rng = chunk.rng()
    positions = rng.random((chunk.size, payload["robots"], 2))
    gaps = np.linalg.norm(positions[:, :, None, :] - positions[:, None, :, :], axis=-1)
    gaps[:, np.arange(payload["robots"]), np.arange(payload["robots"])] = np.inf
    return {"separated": int((gaps.min(axis=(1, 2)) > payload["d_min"]).sum())}


def empty_task(chunk, payload):
    return {"index": chunk.index}


def timed(fn, payload, n_items, chunk_size, executor, repeats):
    """Best wall time of ``repeats`` runs (best-of filters out noise from other processes)."""
    best, result = float("inf"), None
    for _ in range(repeats):
        began = time.perf_counter()
        result = run_campaign(fn, payload, n_items, chunk_size, seed=1, executor=executor, progress=False)
        best = min(best, time.perf_counter() - began)
    assert result is not None and result.ok
    return best, result


def raw_dask_seconds(client, n_tasks, repeats):
    """Best time for Dask alone to run ``n_tasks`` trivial tasks (all submitted at once)."""
    best = float("inf")
    for _ in range(repeats):
        began = time.perf_counter()
        client.gather(client.map(empty_task, plan_chunks(n_tasks, 1, seed=1), [None] * n_tasks, pure=False))
        best = min(best, time.perf_counter() - began)
    return best


def montecarlo_chunk(quick: bool, composition: str | None = None) -> None:
    """Simulator throughput inside one Monte Carlo chunk against the plain batch simulation of its copies."""
    from pathlib import Path

    from hybrid.config import load_config
    from sim.batch import SimulationOptions, simulate
    from sim.montecarlo import ChunkPayload, MonteCarloOptions, montecarlo_chunk, validity_box
    from verify.campaign import plan_chunks as plan
    from verify.crosscheck.certified_regions import certified_campaign, load_composition

    root = Path(__file__).resolve().parents[1]
    formation = load_config(root / "examples" / "three_robots.yaml")
    runs = 100 if quick else 500
    duration = 5.0 if quick else 20.0
    opts = MonteCarloOptions(n_runs=runs, duration=duration, progress=False)
    ctrl = formation.controller("SB13")
    if composition:  # a `verify check-composition --json` report: certified domain, goals and input bounds
        regions, setups, _ = certified_campaign(formation, load_composition(composition, formation))
        region, setup = regions["SB13"], setups["SB13"]
    else:  # no stored report: the validity box and the config's inputs (the simulator's work is the same)
        region, setup = validity_box(formation, ctrl), None
    payload = ChunkPayload(formation, "SB13", region, validity_box(formation, ctrl), setup, opts)
    chunk = plan(runs, runs, seed=1)[0]
    montecarlo_chunk(plan(4, 4, seed=2)[0], payload)  # compile / warm up
    c0 = time.process_time()
    montecarlo_chunk(chunk, payload)
    mc_cpu = time.process_time() - c0
    copies = 2 * runs
    steps = int(round(duration * formation.sensors.rate))
    robot_steps = copies * len(formation.robots) * steps
    sim_opts = SimulationOptions(n_copies=copies, duration=duration, record=False, seed=1,
                                 fixed_controllers=(("R2", "SB12"), ("R3", "SB13")))
    c0 = time.process_time()
    simulate(formation, sim_opts, ekf_copies=np.arange(copies) >= runs)
    sim_cpu = time.process_time() - c0
    print(f"Monte Carlo chunk: {runs} runs x (ideal, EKF), {steps} samples, SB13 of three_robots")
    print(f"  inside the chunk  {robot_steps / mc_cpu:10.3g} robot-steps per CPU-second ({mc_cpu:.2f} s CPU)")
    print(f"  simulation alone  {robot_steps / sim_cpu:10.3g} robot-steps per CPU-second ({sim_cpu:.2f} s CPU)")
    print(f"  ratio chunk / simulation alone: {mc_cpu / sim_cpu:.2f}x (target <= 1.5x)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller campaigns (a few seconds in all)")
    parser.add_argument("--montecarlo-only", action="store_true", help="only the Monte Carlo chunk figures")
    parser.add_argument("--composition", help="check-composition --json report of three_robots (certified sets)")
    args = parser.parse_args()
    if args.montecarlo_only:
        montecarlo_chunk(args.quick, args.composition)
        return
    n_items = 40_000 if args.quick else 160_000
    chunk_size = 2_000
    overhead_chunks = 100 if args.quick else 400
    repeats = 2 if args.quick else 3
    payload = {"robots": 6, "d_min": 0.1}

    # the machine may be shared: the load says how much of the second core the second worker could get
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"{os.cpu_count()} CPUs, load average {load}")
    print(f"throughput: toy Monte Carlo, {n_items} items in chunks of {chunk_size}, best of {repeats}")
    inproc = InProcessExecutor()
    t_in, reference = timed(monte_carlo_task, payload, n_items, chunk_size, inproc, repeats)
    print(f"  in-process      {n_items / t_in:12,.0f} items/s  ({t_in:.2f} s)")
    rates = {}
    for workers in (1, 2):
        with ProcessPoolExecutor(workers) as pool:
            timed(monte_carlo_task, payload, chunk_size * workers, chunk_size, pool, 1)  # start the workers
            seconds, result = timed(monte_carlo_task, payload, n_items, chunk_size, pool, repeats)
        assert result.results == reference.results  # bit-identical whatever the worker count
        rates[workers] = n_items / seconds
        print(f"  {workers} worker(s)     {rates[workers]:12,.0f} items/s  ({seconds:.2f} s)")
    print(f"  ratio 2 workers / 1 worker: {rates[2] / rates[1]:.2f}")

    print(f"per-chunk overhead: empty task, {overhead_chunks} chunks of 1 item, best of {repeats}")
    t_base, _ = timed(empty_task, None, overhead_chunks, 1, inproc, repeats)
    print(f"  in-process      {1e6 * t_base / overhead_chunks:9.1f} us/chunk")
    with ProcessPoolExecutor(2) as pool:
        timed(empty_task, None, 2, 1, pool, 1)
        t_pool, _ = timed(empty_task, None, overhead_chunks, 1, pool, repeats)
    print(f"  process pool(2) {1e6 * t_pool / overhead_chunks:9.1f} us/chunk  "
          f"(+{1e6 * (t_pool - t_base) / overhead_chunks:.1f} over in-process)")
    began = time.perf_counter()
    with DaskExecutor.local(n_workers=2, threads_per_worker=1) as dask:
        started = time.perf_counter() - began
        timed(empty_task, None, 4, 1, dask, 1)
        t_dask, _ = timed(empty_task, None, overhead_chunks, 1, dask, repeats)
        seconds, result = timed(monte_carlo_task, payload, n_items, chunk_size, dask, 1)
        assert result.results == reference.results
        t_raw = raw_dask_seconds(dask.client, overhead_chunks, repeats)
    print(f"  dask local(2)   {1e6 * t_dask / overhead_chunks:9.1f} us/chunk  "
          f"(+{1e6 * (t_dask - t_base) / overhead_chunks:.1f} over in-process; cluster start {started:.1f} s)")
    print(f"  raw dask map+gather of the same tasks: {1e6 * t_raw / overhead_chunks:9.1f} us/task "
          "(Dask's own floor on this machine)")
    print(f"  dask local(2) toy Monte Carlo: {n_items / seconds:,.0f} items/s")
    montecarlo_chunk(args.quick, args.composition)


if __name__ == "__main__":
    main()
