"""Time ``check-composition`` on the 3-robot and the 6-robot examples; print the time per follower.

Every figure is a ratio against a baseline measured in the same process:

* the 3-robot run is the baseline of the 6-robot one: the ratio of the time per follower shows whether
  the cascade keeps the cost linear in the number of followers (ratio ~ 1);
* the 3-robot run with ``workers=2`` (each wave of the cascade on two forked processes) against the same run
  on one process (wall time);
* the vertex scans (``scan_band``: the orientation error's decrease at every vertex of the parameter box
  over the angle grid) are re-timed on the largest scans of the 3-robot run against the implementations
  they replaced: every grid point by matrix products (``scan_band_full``) and the sympy-lambdified
  expression evaluated on the grid x vertex array.

Wall and CPU (process) time and the peak resident memory are printed. Run:
``.venv/bin/python benchmarks/bench_composition.py [--three-only]`` (no assertions on times).
"""

from __future__ import annotations

import argparse
import math
import resource
import time
from pathlib import Path

import numpy as np

import verify.formation.kinds.ssc as ssc_kind
import verify.formation.kit as kit
from hybrid.config import load_config
from proofs.formation_claims import vertices
from verify.composition import CompositionOptions, check_composition

ROOT = Path(__file__).resolve().parents[1]


def measure(name: str, workers: int = 1) -> tuple[float, float, int, str]:
    formation = load_config(ROOT / "examples" / f"{name}.yaml")
    start, cpu = time.perf_counter(), time.process_time()
    report = check_composition(formation, name, CompositionOptions(switched=False, workers=workers))
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    followers = len(formation.followers)
    n_ok = sum(1 for r in report.rows if r.required and r.verdict == "CERTIFIED")
    n_req = sum(1 for r in report.rows if r.required)
    return seconds, cpu, followers, f"{n_ok}/{n_req} required certified"


def reference_scan(model, grid: int):
    """The previous ``scan_band`` values: the lambdified ``e'`` on the (grid x vertices) array, blocks of 2 M."""
    f = model.e_dot_numeric()
    es = np.linspace(math.pi / grid, math.pi * (1 - 1 / grid), grid)
    verts = np.array([[float(x) for x in v] for v in vertices(model.box)])
    worst = np.full(es.shape, -np.inf)
    block = max(1, 2_000_000 // grid)
    for start in range(0, len(verts), block):
        cols = [verts[start:start + block, k][None, :] for k in range(verts.shape[1])]
        with np.errstate(all="ignore"):
            pos = np.sin(es)[:, None] * f(es[:, None], *cols)
            neg = np.sin(-es)[:, None] * f(-es[:, None], *cols)
        worst = np.maximum(worst, np.broadcast_to(np.maximum(pos, neg), (len(es), len(cols[0][0]))).max(axis=1))
    return worst


def scan_ratio(calls) -> None:
    """Matrix-product scans against the reference on the recorded calls (same grid, same vertices)."""
    calls = sorted(calls, key=lambda c: -len(vertices(c[0].box)))[:8]
    new = full = ref = 0.0
    for model, grid in calls:
        c0 = time.process_time()
        kit.scan_band(model, grid)
        new += time.process_time() - c0
        c0 = time.process_time()
        kit.scan_band_full(model, grid)
        full += time.process_time() - c0
        c0 = time.process_time()
        reference_scan(model, grid)
        ref += time.process_time() - c0
    sizes = [len(vertices(m.box)) * g for m, g in calls]
    print(f"vertex scans ({len(calls)} largest of the 3-robot run, {min(sizes):,}-{max(sizes):,} grid x vertex "
          f"points): matrix products {new:.2f} s CPU, lambdified reference {ref:.2f} s CPU, "
          f"speed-up {ref / max(new, 1e-9):.1f}x; coarse to fine against every grid point (scan_band_full, "
          f"{full:.2f} s CPU): {full / max(new, 1e-9):.1f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--three-only", action="store_true", help="only the 3-robot example")
    args = parser.parse_args()
    calls = []
    scan = kit.scan_band
    callers = (kit, ssc_kind)  # the modules that call scan_band by name

    def recording(model, grid):
        calls.append((model, grid))
        return scan(model, grid)

    for module in callers:
        module.scan_band = recording
    try:
        base_s, base_cpu, base_n, base_note = measure("three_robots")
    finally:
        for module in callers:
            module.scan_band = scan
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"three_robots: {base_s:7.1f} s wall, {base_cpu:7.1f} s CPU, {base_n} followers, "
          f"{base_cpu / base_n:6.1f} s CPU/follower ({base_note}); peak memory {peak:.0f} MiB")
    print(f"3-robot check: {base_cpu:.1f} s CPU (target 10 s on 2 cores)")
    scan_ratio(calls[:200])
    par_s, _, _, par_note = measure("three_robots", workers=2)
    print(f"three_robots with --workers 2: {par_s:7.1f} s wall ({par_note}); {base_s / par_s:.2f}x the one-process "
          "wall time (the workers' CPU is not this process's)")
    if args.three_only:
        return
    six_s, six_cpu, six_n, six_note = measure("six_robots")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"six_robots:   {six_s:7.1f} s wall, {six_cpu:7.1f} s CPU, {six_n} followers, "
          f"{six_cpu / six_n:6.1f} s CPU/follower ({six_note}); peak memory (both runs) {peak:.0f} MiB")
    print(f"time per follower, six / three: {(six_cpu / six_n) / (base_cpu / base_n):.2f}x CPU "
          f"(1.0 = linear in the number of followers); 6-robot target 20 s CPU, 1 GiB")


if __name__ == "__main__":
    main()
