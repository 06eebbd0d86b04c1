"""``verify check-guards CONFIG``: are the switching rules a partition of the measurement space?"""

from __future__ import annotations

from dataclasses import asdict

from hybrid.provenance import versions

from ._common import add_config_argument, check_output_file, load, write_json_atomic


def add_parser(subparsers):
    p = subparsers.add_parser(
        "check-guards", help="decide exactly (z3) whether switching rules cover every case and never overlap",
        description="Decide with z3, exactly, whether each robot's switching rules cover every configuration "
                    "and whether two rules selecting different controllers can fire at once; every witness is "
                    "re-evaluated in exact rationals. Also checks that at the desired formation the rules "
                    "select the desired mode. Exit 1 when any gap, overlap or inconsistency is found.")
    add_config_argument(p)
    p.add_argument("--json", metavar="FILE", help="write the report as JSON")
    p.add_argument("--timeout", type=float, default=20.0, help="z3 time limit per query [s] (default 20)")
    return p


def format_report(report) -> str:
    lines = []
    for r in report.robots:
        lines.append(f"robot {r.robot}: {r.n_rules} rules over {', '.join(r.variables) or '-'}")
    if not report.robots:
        lines.append("no switching rules: every robot keeps its controller")
    for i in report.issues:
        wit = ", ".join(f"{k} = {v}" for k, v in i.witness.items())
        lines.append(f"  {i.kind.upper():12s} {i.robot}: {i.detail}" + (f"  [witness: {wit}]" if wit else ""))
    for mode, robot, ctrl in report.undeclared_modes:
        lines.append(f"  note: from mode {mode}, {robot} switching to {ctrl} gives an undeclared mode")
    lines.append("guards: OK (complete and disjoint)" if report.ok else f"guards: {len(report.issues)} issue(s)")
    return "\n".join(lines)


def run(args) -> int:
    from verify.guards_check import check_guards

    formation = load(args.config)
    check_output_file(args.json, "--json")
    report = check_guards(formation, timeout_ms=int(args.timeout * 1000))
    print(format_report(report))
    if args.json:
        data = asdict(report)
        data["ok"] = report.ok
        data["config"] = args.config
        data["versions"] = versions()
        write_json_atomic(args.json, data, kind="guards")
    return 0 if report.ok else 1
