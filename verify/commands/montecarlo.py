"""``verify montecarlo CONFIG -n N --seed S [--composition R.json] [--json FILE] [--plot FILE] [--workers N]``.

Monte Carlo validation of every SBC/SSC controller's certified domain and goal (see
:mod:`verify.crosscheck.montecarlo` and :mod:`verify.crosscheck.certified_regions`). By default the domains
and goals come from ``--composition R.json`` (a ``verify check-composition --json`` report) or, without it, from an
in-process certification (progress on stderr). Initial states are drawn in the certified domain and
in a box around it, the leaders in their certified goals and the reference inputs inside the
assumptions; an ideal run from the domain must stay in it and end in the certified goal.

``--certificates DIR`` instead reads ``DIR/<controller>.json`` regions: a ``formcert-certificate/1``
file (its ``roa``/``invariant`` sublevel set, see :func:`sim.certificate_regions.region_from_certificate`) or a
simple region file (:func:`sim.regions.load_region`), with the leaders at their desired places and
the config's inputs; ``--default-regions`` uses uncertified boxes around the goals (no alarms).

A run starting inside a certified region that leaves it or misses the goal is a soundness alarm: the
command prints its seed and initial state and exits 1. ``--workers N`` / ``--scheduler ADDR`` run the
chunks on local processes or a Dask cluster; every chunk draws from its own stream of the campaign
seed, so the results are identical on every executor.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from hybrid.errors import InputError
from verify.campaign import add_executor_arguments, executor_from_args
from verify.files import atomic_write_bytes

from ._common import Progress, check_output_file, load, write_json_atomic
from .check_composition import add_cache_arguments, cache_dir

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
    source = p.add_mutually_exclusive_group()
    source.add_argument("--composition", metavar="R.json",
                        help="certified domains and goals from a 'verify check-composition --json' report "
                             "(default: certify in-process first)")
    source.add_argument("--certificates", metavar="DIR", help="directory of <controller>.json region files")
    source.add_argument("--default-regions", action="store_true",
                        help="uncertified default boxes around the goals (no certification, no alarms)")
    p.add_argument("--controller", action="append", default=[], metavar="NAME",
                   help="only this controller (repeatable)")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated seconds per run (default 30 with certified domains, else 20)")
    p.add_argument("--ekf-warmup", type=float, default=None, metavar="S",
                   help="EKF runs are checked against a controller's sampled-loop certificate from the first sample "
                        "after which its assumptions hold to the end; a run where that is later than S seconds "
                        "counts as an assumption violation (default 10, at most a third of the duration)")
    p.add_argument("--chunk-size", type=int, default=None,
                   help="runs simulated together (default: about n/8, between 32 and 1000; results depend on it, "
                        "not on the executor)")
    p.add_argument("--outer", choices=("validity", "scaled"), default=None,
                   help="where the other half of the runs start: the controller's whole validity box (default "
                        "with certified domains: the conservatism ratio is not capped) or a box --outer-factor "
                        "times as wide as the region (default otherwise)")
    p.add_argument("--outer-factor", type=float, default=2.0,
                   help="with --outer scaled: the box around each region is this many times as wide (default 2; "
                        "angles capped at pi)")
    p.add_argument("--quiet", "--no-progress", dest="no_progress", action="store_true",
                   help="no progress messages on stderr")
    p.add_argument("--run", action="store_true",
                   help="whole-run Monte Carlo: sample the initial set, run the whole hybrid system under its rules "
                        "(ideal and EKF), report per run reached/side/separation; with a CERTIFIED run claim a "
                        "failing ideal run is a soundness alarm (exit 1)")
    add_cache_arguments(p)  # the in-process certification (no --composition) loads and stores there
    add_executor_arguments(p)
    return p


def run(args) -> int:
    from sim.kinds import sampled_kinds  # here, not at the top: importing sim loads numba (CLI start-up)

    formation = load(args.config)
    cache_dir(args)  # a bad --cache is a one-line error before any work
    if getattr(args, "run", False):
        from verify.commands.montecarlo_run import run_whole

        return run_whole(args, formation)
    check_output_file(args.json, "--json")
    check_output_file(args.plot, "--plot", (".png", ".svg"))
    if args.runs < 2:
        raise MonteCarloInputError(f"-n {args.runs}: need at least 2 runs per controller")
    if args.seed < 0:
        raise MonteCarloInputError(f"--seed {args.seed}: must be a non-negative integer")
    palette = {c.name for c in formation.controllers if c.kind in sampled_kinds()}
    for name in args.controller:
        if name not in palette:
            raise MonteCarloInputError(f"--controller {name}: not an {'/'.join(sampled_kinds())} controller of "
                                       f"{formation.name}")
    certified_mode = not (args.certificates or args.default_regions)
    duration = args.duration if args.duration is not None else (30.0 if certified_mode else 20.0)
    if not (duration > 0 and math.isfinite(duration)):
        raise MonteCarloInputError(f"--duration {duration}: must be a positive number of seconds")
    if not (args.outer_factor >= 1 and math.isfinite(args.outer_factor)):
        raise MonteCarloInputError(f"--outer-factor {args.outer_factor}: must be a number >= 1")
    warmup = min(10.0, duration / 3) if args.ekf_warmup is None else args.ekf_warmup
    if not (0 <= warmup < duration):
        raise MonteCarloInputError(f"--ekf-warmup {args.ekf_warmup}: must be >= 0 and below the duration "
                                   f"({duration:g} s)")
    if args.chunk_size is not None and args.chunk_size < 1:
        raise MonteCarloInputError(f"--chunk-size {args.chunk_size}: must be positive")
    start = time.perf_counter()
    with Progress(quiet=args.no_progress) as progress, executor_from_args(args) as executor:
        from sim.montecarlo import warm_up  # here, not at the top: importing sim loads numba (CLI start-up)

        executor.warm(warm_up, formation)  # worker processes start while the regions are prepared
        return _run(args, formation, start, progress, certified_mode, duration, warmup, executor)


def _run(args, formation, start, progress, certified_mode: bool, duration: float, warmup: float, executor) -> int:
    from sim.certificate_regions import regions_from_directory
    from sim.kinds import sampled_kinds
    from sim.montecarlo import MonteCarloOptions, auto_chunk_size
    from verify.crosscheck.certified_regions import certified_campaign, certify_in_process, load_composition
    from verify.crosscheck.montecarlo import run_montecarlo

    regions, setups, notes = {}, {}, []
    timings = {}
    if args.certificates:
        cert_dir = Path(args.certificates)
        if not cert_dir.is_dir():
            raise MonteCarloInputError(f"--certificates {cert_dir}: not a directory")
        regions = regions_from_directory(cert_dir, formation)
    elif certified_mode:
        if args.composition:
            certified = load_composition(args.composition, formation)
        else:
            progress("certifying domains and goals in-process (give --composition R.json to skip)")
            certified = certify_in_process(formation, progress, cache_dir=cache_dir(args))
            timings["certification"] = time.perf_counter() - start
        regions, setups, notes = certified_campaign(formation, certified)
    for note in notes:
        print(f"note: {note}")
    options = MonteCarloOptions(n_runs=args.runs, seed=args.seed, duration=duration,
                                chunk_size=args.chunk_size, controllers=tuple(args.controller),
                                outer_factor=args.outer_factor,
                                outer=args.outer or ("validity" if certified_mode else "scaled"),
                                robust_warmup=warmup, progress=not args.no_progress)
    began = time.perf_counter()
    names = [c.name for c in formation.controllers if c.kind in sampled_kinds()
             and (not args.controller or c.name in args.controller)]
    chunk = options.chunk_size or auto_chunk_size(args.runs)
    progress(f"Monte Carlo: {args.runs} runs per controller for {', '.join(names)} (chunks of {chunk})")
    result = run_montecarlo(formation, options, regions, setups, executor)
    timings["montecarlo"] = time.perf_counter() - began
    progress(f"Monte Carlo done in {timings['montecarlo']:.1f} s")
    for r in result.reports:
        cert = "certified" if r.certified else "uncertified"
        ide, ekf = r.ideal, r.ekf
        print(f"{r.controller} ({r.kind}, {cert} region from {r.region_source}): {r.runs} runs, {r.invalid} invalid")
        print(f"  ideal: stayed in region and reached goal {_pct(ide['inside_stayed_and_reached'])} of "
              f"{ide['inside_runs']} inside; outer box reached {_pct(ide['outer_reached'])}")
        print(f"  EKF:   stayed and reached {_pct(ekf['inside_stayed_and_reached'])}; reached "
              f"{_pct(ekf['inside_reached'])}; EKF success {_pct(ekf['ekf_success_rate'])}")
        print(f"  inputs saturated in {_pct(ide.get('inside_saturated'))} of the runs from the region")
        print(f"  conservatism: empirical basin / region volume = {r.volume_ratio:.3g} (basin estimated in the "
              f"{r.sets['outer']['source']})  ({r.seconds:.1f} s on {r.executor})")
        for a in r.alarms[:10]:
            print(f"  SOUNDNESS ALARM: seed {a['seed']} chunk {a['chunk']} index {a['index_in_chunk']} "
                  f"initial state {a['initial_state']} (left region: {a['left_region']}, "
                  f"missed goal: {a['missed_goal']}, inputs saturated: {a.get('saturated')})")
        for line in _robust_lines(r.robust):
            print(f"  {line}")
        for a in r.robust_alarms[:10]:
            print(f"  SOUNDNESS ALARM (EKF loop vs sampled-loop certificate): seed {a['seed']} chunk {a['chunk']} "
                  f"index {a['index_in_chunk']}: the step from t = {a['alarm_t_s']:.3g} s at state "
                  f"{_state(a['state_at_alarm'])} left the {'domain' if a['left_domain'] else 'robust goal'} "
                  f"with every assumption holding")
    _summary(result)
    if args.json:
        data = result.to_json()
        data["notes"] = notes
        data["timings"] = timings | {r.controller: r.seconds for r in result.reports}
        write_json_atomic(args.json, data, kind="montecarlo")
    if args.plot:  # rendered first, then written atomically: never half a figure on disk
        from sim.plots import montecarlo_plot_bytes

        atomic_write_bytes(args.plot, montecarlo_plot_bytes(result, args.plot))
    if result.alarm_count:
        print(f"{result.alarm_count} soundness alarm(s)")
        return 1
    return 0


def _robust_lines(robust: dict) -> list[str]:
    """What the EKF runs did against the controller's sampled-loop certificate."""
    if not robust:
        return []
    if robust.get("claim") is None:
        return [f"EKF vs sampled-loop certificate: none CERTIFIED, 0 of {robust['ekf_runs']} EKF runs checked "
                f"({robust['reason']})"]
    reasons = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in robust["violations_by_reason"].items()) or "none"
    seen = robust["observed_errors_max"]
    obs = ("; largest errors observed on checked runs: " + ", ".join(
        f"{k.replace('_error', '')} {v:.3g}" for k, v in seen.items() if v is not None)) if robust["checked"] else ""
    c = robust["claim"]
    return [f"EKF vs sampled-loop certificate (T = {c['sample_period_s'] * 1e3:.3g} ms): {robust['checked']} of "
            f"{robust['ekf_runs']} EKF runs checked, {robust['assumption_violations']} assumption violations "
            f"({reasons}), {robust['alarms']} alarms (a step inside the assumptions leaving the domain or the "
            f"robust goal, any run); {robust.get('checked_not_in_goal_at_end', 0)} checked runs not in the robust "
            f"goal at the end (no reach time is certified: counted, not an alarm)",
            f"  bounds: range {c['range_error_m']:.3g} m, bearing {c['bearing_error_deg']:.3g} deg, heading "
            f"{c['heading_error_deg']:.3g} deg, v {c['leader_v_error_m_s']:.3g} m/s, w {c['leader_w_error_rad_s']:.3g} "
            f"rad/s; a run is checked when they hold from t <= {robust['warmup_s']:g} s on{obs}"]


def _summary(result) -> None:
    """One line per controller: the alarms of both loops, the EKF runs checked, the conservatism ratio."""
    print("summary:  controller  ideal alarms  EKF runs checked  assumption violations  EKF alarms  conservatism")
    for r in result.reports:
        rb = r.robust or {}
        print(f"          {r.controller:10s}  {r.alarm_count:12d}  {rb.get('checked', 0):16d}  "
              f"{rb.get('assumption_violations', 0):21d}  {r.robust_alarm_count:10d}  {r.volume_ratio:12.4g}")


def _state(x) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in x) + ")"


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.1f}%"
