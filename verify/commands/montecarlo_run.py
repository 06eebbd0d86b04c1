"""``verify montecarlo CONFIG --run -n N``: the whole-run Monte Carlo cross-check (:mod:`sim.run_montecarlo`).

The run claim and the certified goals come from ``--composition R.json`` (a ``check-composition --json``
report of the same config) or from an in-process ``check-composition``. A failing ideal run is a soundness
alarm only when the run claim is CERTIFIED (exit 1, with what reproduces it: seed, chunk size, run). The EKF
variant is reported beside it and never raises an alarm: the run claim is about the true-state loop.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, replace
from pathlib import Path

from hybrid.errors import InputError
from hybrid.formation import Formation

from ._common import Progress, check_output_file, write_json_atomic

__all__ = ["run_whole", "targets_from_report", "check_initial_set", "DEFAULT_RUN_CHUNK"]

#: initial states per chunk when ``--chunk-size`` is not given (results depend on it, never on the executor)
DEFAULT_RUN_CHUNK = 250


class RunMonteCarloInputError(InputError):
    """A bad flag or report for ``verify montecarlo --run``."""


def targets_from_report(formation: Formation, data: dict, where: str = "report"):
    """The desired mode's followers' certified goals from a ``check-composition --json`` report."""
    from sim.run_montecarlo import goal_target

    by_name = {c.get("name"): c for c in data.get("controllers", []) if isinstance(c, dict)}
    targets = []
    for robot, cname in formation.mode(formation.desired_mode).assignment:
        entry = by_name.get(cname)
        if entry is None or entry.get("goal") is None:
            continue
        g = entry["goal"]
        try:
            e_l, e_psi, e_theta = float(g["e_l"]), math.radians(float(g.get("e_psi_deg", 180.0))), \
                math.radians(float(g["e_theta_deg"]))
        except (KeyError, TypeError, ValueError):
            raise RunMonteCarloInputError(f"{where}: controllers: {cname}: goal: needs numbers e_l and "
                                          "e_theta_deg") from None
        ctrl = formation.controller(cname)
        if entry.get("kind") != ctrl.kind or entry.get("robot") != robot:
            raise RunMonteCarloInputError(f"{where}: controllers: {cname}: is {entry.get('kind')} of "
                                          f"{entry.get('robot')} in the report, {ctrl.kind} of {robot} in the "
                                          "config (a report of another config)")
        target = goal_target(robot, ctrl, e_l, e_psi, e_theta)
        if target is not None and g.get("side") is not None:
            # the side that was certified, not the config's: a run that ends on the other side is an alarm
            target = replace(target, side=str(g["side"]))
        if target is not None:
            targets.append(target)
    return tuple(targets)


def check_initial_set(formation: Formation, data: dict, where: str) -> None:
    """The report's run claim must be about the config's initial set (else its alarms would be about nothing)."""
    claimed = data["run"].get("initial_set")
    if not isinstance(claimed, dict):
        return  # a run claim without an initial set (not CERTIFIED): nothing to compare
    for robot in formation.robots:
        entry = claimed.get(robot.name)
        ours = [robot.x, robot.y, robot.theta, *robot.initial_set]
        try:
            theirs = [float(x) for x in (*entry["pose"], *entry["half_widths"])]
        except (KeyError, TypeError, ValueError):
            raise RunMonteCarloInputError(f"{where}: run.initial_set.{robot.name}: needs pose and half_widths") \
                from None
        if len(theirs) != 6 or any(abs(a - b) > 1e-9 * max(1.0, abs(a)) for a, b in zip(ours, theirs, strict=True)):
            raise RunMonteCarloInputError(f"{where}: run.initial_set.{robot.name}: is {theirs}, the config's is "
                                          f"{ours} (a report of another config)")


def _check_flags(args) -> int:
    if args.runs < 1:
        raise RunMonteCarloInputError(f"-n {args.runs}: need at least 1 run")
    if args.seed < 0:
        raise RunMonteCarloInputError(f"--seed {args.seed}: must be a non-negative integer")
    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        raise RunMonteCarloInputError(f"--duration {args.duration}: must be a positive number of seconds")
    if args.chunk_size is not None and args.chunk_size < 1:
        raise RunMonteCarloInputError(f"--chunk-size {args.chunk_size}: must be positive")
    for flag, given in (("--certificates", args.certificates), ("--default-regions", args.default_regions),
                        ("--controller", args.controller)):
        if given:
            raise RunMonteCarloInputError(f"{flag}: not used with --run (the whole run samples the initial set "
                                          "and runs every controller under the config's rules)")
    check_output_file(args.json, "--json")
    check_output_file(args.plot, "--plot", (".png", ".svg"))
    return args.chunk_size or DEFAULT_RUN_CHUNK


def _read_report(path: str) -> dict:
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise RunMonteCarloInputError(f"{path}: file not found") from None
    except (OSError, ValueError) as exc:
        raise RunMonteCarloInputError(f"{path}: not readable JSON ({' '.join(str(exc).split())})") from None
    run = data.get("run") if isinstance(data, dict) else None
    if not isinstance(run, dict) or not isinstance(data.get("controllers"), list):
        raise RunMonteCarloInputError(f"{path}: run: not a check-composition report with a run claim")
    if run.get("verdict") not in ("CERTIFIED", "REFUTED", "INCONCLUSIVE"):
        raise RunMonteCarloInputError(f"{path}: run.verdict: must be CERTIFIED, REFUTED or INCONCLUSIVE")
    return data


def run_whole(args, formation: Formation) -> int:
    from sim.run_montecarlo import RunMonteCarloOptions
    from verify.campaign import executor_from_args
    from verify.crosscheck.run_montecarlo import run_whole_montecarlo

    chunk = _check_flags(args)
    data = _read_report(args.composition) if args.composition else None
    timings = {}
    with Progress(quiet=args.no_progress) as progress:
        if data is None:
            from verify.composition import CompositionOptions, check_composition, report_to_json

            began = time.perf_counter()
            progress("deciding the run claim in-process (give --composition R.json to skip)")
            from verify.commands.check_composition import cache_dir

            options = CompositionOptions(switched=False, cache_dir=cache_dir(args))
            data = report_to_json(check_composition(formation, args.config, options, progress))
            timings["run_claim"] = time.perf_counter() - began
        verdict = data["run"]["verdict"]
        where = args.composition or "the in-process report"
        check_initial_set(formation, data, where)
        targets = targets_from_report(formation, data, where)
        options = RunMonteCarloOptions(n_runs=args.runs, seed=args.seed, duration=args.duration, chunk=chunk)
        progress(f"whole-run Monte Carlo: {args.runs} initial states in chunks of {chunk} (true state and EKF)")
        began = time.perf_counter()
        with executor_from_args(args) as executor:
            result = run_whole_montecarlo(formation, targets, verdict == "CERTIFIED", options, executor,
                                          progress=not args.no_progress)
        timings["montecarlo"] = time.perf_counter() - began
        progress(f"whole-run Monte Carlo done in {timings['montecarlo']:.1f} s")
    print(f"{formation.name}: whole-run Monte Carlo, {args.runs} initial states from the initial set, seed {args.seed}"
          f", chunks of {chunk}; run claim {verdict} (about the true-state loop: alarms come from ideal runs only)")
    for key, s in result.summary.items():
        margin = s["min_separation_margin"]
        print(f"  {key:5s}: reached the desired goal {s['reached']}/{s['runs']}, certified side {s['side']}/"
              f"{s['runs']}, separation kept {s['separation']}/{s['runs']} (smallest margin "
              f"{'n/a' if margin is None or not math.isfinite(margin) else f'{margin:.3f} m'})")
    for a in result.alarms[:10]:
        print(f"  SOUNDNESS ALARM: run {a['run']} (seed {args.seed}, chunks of {chunk}; chunk {a['chunk']} index "
              f"{a['index_in_chunk']}): reached {a['reached']}, side {a['side']}, separation {a['separation']}; "
              f"initial poses {a['initial_poses']}")
    if args.json:
        from hybrid.provenance import versions

        out = {"config": args.config, "run_verdict": verdict, "seed": args.seed, "chunk_size": chunk,
               "runs_requested": args.runs, "duration": args.duration, "targets": [asdict(t) for t in targets],
               "summary": result.summary, "alarms": list(result.alarms), "runs": list(result.runs),
               "timings": timings, "versions": versions(),
               "reproduce": "sim.run_montecarlo.reproduce_run(payload, run) with this seed and chunk_size"}
        write_json_atomic(args.json, out, kind="montecarlo-run")
    if args.plot:  # rendered first, then written atomically: never half a figure on disk
        from sim.plots import run_montecarlo_plot_bytes
        from verify.files import atomic_write_bytes

        atomic_write_bytes(args.plot, run_montecarlo_plot_bytes(result, args.plot))
    if result.alarms:
        print(f"{len(result.alarms)} soundness alarm(s)")
        return 1
    return 0
