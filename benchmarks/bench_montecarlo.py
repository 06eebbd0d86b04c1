"""`verify montecarlo` as a whole: CPU per chunk, the simulator's speed inside it, the projected wall time.

Usage::

    .venv/bin/python benchmarks/bench_montecarlo.py [--composition R.json] [-n 10000] [--controllers SB13,...]
                                                    [--sample-chunks 2] [--workers 2] [--quick]

Everything is measured in this one process, in CPU seconds (on a shared machine wall time includes waiting
for a core, CPU time does not):

1. the baseline: ``bench_sim``'s measure, one batched simulation of as many copies as a chunk simulates
   (the config's rules, the EKF on every copy), robot-steps per CPU-second;
2. ``--sample-chunks`` chunks of each controller of the campaign ``verify montecarlo CONFIG -n N`` would run
   (the same chunk size, payload and streams; ``sim.montecarlo.montecarlo_chunk``), their CPU time and the
   simulator's robot-steps per CPU-second inside them, as a ratio to the baseline (target: within 1.5x);
3. the fixed cost of the command (imports, the composition report, the regions) and the projected wall time
   of the whole campaign on ``--workers`` otherwise idle cores: fixed + (chunks x CPU per chunk) / workers
   (target: 10,000 runs per controller on 2 workers in <= 60 s). Chunks run on workers only: nothing here
   starts more than this one process.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hybrid.config import load_config  # noqa: E402
from sim.batch import SimulationOptions, initial_poses, simulate  # noqa: E402
from sim.montecarlo import (  # noqa: E402
    ChunkPayload,
    MonteCarloOptions,
    auto_chunk_size,
    montecarlo_chunk,
    montecarlo_controllers,
    outer_region,
    validity_box,
)
from verify.campaign import plan_chunks  # noqa: E402
from verify.crosscheck.certified_regions import certified_campaign, load_composition  # noqa: E402


def _fixed_cost(config: str, composition: str | None) -> float:
    """CPU seconds of ``verify montecarlo CONFIG -n 2`` (start-up, the report, the regions, two tiny chunks)."""
    cmd = [sys.executable, "-m", "verify", "montecarlo", config, "-n", "2", "--quiet", "--duration", "1"]
    cmd += ["--composition", composition] if composition else ["--default-regions"]
    t0 = time.time()
    proc = subprocess.run(["/usr/bin/time", "-f", "%U %S", *cmd], capture_output=True, text=True, cwd=ROOT)
    try:
        user, system = map(float, proc.stderr.strip().splitlines()[-1].split())
        return user + system
    except (ValueError, IndexError):
        return time.time() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default=str(ROOT / "examples" / "three_robots.yaml"))
    parser.add_argument("--composition", help="a `verify check-composition --json` report of the config")
    parser.add_argument("-n", "--runs", type=int, default=10_000, help="runs per controller of the campaign")
    parser.add_argument("--duration", type=float, default=None, help="seconds per run (default as the CLI's)")
    parser.add_argument("--controllers", default="", help="comma-separated subset (default: every SBC/SSC)")
    parser.add_argument("--sample-chunks", type=int, default=1, help="chunks timed per controller")
    parser.add_argument("--workers", type=int, default=2, help="workers of the projection")
    parser.add_argument("--quick", action="store_true", help="smoke run: 200 runs, 5 s each, one controller")
    args = parser.parse_args(argv)
    if args.quick:
        args.runs, args.duration, args.controllers = 200, 5.0, args.controllers or "SB13"
    formation = load_config(args.config)
    duration = args.duration if args.duration is not None else (30.0 if args.composition else 20.0)
    regions, setups = {}, {}
    if args.composition:
        regions, setups, _ = certified_campaign(formation, load_composition(args.composition, formation))
    wanted = tuple(c for c in args.controllers.split(",") if c)
    opts = MonteCarloOptions(n_runs=args.runs, duration=duration, controllers=wanted, progress=False,
                             outer="validity" if args.composition else "scaled", robust_warmup=min(10.0, duration / 3))
    selected = montecarlo_controllers(formation, opts, regions)
    chunk_size = auto_chunk_size(args.runs)
    chunks = plan_chunks(args.runs, chunk_size, seed=0)
    steps = int(round(duration * formation.sensors.rate))
    R = len(formation.robots)
    print(f"{Path(args.config).name}: {args.runs} runs per controller x {len(selected)} controllers, chunks of "
          f"{chunk_size} ({len(chunks)} per controller), {steps} samples of {duration:g} s per run")

    # 1. the baseline: bench_sim's batched simulation of a chunk's copies, EKF on every copy, the config's rules
    copies = 2 * chunk_size
    rng = np.random.default_rng(0)
    poses = initial_poses(formation, copies)
    poses[:, 1:, :2] += rng.uniform(-0.2, 0.2, (copies, R - 1, 2))
    sim_opts = SimulationOptions(n_copies=copies, duration=duration, record=False, seed=1)
    simulate(formation, SimulationOptions(n_copies=8, duration=0.2, record=False), poses0=poses[:8])  # compile
    c0 = time.process_time()
    simulate(formation, sim_opts, poses0=poses)
    base_cpu = time.process_time() - c0
    base_rate = copies * R * steps / base_cpu
    print(f"baseline (bench_sim: {copies} copies, EKF on, rules): {base_rate:.3g} robot-steps per CPU-second "
          f"({base_cpu:.2f} s CPU)")

    # 2. chunks of the campaign itself
    per_chunk = []
    for c_index, ctrl in enumerate(selected):
        region = regions.get(ctrl.name) or validity_box(formation, ctrl)
        payload = ChunkPayload(formation, ctrl.name, region, outer_region(formation, ctrl, region, opts),
                               setups.get(ctrl.name), opts)
        montecarlo_chunk(plan_chunks(4, 4, seed=2)[0], payload)  # warm-up (sympy references, first calls)
        for chunk in plan_chunks(args.runs, chunk_size, seed=0, spawn_prefix=(c_index,))[:args.sample_chunks]:
            c0 = time.process_time()
            montecarlo_chunk(chunk, payload)
            cpu = time.process_time() - c0
            rate = 2 * chunk.size * R * steps / cpu
            per_chunk.append((cpu, chunk.size))
            print(f"  {ctrl.name:8s} chunk {chunk.index}: {chunk.size} runs x (ideal, EKF) in {cpu:.2f} s CPU -> "
                  f"{rate:.3g} robot-steps per CPU-second; baseline / chunk = {base_rate / rate:.2f}x "
                  "(target <= 1.5x)")
    cpu_per_run = sum(c for c, _ in per_chunk) / sum(s for _, s in per_chunk)

    # 3. the projection
    fixed = _fixed_cost(args.config, args.composition)
    total = cpu_per_run * args.runs * len(selected)
    wall = fixed + total / max(args.workers, 1)
    print(f"fixed cost of the command (verify montecarlo -n 2, CPU): {fixed:.1f} s")
    print(f"campaign: {total:.0f} s CPU of chunks ({1e3 * cpu_per_run:.2f} ms per run); projected wall on "
          f"{args.workers} idle cores: {wall:.0f} s (target <= 60 s for -n 10000 on 2)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
