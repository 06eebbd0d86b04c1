"""``verify simulate CONFIG [--plot FILE] [--json FILE] [--no-ekf] [--seed N]``: the reference simulator.

Prints a short summary (final separations and bearings, the mode sequence, reports); ``--json``
writes the full summary, ``--plot`` the figure (PNG or SVG by extension). Exit 0 unless a copy hit
NaN/inf or collided with an obstacle (exit 1).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from hybrid.config import load_config
from hybrid.errors import InputError

__all__ = ["add_parser", "run"]


class SimulateInputError(InputError):
    """A bad flag value of ``verify simulate``."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("simulate", help="simulate a formation (batch RK4, camera model, EKF, supervisor)",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("config", help="formation YAML file")
    p.add_argument("--plot", metavar="FILE", help="write the figure (.png or .svg)")
    p.add_argument("--json", metavar="FILE", help="write the summary as JSON")
    p.add_argument("--no-ekf", action="store_true", help="controllers use the true state instead of EKF estimates")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the config's)")
    p.add_argument("--duration", type=float, default=None, help="override the config's duration [s]")
    return p


def run(args) -> int:
    from sim.batch import SimulationOptions, simulate
    from sim.metrics import summary

    formation = load_config(args.config)
    if args.plot and Path(args.plot).suffix.lower() not in {".png", ".svg"}:
        raise SimulateInputError(f"--plot {args.plot}: the file must end in .png or .svg")
    if args.seed is not None and args.seed < 0:
        raise SimulateInputError(f"--seed {args.seed}: must be a non-negative integer")
    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        raise SimulateInputError(f"--duration {args.duration}: must be a positive number of seconds")
    options = SimulationOptions(seed=args.seed, ekf=not args.no_ekf, duration=args.duration)
    result = simulate(formation, options)
    report = summary(result, formation)
    _print(report)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2, default=_jsonable) + "\n")
    if args.plot:
        from sim.plots import plot_simulation

        plot_simulation(result, formation, args.plot)
    return 1 if report["nonfinite"] or report["collision"] else 0


def _jsonable(obj):
    try:
        return float(obj)
    except (TypeError, ValueError):
        return str(obj)


def _print(report: dict) -> None:
    print(f"{report['formation']}: {report['duration']:g} s, dt = {report['dt']:.4g} s, seed {report['seed']}, "
          f"{'EKF' if report['ekf'] else 'true state'}")
    for name, out in report["final_outputs"].items():
        parts = [f"{k} = {v:.4g}" for k, v in out.items() if k not in {"type", "robot"} and not k.endswith("_d")
                 and not k.endswith("_d_deg") and "error" not in k]
        print(f"  final {name} ({out['type']}, {out['robot']}): " + ", ".join(parts))
    seq = " -> ".join(f"{m['mode']}@{m['time']:.2f}s" for m in report["mode_sequence"])
    print(f"  modes: {seq}")
    counts = report["event_counts"]
    print(f"  switches {counts['switches']}, chattering {counts['chattering']}, "
          f"singularities {counts['singularities']}")
    for robot, clearance in report["min_obstacle_clearance"].items():
        print(f"  min obstacle clearance {robot}: {clearance:.3f} m")
    for h in report["hold_recovery"]:
        rec = "never" if h.get("recovery_time") is None else f"{h['recovery_time']:.2f} s"
        print(f"  hold {h['robot']} at {h['start']:g} s for {h['duration']:g} s: peak |l - l_d| "
              f"{h.get('peak_separation_error', float('nan')):.3f} m, recovered after {rec}")
    if report["nonfinite"]:
        print("  NaN/inf detected: the copy was frozen")
