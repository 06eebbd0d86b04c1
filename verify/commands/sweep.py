"""``verify sweep CONFIG SWEEP.yaml [--out DIR] [--workers N | --scheduler ADDR] [--seed S] [--montecarlo N]``.

Runs the composition check (and optionally the Monte Carlo cross-check) at every point of a grid or
random design over config parameters (see :mod:`verify.crosscheck.sweep` for the sweep file), one point per
campaign chunk, and writes ``DIR/table.csv`` (``table.parquet`` too when pyarrow is installed),
``DIR/sweep.json`` (design, seeds, options, versions, every point's certificates) and a robustness map.
Finished points are kept in ``DIR/store``; rerunning the same command resumes and never recomputes them.

Exit codes: 0 every point ran (whatever its verdicts), 1 some point failed with an error, 2 bad input.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from hybrid.errors import InputError
from hybrid.provenance import versions
from verify.campaign import add_executor_arguments, executor_from_args

from ._common import Progress, check_output_dir, check_output_file, write_json_atomic

__all__ = ["add_parser", "run"]


class SweepInputError(InputError):
    """A bad flag value of ``verify sweep``."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sweep", help="composition check (and Monte Carlo) over a grid or random design of config parameters",
        description="Run 'verify check-composition' at every point of a grid or random design over config "
                    "parameters (SWEEP.yaml), resumably, and write a table and a robustness map. Exit 0 when "
                    "every point ran, 1 when some point failed with an error, 2 on bad input.")
    p.add_argument("config", metavar="CONFIG", help="base formation config (YAML)")
    p.add_argument("sweep", metavar="SWEEP.yaml", help="the design: parameters by path, values or ranges, options")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output directory: table.csv, sweep.json, the map and the resumable store "
                        "(default out/sweeps/<sweep name>)")
    p.add_argument("--seed", type=int, default=None,
                   help="sweep seed: a random design's draws and the Monte Carlo streams (default: the file's, else 0)")
    p.add_argument("--montecarlo", type=int, default=0, metavar="N",
                   help="also run N Monte Carlo runs per controller per point on its certified domains (default 0)")
    p.add_argument("--montecarlo-duration", type=float, default=30.0, metavar="S",
                   help="simulated seconds per Monte Carlo run (default 30)")
    p.add_argument("--plot", metavar="FILE", default=None,
                   help="robustness map, .png or .svg (default DIR/robustness_map.png)")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    add_executor_arguments(p)
    return p


def _check_flags(args) -> None:
    if args.montecarlo < 0:
        raise SweepInputError(f"--montecarlo {args.montecarlo}: must be a non-negative number of runs")
    if args.montecarlo == 1:
        raise SweepInputError("--montecarlo 1: need at least 2 runs per controller (or 0 for none)")
    if not (args.montecarlo_duration > 0 and math.isfinite(args.montecarlo_duration)):
        raise SweepInputError(f"--montecarlo-duration {args.montecarlo_duration}: must be a positive number")
    if args.seed is not None and args.seed < 0:
        raise SweepInputError(f"--seed {args.seed}: must be a non-negative integer")
    if args.plot and Path(args.plot).suffix.lower() not in {".png", ".svg"}:
        raise SweepInputError(f"--plot {args.plot}: the file must end in .png or .svg")
    check_output_file(args.plot, "--plot", (".png", ".svg"))
    check_output_dir(args.out, "--out")


def run(args) -> int:
    from verify.crosscheck.sweep import (
        describe_point,
        load_sweep,
        make_payload,
        open_store,
        run_sweep,
        sweep_to_json,
        write_table,
    )
    from verify.crosscheck.sweep.plot import plot_robustness_map

    start = time.perf_counter()
    _check_flags(args)
    design = load_sweep(args.sweep, args.config, seed=args.seed)
    out = Path(args.out) if args.out else Path("out") / "sweeps" / design.name
    if out.exists() and not out.is_dir():
        raise SweepInputError(f"--out {out}: exists and is not a directory")
    say = Progress(quiet=args.quiet)  # a line at least every 3 s, on a terminal or in a log
    store_dir = out / "store"
    # a store made by another sweep (or another config) is refused before anything is written or run
    if (store_dir / "manifest.json").exists():
        open_store(design, make_payload(design, args.montecarlo, args.montecarlo_duration), store_dir)
    executor = executor_from_args(args)  # a bad --workers/--scheduler is bad input: before any output
    axes = "; ".join(f"{ax.name} -> {', '.join(ax.labels)}" for ax in design.axes)
    say(f"{design.name}: {design.kind} design, {len(design.points)} points over {axes}; seed {design.seed}")
    with executor, say:
        say(f"running on {executor.description}; store {store_dir}")
        try:
            result = run_sweep(design, executor, store_dir, args.montecarlo, args.montecarlo_duration, say)
        except KeyboardInterrupt:
            stored = len(list(store_dir.glob("chunk-*.pkl")))
            sys.stderr.write(f"interrupted: {stored} of {len(design.points)} points are stored in {store_dir}; "
                             f"run the same command again to resume\n")
            raise
    files = write_table(result, out)
    data = sweep_to_json(result, versions())
    write_json_atomic(out / "sweep.json", data, kind="sweep")
    plot = Path(args.plot) if args.plot else out / "robustness_map.png"
    plot_robustness_map(result, plot)
    for p in result.points:
        if p.status != "ok":
            print(f"point {p.index}: {describe_point(design, p)}")
    c = result.campaign
    per_point = [p.seconds for p, a in zip(result.points, c.attempts, strict=True) if a > 0 and p.status == "ok"]
    mean = f"{sum(per_point) / len(per_point):.1f} s per computed point" if per_point else "no point computed"
    print(f"{design.name}: {len(design.points)} points: {c.finished} done ({c.resumed} resumed, {result.computed} "
          f"computed), {result.failed} failed, {result.invalid} invalid config; composition CERTIFIED at "
          f"{result.certified}; {time.perf_counter() - start:.1f} s wall, {mean}")
    print(f"wrote {', '.join(str(f) for f in files)}, {out / 'sweep.json'}, {plot}")
    return 1 if result.failed else 0
