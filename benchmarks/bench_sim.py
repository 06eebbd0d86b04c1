"""Batch simulator throughput (robot-steps/s, EKF on and off) and against a per-trajectory scipy ``solve_ivp`` loop.

Usage::

    .venv/bin/python benchmarks/bench_sim.py [--config examples/three_robots.yaml] [--copies 10000]
                                             [--loop-runs 5] [--duration 5] [--sizes 1000,10000]
                                             [--blocks 1024,2048,4096,8192,16384] [--threads 1,2]
                                             [--repeats 2] [--profile] [--quick]

Everything is timed in this one process, each configuration ``--repeats`` times (best kept), wall and
CPU (process) time: on a shared machine wall time includes waiting for a core, CPU time does not.

1. the numpy floor of this machine: ns per element of one in-cache ufunc (``out=``), of ``sin``, of a
   standard normal draw, and the DRAM copy bandwidth -- what bounds a numpy-only simulator;
2. robot-steps/s for several batch sizes, EKF on and off;
3. the cache block size (``SimulationOptions.block_size``) and threads (``SimulationOptions.threads``);
4. with ``--profile``: where the time of one sample goes (exclusive CPU time per phase);
5. the baseline: the identical sensing / EKF / supervisor / control code with the unicycles advanced by
   ``solve_ivp`` (RK45) per copy and per sample, timed on ``--loop-runs`` runs and extrapolated to
   ``--copies`` runs (10^4 solve_ivp trajectories would take hours), and the speed-up over it;
6. agreement of the two integrators on the same noise-free runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import sim.batch as batch_mod  # noqa: E402
import sim.block_loops as blocks_mod  # noqa: E402
import sim.kinds.sdoc as sdoc_mod  # noqa: E402
from hybrid.config import load_config  # noqa: E402
from sim.batch import SimulationOptions, initial_poses, simulate  # noqa: E402
from sim.supervisor import Supervisor  # noqa: E402


def _poses(formation, n, seed=0):
    rng = np.random.default_rng(seed)
    poses = initial_poses(formation, n)
    followers = [k for k, r in enumerate(formation.robots) if r.name != formation.reference.robot]
    poses[:, followers, :2] += rng.uniform(-0.2, 0.2, (n, len(followers), 2))
    return poses


def _timed(fn, repeats):
    """Best (wall, cpu) of ``repeats`` calls."""
    wall = cpu = np.inf
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu


def _floor(block: int):
    """ns per element: an in-cache ufunc, sin, a normal draw; DRAM copy bandwidth in GB/s."""
    rng = np.random.default_rng(0)
    a, b, o = rng.random(block), rng.random(block), np.empty(block)

    def per(fn, n, inner=50):
        return _timed(lambda: [fn() for _ in range(inner)], 5)[1] / inner / n * 1e9

    add = per(lambda: np.add(a, b, out=o), block)
    sin = per(lambda: np.sin(a, out=o), block, 10)
    normal = per(lambda: rng.standard_normal(out=o), block, 10)
    big = np.ones(1 << 24)  # 128 MiB
    dst = np.empty_like(big)
    copy_s = _timed(lambda: np.copyto(dst, big), 3)[0]
    return add, sin, normal, 2 * big.nbytes / copy_s / 1e9


def _census(formation, n=2000):
    """Element operations (numpy calls x elements) per filter of the EKF loop and per copy-sample of the RK4 loop.

    Both loops call numpy only through module-level ``np.<ufunc>(..., out=)``; a counting stand-in for
    ``np`` in their modules counts them (restored afterwards).
    """
    import types

    from sim import ekf as ekf_mod

    counts = {"elements": 0}

    class Counting(types.ModuleType):
        def __getattr__(self, name):
            attr = getattr(np, name)
            if not isinstance(attr, np.ufunc):
                return attr

            def counted(*a, **kw):
                r = attr(*a, **kw)
                counts["elements"] += np.size(kw.get("out", r))
                return r

            return counted

    rng = np.random.default_rng(0)
    X, P = rng.standard_normal((5, n)), np.abs(rng.standard_normal((15, n)))
    saved = ekf_mod.np, blocks_mod.np
    try:
        ekf_mod.np = blocks_mod.np = Counting("np")
        ekf_mod.ComponentWork(n).step(X, P, rng.random(n), rng.random(n), 0.1, 1 / 30, np.full(5, 1e-4),
                                      rng.random(n) + 1, rng.random(n), np.ones(n, bool), 1e-4, 1e-4,
                                      outputs=np.empty((4, n)), totals=np.empty(n))
        ekf_ops, counts["elements"] = counts["elements"] / n, 0
        plan = batch_mod._Plan(formation, {})
        poses = initial_poses(formation, n)
        trig = (np.cos(poses[..., 2]), np.sin(poses[..., 2]))
        vw = np.full((n, plan.R), 0.1)
        blocks_mod.HeldRK4(plan.R, n)(plan, 0.0, poses, 1 / (30 * formation.simulation.substeps),
                                      formation.simulation.substeps, vw, vw, trig)
        rk4_ops = counts["elements"] / n
    finally:
        ekf_mod.np, blocks_mod.np = saved
    return ekf_ops, rk4_ops


class _PhaseProfiler:
    """Exclusive CPU time of the simulator's phases (wrapping their functions for one run)."""

    def __init__(self):
        self.times = defaultdict(float)
        self._stack = []
        self._saved = []

    def wrap(self, owner, name, label):
        fn = getattr(owner, name)
        self._saved.append((owner, name, fn))
        prof = self

        def wrapped(*args, **kwargs):
            t0 = time.process_time()
            prof._stack.append(0.0)
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = time.process_time() - t0
                children = prof._stack.pop()
                prof.times[label] += elapsed - children
                if prof._stack:
                    prof._stack[-1] += elapsed

        setattr(owner, name, wrapped)

    def __enter__(self):
        b = batch_mod
        self.wrap(b, "observe_pairs", "sensor model (camera, its random draws)")
        self.wrap(b, "_obstacle_clearance", "obstacle distances (guards)")
        self.wrap(sdoc_mod, "nearest_obstacle", "obstacle distance and tangent (SDoC)")
        self.wrap(blocks_mod.ThreadedBank, "step", "EKF predict + update + outputs")
        self.wrap(blocks_mod.HeldRK4, "__call__", "RK4 stages (held controls)")
        self.wrap(b, "_integrate", "RK4 stages (true-state loop)")
        self.wrap(b, "_controls", "controllers")
        self.wrap(Supervisor, "select", "supervisor guards")
        return self

    def __exit__(self, *exc):
        for owner, name, fn in reversed(self._saved):
            setattr(owner, name, fn)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default=str(ROOT / "examples" / "three_robots.yaml"))
    parser.add_argument("--copies", type=int, default=10_000)
    parser.add_argument("--loop-runs", type=int, default=5)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--sizes", default="1000,10000", help="batch sizes of the throughput table")
    parser.add_argument("--blocks", default="1024,2048,4096,8192,16384", help="cache block sizes to try")
    parser.add_argument("--threads", default="1,2", help="thread counts to try")
    parser.add_argument("--repeats", type=int, default=2, help="timings per configuration (best kept)")
    parser.add_argument("--profile", action="store_true", help="per-phase CPU time of one sample")
    parser.add_argument("--quick", action="store_true", help="smoke run: tiny sizes, no sweeps")
    args = parser.parse_args(argv)
    if args.quick:
        args.copies, args.sizes, args.blocks, args.threads = 200, "200", "128", "1"
        args.loop_runs, args.duration, args.repeats = 1, 1.0, 1
    formation = load_config(args.config)
    n_robots = len(formation.robots)
    steps = int(round(args.duration * formation.sensors.rate))
    opts = SimulationOptions(duration=args.duration, ekf=True, record=False, seed=1)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"config {Path(args.config).name}: {n_robots} robots, {steps} samples of 1/{formation.sensors.rate:g} s, "
          f"{os.cpu_count()} CPUs, load average {load:.1f}; best of {args.repeats}")

    block = int(args.blocks.split(",")[0]) if args.quick else batch_mod._DEFAULT_BLOCK
    add, sin, normal, bw = _floor(block * n_robots)
    print(f"numpy floor: {add:.2f} ns per element of an in-cache ufunc (out=), sin {sin:.1f} ns, standard normal "
          f"{normal:.1f} ns; DRAM copy {bw:.1f} GB/s")

    ekf_ops, rk4_ops = _census(formation)
    n_pairs = len(batch_mod._Plan(formation, {}).pairs)
    hot = ekf_ops * n_pairs + rk4_ops
    print(f"element operations per copy-sample: EKF {ekf_ops:.0f} per filter x {n_pairs} filters, RK4 {rk4_ops:.0f}; "
          f"at {add:.2f} ns each these two loops alone take >= {hot * add:.0f} ns per copy-sample, i.e. "
          f"<= {n_robots / (hot * add * 1e-9):.3g} robot-steps/s per core ({24 * hot / 1e3:.0f} kB streamed "
          "through the cache per copy-sample)")

    poses_all = _poses(formation, max([args.copies, *map(int, args.sizes.split(","))]))
    simulate(formation, dataclasses.replace(opts, duration=0.2, n_copies=8), poses0=poses_all[:8])  # warm-up

    def run(n, **kw):
        o = dataclasses.replace(opts, n_copies=n, **kw)
        return _timed(lambda: simulate(formation, o, poses0=poses_all[:n]), args.repeats)

    print("\nthroughput (robot-steps/s = copies x robots x samples / time), compiled kernel (sim.kernels) against "
          "the numpy reference path measured here:")
    main_cpu = {}
    for ekf in (True, False):
        for n in map(int, args.sizes.split(",")):
            rs = n * n_robots * steps
            wall_np, cpu_np = run(n, ekf=ekf, kernel="numpy")
            wall, cpu = run(n, ekf=ekf)
            main_cpu[(ekf, n)] = (wall, cpu)
            print(f"  EKF {'on ' if ekf else 'off'} {n:>7} copies: numba {rs / cpu:9.3g} per CPU-second "
                  f"({rs / wall:9.3g} wall, {cpu / (n * (steps + 1)) * 1e9:.0f} ns CPU per copy-sample); numpy "
                  f"{rs / cpu_np:9.3g} per CPU-second; kernel / numpy = {cpu_np / cpu:.2f}x CPU, "
                  f"{wall_np / wall:.2f}x wall")

    n = args.copies
    rs = n * n_robots * steps
    if not args.quick:
        print(f"\ncache block size, EKF on, {n} copies (results are identical for every block size):")
        best = None
        for b in map(int, args.blocks.split(",")):
            wall, cpu = run(n, block_size=b)
            print(f"  block {b:>6}: {rs / wall:9.3g} wall, {rs / cpu:9.3g} per CPU-second")
            if best is None or cpu < best[1]:
                best = (b, cpu)
        print(f"  best block size: {best[0]} ({rs / best[1]:.3g} robot-steps per CPU-second)")
        print(f"threads, EKF on, {n} copies (wall time is what 2 threads can gain; CPU time sums both):")
        for th in map(int, args.threads.split(",")):
            wall, cpu = run(n, threads=th)
            print(f"  threads {th}: {rs / wall:9.3g} robot-steps/s wall ({rs / cpu:.3g} per CPU-second)")

    if args.profile:
        for ekf in (True, False):
            o = dataclasses.replace(opts, n_copies=n, ekf=ekf)
            with _PhaseProfiler() as prof:
                c0 = time.process_time()
                simulate(formation, o, poses0=poses_all[:n])
                total = time.process_time() - c0
            samples = n * (steps + 1)
            print(f"\nprofile, EKF {'on' if ekf else 'off'}, {n} copies: {total / samples * 1e9:.0f} ns CPU per "
                  "copy-sample (exclusive time per phase)")
            rest = total - sum(prof.times.values())
            for label, t in sorted([*prof.times.items(), ("rest of the sample loop", rest)], key=lambda kv: -kv[1]):
                print(f"  {label:42s} {t / samples * 1e9:6.0f} ns {100 * t / total:5.1f}%")

    key = (True, n) if (True, n) in main_cpu else None
    batch_time, batch_cpu = main_cpu[key] if key else run(n, ekf=True)
    print(f"\nbatch RK4:      {n} runs in {batch_time:.2f} s wall / {batch_cpu:.2f} s CPU -> "
          f"{rs / batch_time:.3g} robot-steps/s wall, {rs / batch_cpu:.3g} per CPU-second (EKF on)")
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(args.loop_runs):
        simulate(formation, dataclasses.replace(opts, n_copies=1, integrator="solve_ivp"), poses0=poses_all[k:k + 1])
    loop_per_run = (time.perf_counter() - t0) / args.loop_runs
    loop_cpu_per_run = (time.process_time() - c0) / args.loop_runs
    loop_total = loop_per_run * n
    print(f"solve_ivp loop: {loop_per_run:.3f} s wall / {loop_cpu_per_run:.3f} s CPU per run ({args.loop_runs} runs "
          f"timed) -> {n_robots * steps / loop_per_run:.3g} robot-steps/s; {n} runs would take {loop_total:.0f} s")
    print(f"speed-up: {loop_total / batch_time:.0f}x wall, {loop_cpu_per_run * n / batch_cpu:.0f}x CPU")

    # same runs, no noise: the two integrators must agree
    quiet = dataclasses.replace(formation, sensors=dataclasses.replace(formation.sensors, range_noise=0.0,
                                                                       bearing_noise=0.0, dropout=0.0))
    k = min(args.loop_runs, 3)
    a = simulate(quiet, dataclasses.replace(opts, n_copies=k), poses0=poses_all[:k])
    diffs = []
    for m in range(k):
        b = simulate(quiet, dataclasses.replace(opts, n_copies=1, integrator="solve_ivp"), poses0=poses_all[m:m + 1])
        diffs.append(np.abs(a.final_poses[m] - b.final_poses[0]).max())
    print(f"agreement batch RK4 vs solve_ivp on {k} noise-free runs: max |pose difference| {max(diffs):.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
