"""Batch simulator vs a per-trajectory scipy ``solve_ivp`` loop, EKF in the loop, in one process.

Usage::

    .venv/bin/python benchmarks/bench_sim.py [--config examples/three_robots.yaml] [--copies 10000]
                                             [--loop-runs 5] [--duration 5]

Both sides run the identical sensing / EKF / supervisor / control code; they differ only in how the
unicycles are advanced: the batch takes fixed RK4 steps on all copies at once, the loop calls
``solve_ivp`` (RK45) for every copy and every sample. The loop is timed on ``--loop-runs`` runs and
its per-run time extrapolated to ``--copies`` runs (running 10^4 solve_ivp trajectories would take
hours). Agreement is checked on the same noise-free runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hybrid.config import load_config  # noqa: E402
from sim.batch import SimulationOptions, initial_poses, simulate  # noqa: E402


def _poses(formation, n, seed=0):
    rng = np.random.default_rng(seed)
    poses = initial_poses(formation, n)
    followers = [k for k, r in enumerate(formation.robots) if r.name != formation.reference.robot]
    poses[:, followers, :2] += rng.uniform(-0.2, 0.2, (n, len(followers), 2))
    return poses


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default=str(ROOT / "examples" / "three_robots.yaml"))
    parser.add_argument("--copies", type=int, default=10_000)
    parser.add_argument("--loop-runs", type=int, default=5)
    parser.add_argument("--duration", type=float, default=5.0)
    args = parser.parse_args(argv)
    formation = load_config(args.config)
    n_robots = len(formation.robots)
    steps = int(round(args.duration * formation.sensors.rate))
    opts = SimulationOptions(duration=args.duration, ekf=True, record=False, seed=1)
    print(f"config {Path(args.config).name}: {n_robots} robots, {steps} samples of 1/{formation.sensors.rate:g} s, "
          f"EKF on, {os.cpu_count()} CPUs")

    poses = _poses(formation, args.copies)
    simulate(formation, dataclasses.replace(opts, duration=0.2, n_copies=8), poses0=poses[:8])  # warm-up
    t0, c0 = time.perf_counter(), time.process_time()
    simulate(formation, dataclasses.replace(opts, n_copies=args.copies), poses0=poses)
    batch_time, batch_cpu = time.perf_counter() - t0, time.process_time() - c0
    robot_steps = args.copies * n_robots * steps
    # on a shared machine wall time includes waiting for the CPU; process time is what we used
    print(f"batch RK4:      {args.copies} runs in {batch_time:.2f} s wall / {batch_cpu:.2f} s CPU -> "
          f"{robot_steps / batch_time:.3g} robot-steps/s wall, {robot_steps / batch_cpu:.3g} per CPU-second")

    t0, c0 = time.perf_counter(), time.process_time()
    for n in range(args.loop_runs):
        simulate(formation, dataclasses.replace(opts, n_copies=1, integrator="solve_ivp"), poses0=poses[n:n + 1])
    loop_per_run = (time.perf_counter() - t0) / args.loop_runs
    loop_cpu_per_run = (time.process_time() - c0) / args.loop_runs
    loop_total = loop_per_run * args.copies
    print(f"solve_ivp loop: {loop_per_run:.3f} s wall / {loop_cpu_per_run:.3f} s CPU per run ({args.loop_runs} runs "
          f"timed) -> {n_robots * steps / loop_per_run:.3g} robot-steps/s; {args.copies} runs would take "
          f"{loop_total:.0f} s")
    print(f"speed-up: {loop_total / batch_time:.0f}x wall, {loop_cpu_per_run * args.copies / batch_cpu:.0f}x CPU")

    # same runs, no noise: the two integrators must agree
    quiet = dataclasses.replace(formation, sensors=dataclasses.replace(formation.sensors, range_noise=0.0,
                                                                       bearing_noise=0.0, dropout=0.0))
    k = min(args.loop_runs, 3)
    a = simulate(quiet, dataclasses.replace(opts, n_copies=k), poses0=poses[:k])
    diffs = []
    for n in range(k):
        b = simulate(quiet, dataclasses.replace(opts, n_copies=1, integrator="solve_ivp"), poses0=poses[n:n + 1])
        diffs.append(np.abs(a.final_poses[n] - b.final_poses[0]).max())
    print(f"agreement batch RK4 vs solve_ivp on {k} noise-free runs: max |pose difference| {max(diffs):.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
