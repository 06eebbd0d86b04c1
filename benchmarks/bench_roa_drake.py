"""``verify roa`` against Drake's ``RegionOfAttraction``, whole processes (issue 13's target: <= 2x Drake's CPU).

Run ``python benchmarks/bench_roa_drake.py [--drake-python PATH] [--repeat N]`` (or set
``FORMCERT_DRAKE_PYTHON``). Each problem runs as a fresh process N times (default 3) on each side and
the median CPU time (user + system of the child, from ``resource.getrusage``) is printed with the ratio
formcert / Drake. Without a Drake Python the formcert column is printed alone, against the baseline of
``verify --version`` (the interpreter and CLI start-up) measured in the same run. formcert never imports
Drake: Drake's side is ``benchmarks/drake_roa.py``, run by the other Python.

The same question on both sides: the largest level of the same V (given for parrilo and the pendulum,
otherwise ``x' S x`` with ``A' S + S A = -I``, both tools' default). Drake solves one SDP (two with a given
V: its SOS check of V, then the level program) and returns its floating-point level; formcert returns a
level certified by the exact checker (in rationals, rounded below the SDP's level by at most 0.1 %), so its
level is slightly lower.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SYSTEMS = {
    # Parrilo's thesis, section 7.3 (Drake's ParriloExample test): V = x^2 + y^2, level 2.66673^2
    "parrilo": 'name: parrilo\nstate: [x, y]\ndynamics: ["-x + y", "0.1*x - 2*y - x^2 - 0.1*x^3"]\n'
               'lyapunov: "x^2 + y^2"\n',
    "vanderpol": (ROOT / "examples" / "systems" / "vanderpol.yaml").read_text(encoding="utf-8"),
    "cubic3": 'name: cubic3\nstate: [x, y, z]\ndynamics: ["-x + y", "-y + z + x^2", "-z - x + y^3"]\n',
    "pendulum": (ROOT / "examples" / "systems" / "pendulum_nominal.yaml").read_text(encoding="utf-8"),
}


def _cpu(cmd: list[str]) -> tuple[float, str]:
    """CPU seconds (user + system) of one child process and its stdout."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run(cmd, capture_output=True, text=True, check=False, cwd=ROOT)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(cmd)} failed ({out.returncode}): {out.stderr.strip()[-500:]}")
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), out.stdout


def _verify() -> list[str]:
    exe = Path(sys.executable).with_name("verify")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "verify"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drake-python", default=os.environ.get("FORMCERT_DRAKE_PYTHON"),
                    help="a Python with pydrake (default $FORMCERT_DRAKE_PYTHON; none: formcert alone)")
    ap.add_argument("--repeat", type=int, default=3, help="processes per problem and side (median, default 3)")
    ap.add_argument("--only", nargs="*", choices=sorted(SYSTEMS), help="a subset of the problems")
    args = ap.parse_args()
    names = args.only or list(SYSTEMS)
    startup = statistics.median(_cpu([*_verify(), "--version"])[0] for _ in range(args.repeat))
    print(f"baseline: `verify --version` {startup:.3f} s CPU (median of {args.repeat} processes)")
    header = f"{'problem':10s} {'formcert level':>15s} {'SDPs':>4s} {'formcert s':>10s} {'/--version':>10s}"
    if args.drake_python:
        header += f" {'Drake level':>12s} {'Drake s':>8s} {'ratio':>7s}"
    print(header)
    print("-" * len(header))
    ratios = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            path = Path(tmp) / f"{name}.yaml"
            path.write_text(SYSTEMS[name], encoding="utf-8")
            out = Path(tmp) / f"{name}.json"
            runs = [_cpu([*_verify(), "roa", str(path), "--json", str(out)])[0] for _ in range(args.repeat)]
            mine = statistics.median(runs)
            summary = json.loads(out.read_text(encoding="utf-8"))
            level = summary["level_float"]
            sdps = (summary.get("reductions") or {}).get("programs", 0)
            row = (f"{name:10s} {level if level is not None else float('nan'):15.7g} {sdps:4d} {mine:10.3f} "
                   f"{mine / startup:10.2f}")
            if args.drake_python:
                drake_runs = []
                drake_level = float("nan")
                for _ in range(args.repeat):
                    seconds, text = _cpu([args.drake_python, str(ROOT / "benchmarks" / "drake_roa.py"), name])
                    drake_runs.append(seconds)
                    drake_level = float(text.split()[1])
                theirs = statistics.median(drake_runs)
                ratios.append(mine / theirs)
                row += f" {drake_level:12.7g} {theirs:8.3f} {mine / theirs:7.2f}"
            print(row, flush=True)
    if ratios:
        print(f"formcert / Drake CPU: max {max(ratios):.2f}x, median {statistics.median(ratios):.2f}x (target <= 2x)")
    else:
        print("no Drake Python given (--drake-python or FORMCERT_DRAKE_PYTHON): no Drake column")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
