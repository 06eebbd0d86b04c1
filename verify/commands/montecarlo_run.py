"""``verify montecarlo CONFIG --run -n N``: the whole-run Monte Carlo cross-check (:mod:`sim.run_montecarlo`).

The run claim and the certified goals come from ``--composition R.json`` (a ``check-composition --json``
report of the same config) or from an in-process ``check-composition``. A failing ideal run is a soundness
alarm only when the run claim is CERTIFIED (exit 1, with its seed and initial poses).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

from hybrid.errors import InputError
from hybrid.formation import Formation

__all__ = ["run_whole", "targets_from_report"]


class RunMonteCarloInputError(InputError):
    """A bad flag or report for ``verify montecarlo --run``."""


def targets_from_report(formation: Formation, data: dict):
    """The desired mode's followers' certified goals from a ``check-composition --json`` report."""
    from sim.run_montecarlo import goal_target

    by_name = {c["name"]: c for c in data.get("controllers", [])}
    targets = []
    for robot, cname in formation.mode(formation.desired_mode).assignment:
        entry = by_name.get(cname)
        if entry is None or entry.get("goal") is None:
            continue
        g = entry["goal"]
        target = goal_target(robot, formation.controller(cname), g["e_l"], math.radians(g.get("e_psi_deg", 180.0)),
                             math.radians(g["e_theta_deg"]))
        if target is not None:
            targets.append(target)
    return tuple(targets)


def run_whole(args, formation: Formation) -> int:
    from sim.run_montecarlo import RunMonteCarloOptions, run_campaign

    if args.runs < 1:
        raise RunMonteCarloInputError(f"-n {args.runs}: need at least 1 run")
    if args.seed < 0:
        raise RunMonteCarloInputError(f"--seed {args.seed}: must be a non-negative integer")
    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        raise RunMonteCarloInputError(f"--duration {args.duration}: must be a positive number of seconds")
    start = time.perf_counter()

    def progress(msg):
        if not args.no_progress:
            sys.stderr.write(f"[{time.perf_counter() - start:6.1f}s] {msg}\n")
            sys.stderr.flush()

    if args.composition:
        try:
            data = json.loads(Path(args.composition).read_text())
        except FileNotFoundError:
            raise RunMonteCarloInputError(f"{args.composition}: file not found") from None
        except json.JSONDecodeError as exc:
            raise RunMonteCarloInputError(f"{args.composition}: not valid JSON ({exc.msg})") from None
        if not isinstance(data, dict) or "run" not in data or "controllers" not in data:
            raise RunMonteCarloInputError(f"{args.composition}: run: not a check-composition report with a run claim")
    else:
        from verify.composition import CompositionOptions, check_composition, report_to_json

        progress("deciding the run claim in-process (give --composition R.json to skip)")
        data = report_to_json(check_composition(formation, args.config, CompositionOptions(switched=False),
                                                progress))
    verdict = data["run"]["verdict"]
    targets = targets_from_report(formation, data)
    options = RunMonteCarloOptions(n_runs=args.runs, seed=args.seed, duration=args.duration,
                                   chunk=min(args.chunk_size, 250))
    result = run_campaign(formation, targets, verdict == "CERTIFIED", options, progress)
    print(f"{formation.name}: whole-run Monte Carlo, {args.runs} initial states from the initial set, seed {args.seed};"
          f" run claim {verdict}")
    for key, s in result.summary.items():
        print(f"  {key:5s}: reached the desired goal {s['reached']}/{s['runs']}, certified side {s['side']}/"
              f"{s['runs']}, separation kept {s['separation']}/{s['runs']} (smallest margin "
              f"{s['min_separation_margin']:.3f} m)")
    for a in result.alarms[:10]:
        print(f"  SOUNDNESS ALARM: seed {a['seed']} index {a['index_in_chunk']} (run {a['run']}): reached "
              f"{a['reached']}, side {a['side']}, separation {a['separation']}; initial poses {a['initial_poses']}")
    if args.json:
        out = {"config": args.config, "run_verdict": verdict, "summary": result.summary, "runs": list(result.runs),
               "alarms": list(result.alarms), "seed": args.seed}
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    if result.alarms:
        print(f"{len(result.alarms)} soundness alarm(s)")
        return 1
    return 0
