"""``verify report CONFIG -o DIR``: the whole check as one self-contained HTML page, with Markdown beside it.

Runs the composition check, the Theorem 2.1/2.2 bounds, a simulation and a small seeded Monte Carlo once,
and writes ``DIR/report.html`` (figures embedded), ``DIR/report.md``, ``DIR/report.json`` (the verdicts
shown), ``DIR/composition.json``, ``DIR/figures/`` and ``DIR/certificates/`` (see :mod:`verify.report`).
Exit 0 when the composition is certified, 1 when not (the report is written either way), 2 on bad input.
"""

from __future__ import annotations

import argparse
import math

from hybrid.errors import InputError

from ._common import Progress, add_config_argument, check_output_dir, load

__all__ = ["add_parser", "run"]


class ReportInputError(InputError):
    """A bad flag value of ``verify report``."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("report", help="the whole check as one self-contained HTML page (and Markdown)",
                              description=__doc__.split("\n\n")[0])
    add_config_argument(p)
    p.add_argument("-o", "--out", metavar="DIR", required=True, help="output directory (created if missing)")
    p.add_argument("--montecarlo", type=int, default=40, metavar="N",
                   help="Monte Carlo runs per controller on its certified domain (default 40; 0: none)")
    p.add_argument("--montecarlo-duration", type=float, default=15.0, metavar="S",
                   help="simulated seconds per Monte Carlo run (default 15)")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the config's)")
    p.add_argument("--no-bounds", action="store_true", help="skip the Theorem 2.1/2.2 bounds")
    p.add_argument("--no-simulation", action="store_true", help="skip the simulation")
    p.add_argument("--ignore-input-limits", action="store_true", help="certify the unsaturated loop")
    p.add_argument("--no-sampled", action="store_true",
                   help="skip the sampled-loop certificates (camera period, noise, estimated velocities) and T*")
    p.add_argument("--seed", type=int, default=None, help="seed (default: the config's)")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    return p


def run(args) -> int:
    from verify.report import ReportOptions, build_report, write_report

    formation = load(args.config)
    out = check_output_dir(args.out, "-o")
    if args.montecarlo < 0 or args.montecarlo == 1:
        raise ReportInputError(f"--montecarlo {args.montecarlo}: need 0 (none) or at least 2 runs")
    for flag, value in (("--montecarlo-duration", args.montecarlo_duration), ("--duration", args.duration)):
        if value is not None and not (value > 0 and math.isfinite(value)):
            raise ReportInputError(f"{flag} {value}: must be a positive number of seconds")
    if args.seed is not None and args.seed < 0:
        raise ReportInputError(f"--seed {args.seed}: must be a non-negative integer")
    options = ReportOptions(check_input_limits=not args.ignore_input_limits, bounds=not args.no_bounds,
                            simulate=not args.no_simulation, simulation_duration=args.duration,
                            montecarlo_runs=args.montecarlo, montecarlo_duration=args.montecarlo_duration,
                            seed=args.seed, sampled=not args.no_sampled)
    with Progress(quiet=args.quiet) as progress:
        data = build_report(formation, options, progress=progress, config=args.config)
        written = write_report(data, out, progress=progress)
    comp = data.composition
    n_req = sum(1 for r in comp.rows if r.required)
    n_ok = sum(1 for r in comp.rows if r.required and r.verdict == "CERTIFIED")
    print(f"{formation.name}: composition {'CERTIFIED' if comp.ok else 'NOT CERTIFIED'} ({n_ok}/{n_req} required "
          f"certificates); report {written['html']} and {written['markdown']}")
    return 0 if comp.ok else 1
