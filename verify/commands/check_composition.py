"""``verify check-composition CONFIG``: domains, goals, prepares, backchain, switched stability."""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

# verify.composition (sympy, cvxpy, the formation search) is imported by run() and the formatters, never at
# module level: `verify check-composition --help` builds this parser and must start in well under a second
from hybrid.errors import InputError
from hybrid.provenance import versions

from ._common import (
    OutputError,
    Progress,
    add_config_argument,
    check_output_dir,
    check_output_file,
    load,
    write_json_atomic,
)


def add_parser(subparsers):
    p = subparsers.add_parser(
        "check-composition", help="certify every controller's domain and goal and every prepares relation",
        description="For a formation config: certify each controller's domain (invariant) and goal (attracting) "
                    "set follower by follower, decide every 'A prepares B' relation of each robot's palette "
                    "(CERTIFIED with a certificate, REFUTED with a witness, or INCONCLUSIVE with the reason), "
                    "backchain to the desired mode, and test the switched system (the paper's candidate (18), a "
                    "common Lyapunov function, a dwell time). Exit 0 when every required relation is CERTIFIED.")
    add_config_argument(p)
    p.add_argument("--json", metavar="FILE", help="write the whole report as JSON")
    p.add_argument("--certificates", metavar="DIR", help="write every certificate into DIR")
    p.add_argument("--expect", metavar="BASELINE", help="exit 1 naming each certificate CERTIFIED in BASELINE "
                                                        "that is not now (or whose margin shrank)")
    p.add_argument("--no-switched", action="store_true", help="skip the switched-stability analysis")
    p.add_argument("--no-sampled", action="store_true",
                   help="skip the sampled-loop certificates (zero-order hold at the camera rate, estimation errors) "
                        "and their T* per controller")
    limits = p.add_mutually_exclusive_group()
    limits.add_argument("--check-input-limits", dest="check_input_limits", action="store_true", default=True,
                        help="(default) certify a controller only on a domain where its inputs provably stay inside "
                             "the robot's v_max/w_max, so that the certificates hold for the saturated robot; the "
                             "domain shrinks below the theorems' c1/c2 when it must")
    limits.add_argument("--ignore-input-limits", dest="check_input_limits", action="store_false",
                        help="certify the unsaturated closed loop (every row then says the limits were not checked)")
    p.add_argument("--seed", type=int, default=None, help="seed of the falsification searches (default: config)")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="certify the independent controllers of each wave of the cascade on N forked processes "
                        "(default 1; the results do not depend on N)")
    add_cache_arguments(p)
    return p


def add_cache_arguments(p) -> None:
    """``--cache DIR``: the certification cache of :mod:`verify.formation.cache`."""
    p.add_argument("--cache", metavar="DIR", default=None,
                   help="load the controllers' certifications from DIR when the config, options, code and package "
                        "versions are those they were stored with (every certificate is re-checked by the exact "
                        "checker on load), else certify them and store them there")


def cache_dir(args) -> str | None:
    """The ``--cache`` directory, checked (exit 2 when it cannot be one); None without the flag."""
    directory = getattr(args, "cache", None)
    if directory is None:
        return None
    path = Path(directory)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{directory}: --cache: not a directory")
    parent = path.parent if str(path.parent) else Path(".")
    if not path.exists() and not parent.is_dir():
        raise OutputError(f"{directory}: --cache: directory {parent} does not exist")
    return str(path)


def _deg(x):
    return "-" if x is None else f"{math.degrees(x):7.2f}"


def _wrapped(text: str, indent: int, width: int = 110) -> list[str]:
    """``text`` in full, wrapped at ``width`` with a hanging indent (reasons are never cut)."""
    pad = " " * indent
    return textwrap.wrap(str(text), width, initial_indent=pad, subsequent_indent=pad, break_on_hyphens=False) or []


def _seconds(x) -> str:
    """A duration with 4 significant digits, rounded up (a longer dwell time is still a certified one)."""
    if x is None:
        return "-"
    digits = 3 - math.floor(math.log10(abs(x))) if x else 0
    return f"{math.ceil(x * 10 ** digits) / 10 ** digits:.{max(digits, 0)}f} s"


def format_report(report, width: int = 110) -> str:
    """The composition report as text tables; every reason written out in full (wrapped, never truncated)."""
    out = []
    g = report.guards
    out.append(f"switching rules: {'complete and disjoint' if g.ok else f'{len(g.issues)} issue(s)'}")
    for i in g.issues:
        out.extend(_wrapped(f"{i.kind}: {i.robot}: {i.detail}", 2, width))
    out.append("")
    out.append("controllers (domain: |e_l| [m], |e_psi| [deg], |e_theta| [deg]; goal: |e_theta| [deg]; worst case "
               "found [deg])")
    out.append(f"  {'controller':10s} {'kind':5s} {'verdict':13s} {'dom e_l':>8s} {'e_psi':>7s} {'e_th':>7s} "
               f"{'goal e_th':>9s} {'worst':>7s} {'time':>6s}")
    for r in report.controllers.values():
        d, gl = r.domain, r.goal
        worst = r.scans.get("goal").inner if r.scans.get("goal") else None
        out.append(f"  {r.controller:10s} {r.kind:5s} {r.verdict.name:13s} "
                   f"{(f'{d.e_l:8.3f}' if d else '       -')} {(_deg(d.e_psi) if d else '      -')} "
                   f"{(_deg(d.e_theta_bound) if d else '      -')} {(_deg(gl.e_theta_bound) if gl else '      -'):>9s} "
                   f"{_deg(worst)} {r.seconds:5.1f}s")
        if r.reason:
            out.extend(_wrapped(r.reason, 6, width))
    loops = getattr(report, "loops", {})
    out.extend(_wrapped("assumptions of each CERTIFIED row above (idealised loop: continuous law on the exact state "
                        "and the exact leader velocities, no sampling, no noise):", 0, width))
    for r in report.controllers.values():
        a = loops.get(r.controller, {}).get("assumptions")
        if a and r.verdict.name == "CERTIFIED":
            out.extend(_wrapped(f"{r.controller:10s} leaders {a['leader_region']}; saturation {a['saturation']}",
                                2, width))
    if any(x.get("sampled_loop") for x in loops.values()):
        out.append("")
        out.append("the rows above are for the idealised loop (continuous law, exact state); the sampled loop:")
        for name, x in loops.items():
            s = x.get("sampled_loop")
            if s is None:
                continue
            a = s["assumptions"]
            t_star = "-" if x["t_star"] is None else f"{x['t_star'] * 1e3:.2f} ms"
            t_ex = s.get("t_star_exact_state")
            t_ex = "-" if t_ex is None else f"{t_ex * 1e3:.2f} ms"
            out.extend(_wrapped(f"{name:10s} {s['verdict']:13s} T* = {t_star:>9s} (exact state: {t_ex:>9s})  "
                       f"(T = {a['sample_period_s'] * 1e3:.1f} ms, "
                       f"|range err| <= {a['range_error_m']:g} m, |bearing err| <= {a['bearing_error_deg']:.2f} deg, "
                       f"|heading err| <= {a['heading_error_deg']:.2f} deg, |v err| <= {a['leader_v_error_m_s']:g}, "
                       f"|w err| <= {a['leader_w_error_rad_s']:g}; saturation excluded)"
                       + (f"  {s['reason']}" if s["reason"] else ""), 2, width))
    out.append("")
    if not report.prepares:
        out.append("prepares: none (no robot has more than one leader-following controller)")
    else:
        out.append("prepares (A > B: goal(A) inside domain(B) and B's rule)")
        out.append(f"  {'robot':5s} {'relation':22s} {'req':3s} {'verdict':13s} {'margin':>9s} {'time':>6s}")
    required = set(report.required_pairs)
    undecided: dict[str, list[str]] = {}
    for p in report.prepares:
        req = "yes" if (p.robot, p.source, p.target) in required else ""
        margin = "-" if p.margin is None else f"{p.margin:9.4f}"
        if p.verdict.name == "INCONCLUSIVE" and not req:  # the same reason for many pairs: once, with the list
            undecided.setdefault(p.reason, []).append(f"{p.robot}: {p.source} > {p.target}")
            continue
        out.append(f"  {p.robot:5s} {p.source + ' > ' + p.target:22s} {req:3s} {p.verdict.name:13s} {margin:>9s} "
                   f"{p.seconds:5.2f}s")
        if p.verdict.name != "CERTIFIED" and p.reason:
            out.extend(_wrapped(p.reason, 6, width))
    for reason, pairs in undecided.items():
        out.extend(_wrapped(f"INCONCLUSIVE (not required): {', '.join(pairs)}: {reason}", 2, width))
    out.append("")
    out.append("composition (certified prepares paths to the desired mode)")
    reach = getattr(report, "reach", {})
    for robot, paths in report.paths.items():
        for c, path in paths.items():
            step = reach.get(robot)
            if step is not None and step.get("controller") == c:
                continue  # its reach step below says more than "no certified path"
            out.append(f"  {robot}: {c:10s} {' > '.join(path) if path else 'no certified path'}")
    for robot, step in reach.items():
        if step.get("time") is not None:
            head = f"reaches range ({step['goal']}) within {step['time']:.1f} s from {step['from']}"
        else:
            head = f"reach not certified ({step['verdict']})"
        out.extend(_wrapped(f"{robot}: {step['controller']:10s} {head}; then the rules hand over (range does not "
                            f"imply a certified domain)", 2, width))
    if report.switched:
        out.append("")
        out.append("switched stability")
        for name, res in report.switched.items():
            if isinstance(res, dict):
                verdict = res.get("verdict") or ""
                if name == "candidate_18":
                    modes = res.get("modes") or []
                    verdict = ", ".join(f"{m['mode']}: {m['verdict']}" for m in modes)
                reason = str(res.get("reason") or res.get("statement") or "")
                extra = f" tau <= {_seconds(res['tau'])}" if name == "dwell_time" and res.get("tau") else ""
                out.append(f"  {name}: {verdict}{extra}")
                out.extend(_wrapped(reason, 6, width))
    out.append("")
    n_req = sum(1 for r in report.rows if r.required)
    n_ok = sum(1 for r in report.rows if r.required and r.verdict == "CERTIFIED")
    out.append(f"required certificates: {n_ok}/{n_req} CERTIFIED; total {report.timings.get('total', 0):.1f} s")
    out.append("composition: CERTIFIED" if report.ok else "composition: NOT CERTIFIED")
    run = getattr(report, "run", None)
    if run is not None:
        out += _format_run(run)
    return "\n".join(out)


def check_outputs(args) -> None:
    """Every output path of the verb, checked before any work (exit 2, one line)."""
    check_output_file(args.json, "--json")
    check_output_dir(args.certificates, "--certificates")
    cache_dir(args)


def _format_run(run) -> list[str]:
    """The transition obligations and the whole-run claim (verify/run_claim.py)."""
    out = ["", "transitions (where the guard can fire, the target's state is in its certified domain)"]
    for t in run.transitions:
        tag = "vacuous" if t.vacuous else t.reachable
        out.append(f"  {t.robot:5s} {t.source + ' -> ' + t.target:22s} {tag:8s} {t.verdict.name:13s} {t.reason}")
        if t.witness:
            poses = ", ".join(f"{r} ({p[0]:.3f}, {p[1]:.3f}, {math.degrees(p[2]):.1f} deg)"
                              for r, p in t.witness.get("poses", {}).items())
            out.append(f"        witness: {poses}")
        if t.mirror_witness:
            p = t.mirror_witness["poses"].get(t.robot)
            if p:
                out.append(f"        mirror-side witness: {t.robot} ({p[0]:.3f}, {p[1]:.3f}) violates the certified "
                           "side")
    out.append("")
    boxes = ", ".join(f"{r} +-({b['half_widths'][0]:g} m, {b['half_widths'][1]:g} m, "
                      f"{math.degrees(b['half_widths'][2]):g} deg)" for r, b in run.initial_set.items())
    out.append(f"run from the initial set ({boxes}) to the goal of the desired mode")
    for s in run.steps:
        if s.verdict.name != "CERTIFIED" or s.kind in ("initial", "progress"):
            out.append(f"  {s.kind:10s} {s.id:44s} {s.verdict.name:13s} {s.detail}")
    n_ok = sum(1 for s in run.steps if s.verdict.name == "CERTIFIED")
    out.append(f"  {n_ok}/{len(run.steps)} steps CERTIFIED")
    if len(run.chains) > 1:
        for r, c in run.chains.items():
            out.append(f"  chain of {r} ({', '.join(c['robots'])}): {c['verdict']}")
    from verify.run_claim import LOOP  # loaded with the report already (see the imports above)

    out.append(f"run: {run.verdict.name} for the {LOOP}" + (f" ({run.reason})" if run.verdict.name != "CERTIFIED"
                                                              else ""))
    import textwrap

    wrapped = []
    for line in out:  # the table's width: long reasons continue on indented lines, never cut
        wrapped += textwrap.wrap(line, 108, subsequent_indent=" " * 10, break_on_hyphens=False) or [""]
    return wrapped


def run(args) -> int:
    from verify.composition import (
        CompositionOptions,
        check_composition,
        compare_to_baseline,
        report_to_json,
        write_certificates,
    )
    from verify.formation.domains import DomainOptions

    formation = load(args.config)
    check_outputs(args)
    baseline = None
    if args.expect:
        try:
            with open(args.expect) as fh:
                baseline = json.load(fh)
        except FileNotFoundError:
            raise OutputError(f"{args.expect}: baseline file not found") from None
        except IsADirectoryError:
            raise OutputError(f"{args.expect}: is a directory, not a baseline file") from None
        except json.JSONDecodeError as exc:
            raise OutputError(f"{args.expect}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    seed = formation.seed if args.seed is None else args.seed
    # a single-mode formation never switches: no switched-stability analysis to report
    switched = not args.no_switched and len(formation.modes) > 1
    if args.workers < 1:
        raise InputError(f"--workers {args.workers}: must be at least 1")
    options = CompositionOptions(domains=DomainOptions(check_input_limits=args.check_input_limits),
                                 switched=switched, seed=seed, sampled=not args.no_sampled, workers=args.workers,
                                 cache_dir=cache_dir(args))
    with Progress(quiet=args.quiet) as progress:
        report = check_composition(formation, options, progress=progress, config=args.config)
    files = write_certificates(report, args.certificates) if args.certificates else {}
    composition_file = None
    if args.certificates:  # DIR/composition.json: every step by file and hash (proofs/FORMAT.md)
        from verify.composition_certificate import write_composition_certificate

        certified = {n for n, r in report.controllers.items() if r.verdict.name == "CERTIFIED"}
        composition_file = str(write_composition_certificate(files, args.certificates, args.config, certified))
    print(format_report(report))
    if args.json:
        data = report_to_json(report, files)
        data["composition_certificate"] = composition_file  # `verify check-certificate` re-checks it
        data["seed"] = seed
        data["versions"] = versions()
        write_json_atomic(args.json, data, kind="composition")
    code = 0 if report.ok else 1
    if baseline is not None:
        lost = compare_to_baseline(report, baseline)
        for line in lost:
            print(f"LOST {line}")
        if lost:
            code = 1
    return code
