"""``verify montecarlo CONFIG -n N --seed S [--json FILE] [--plot FILE] [--certificates DIR]``.

Monte Carlo validation of every SBC/SSC controller's region (see :mod:`sim.montecarlo`). Without
certificates each controller gets a default box around its goal (not certified: no alarms). With
``--certificates DIR`` a file ``DIR/<controller>.json`` replaces the box: a ``formcert-certificate/1``
file (its ``roa``/``invariant`` sublevel set, see :func:`sim.montecarlo.region_from_certificate`) or
a simple region file (:func:`sim.montecarlo.load_region`). A run starting inside a certified region
that leaves it or misses the goal is a soundness alarm: the command prints its seed and initial
state and exits 1.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from hybrid.config import load_config
from hybrid.errors import InputError

__all__ = ["add_parser", "run"]


class MonteCarloInputError(InputError):
    """A bad flag value of ``verify montecarlo``."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("montecarlo", help="Monte Carlo check of controllers' regions (ideal and EKF)",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("config", help="formation YAML file")
    p.add_argument("-n", "--runs", type=int, default=1000, help="initial states per controller (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    p.add_argument("--json", metavar="FILE", help="write the report as JSON")
    p.add_argument("--plot", metavar="FILE", help="write a figure (.png or .svg)")
    p.add_argument("--certificates", metavar="DIR", help="directory of <controller>.json region files")
    p.add_argument("--controller", action="append", default=[], metavar="NAME",
                   help="only this controller (repeatable)")
    p.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run (default 20)")
    p.add_argument("--chunk-size", type=int, default=20_000, help="runs simulated together (memory bound)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    return p


def run(args) -> int:
    from sim.montecarlo import MonteCarloOptions, regions_from_directory, run_montecarlo

    formation = load_config(args.config)
    if args.runs < 2:
        raise MonteCarloInputError(f"-n {args.runs}: need at least 2 runs per controller")
    if args.seed < 0:
        raise MonteCarloInputError(f"--seed {args.seed}: must be a non-negative integer")
    if not (args.duration > 0 and math.isfinite(args.duration)):
        raise MonteCarloInputError(f"--duration {args.duration}: must be a positive number of seconds")
    if args.chunk_size < 1:
        raise MonteCarloInputError(f"--chunk-size {args.chunk_size}: must be positive")
    if args.plot and Path(args.plot).suffix.lower() not in {".png", ".svg"}:
        raise MonteCarloInputError(f"--plot {args.plot}: the file must end in .png or .svg")
    regions = {}
    if args.certificates:
        cert_dir = Path(args.certificates)
        if not cert_dir.is_dir():
            raise MonteCarloInputError(f"--certificates {cert_dir}: not a directory")
        regions = regions_from_directory(cert_dir, formation)
    options = MonteCarloOptions(n_runs=args.runs, seed=args.seed, duration=args.duration,
                                chunk_size=args.chunk_size, controllers=tuple(args.controller),
                                progress=not args.no_progress)
    result = run_montecarlo(formation, options, regions)
    for r in result.reports:
        cert = "certified" if r.certified else "uncertified"
        ide, ekf = r.ideal, r.ekf
        print(f"{r.controller} ({r.kind}, {cert} region from {r.region_source}): {r.runs} runs, {r.invalid} invalid")
        print(f"  ideal: stayed in region and reached goal {_pct(ide['inside_stayed_and_reached'])} of "
              f"{ide['inside_runs']} inside; outer box reached {_pct(ide['outer_reached'])}")
        print(f"  EKF:   stayed and reached {_pct(ekf['inside_stayed_and_reached'])}; reached "
              f"{_pct(ekf['inside_reached'])}; EKF success {_pct(ekf['ekf_success_rate'])}")
        print(f"  empirical / region volume = {r.volume_ratio:.3g}")
        for a in r.alarms[:10]:
            print(f"  SOUNDNESS ALARM: seed {a['seed']} chunk {a['chunk']} index {a['index_in_chunk']} "
                  f"initial state {a['initial_state']} (left region: {a['left_region']}, "
                  f"missed goal: {a['missed_goal']})")
    if args.json:
        Path(args.json).write_text(json.dumps(result.to_json(), indent=2, default=str) + "\n")
    if args.plot:
        from sim.plots import plot_montecarlo

        plot_montecarlo(result, args.plot)
    if result.alarm_count:
        print(f"{result.alarm_count} soundness alarm(s)")
        return 1
    return 0


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.1f}%"
