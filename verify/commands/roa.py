"""``verify roa SYSTEM.yaml``: largest certified region-of-attraction level of a (fixed) V.

Exit codes: 0 CERTIFIED, 1 REFUTED or INCONCLUSIVE, 2 bad input (one-line message).
"""

from __future__ import annotations

import argparse
import sys
import time
from fractions import Fraction

# the trusted core (and numpy with it) is imported by the functions below, not here: `verify roa --help`
# builds this module's parser and should start in a tenth of a second

__all__ = ["add_parser", "run", "roa_report", "polynomial_text"]


def polynomial_text(p) -> str:
    """``p`` as an expression of the safe grammar (exact rational coefficients, highest degree first), e.g.
    ``3/2*x1**2 - x1*x2 + x2**2``; no sympy (start-up time)."""
    from proofs.polynomial import format_rational  # see the note at the imports

    terms = sorted(((m, c) for m, c in p.items() if c != 0), key=lambda t: (-sum(t[0]), tuple(-e for e in t[0])))
    if not terms:
        return "0"
    out = []
    for k, (m, c) in enumerate(terms):
        factors = [v if e == 1 else f"{v}**{e}" for v, e in zip(p.variables, m, strict=True) if e]
        magnitude = abs(c)
        if factors:
            text = "*".join(([format_rational(magnitude)] if magnitude != 1 else []) + factors)
        else:
            text = format_rational(magnitude)
        sign = "-" if c < 0 else "+"
        out.append((("-" if sign == "-" else "") + text) if k == 0 else f" {sign} {text}")
    return "".join(out)


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "roa", help="certify the largest sublevel set {V <= level} that is a region of attraction",
        description="Search SOS certificates (Gram matrices, rational rounding) and decide them with the exact "
                    "checker. Without 'level' in SYSTEM.yaml the level is maximised; with it, that level is "
                    "certified or refuted by a re-checked counterexample.")
    p.add_argument("system", help="SYSTEM.yaml (state, dynamics, optional lyapunov/parameters/angles/degrees)")
    p.add_argument("--json", dest="json_out", metavar="FILE", help="write the result summary as JSON")
    p.add_argument("--certificate", metavar="FILE", help="write the certificate (formcert-certificate/1)")
    p.add_argument("--solver", choices=("clarabel", "scs"), default="clarabel", help="SDP solver (default clarabel)")
    p.add_argument("--seed", type=int, default=0, help="seed of the falsifier's multi-start (default 0)")
    p.add_argument("--time-limit", type=float, default=60.0, help="seconds per SDP (default 60)")
    p.add_argument("--no-falsify", action="store_true",
                   help="skip the counterexample search (it bounds the true level, so the remaining gap is "
                        "then unknown and the multiplier degree is not raised)")
    p.add_argument("--ipopt", action="store_true",
                   help="always run the IPOPT counterexample search too (by default it runs only when the sampled "
                        "rays leave the level more than 1%% below their bound, nothing is certified, or a given "
                        "level is not certified and the rays found no counterexample)")
    p.add_argument("--budget", type=float, default=120.0, metavar="SECONDS",
                   help="time for raising the multiplier degree while the certified level is more than 1%% below "
                        "the falsifier's bound (default 120)")
    p.add_argument("--search-V", dest="search_v", type=int, metavar="DEGREE",
                   help="search V of this even degree (V-s alternation from the given or default V); the "
                        "certificate is for the V found")
    return p


def roa_report(loaded, solver: str = "clarabel", seed: int = 0, time_limit: float = 60.0,
               falsify: bool = True, certificate_path: str | None = None, budget: float = 120.0,
               search_degree: int | None = None, ipopt: bool = False) -> tuple[dict, object]:
    """Run the search for a loaded system; returns (JSON-able summary, RoaResult-or-CertificationResult).

    The upper bound on the true level comes first from rays sampled in numpy
    (:func:`verify.falsify.sampled_roa_bound`, milliseconds); the IPOPT falsifier runs only when that bound
    leaves the certified level more than ``escalate_gap`` below it, when nothing is certified, when a given
    level is not certified and the rays found no counterexample, or with ``ipopt``. Either bound is a
    re-checked witness.
    """
    from proofs.certificate import write_certificate  # see the note at the imports
    from proofs.polynomial import format_rational
    from proofs.verdict import Verdict, check_witness
    from verify.falsify import FalsifyOptions, SampleOptions, falsify_roa, sampled_roa_bound
    from verify.roa import (
        RoaOptions,
        certify_roa_level,
        escalate_roa_level,
        largest_roa_level,
        relative_gap,
        roa_power,
    )
    from verify.solvers import SolverOptions
    from verify.sos.program import SosOptions

    start = time.perf_counter()
    options = RoaOptions(solver=SolverOptions(solver=solver, time_limit=time_limit, interface="direct"),
                         sos=SosOptions(multiplier_degree=loaded.multiplier_degree, single_program=True,
                                        sign_symmetry=True, cap_low_degree=True, closed_form_quadratic=True),
                         seed=seed,
                         escalation_budget=budget)
    system, V = loaded.system, loaded.V
    fals = None
    falsify_seconds = 0.0

    sources: dict[int, str] = {}  # id of a falsifier result -> what found it

    def run_falsifier(v):
        nonlocal falsify_seconds
        t_f = time.perf_counter()
        out = falsify_roa(system, v, FalsifyOptions(seed=seed))
        falsify_seconds += time.perf_counter() - t_f
        sources[id(out)] = "IPOPT"
        return out

    def run_rays(v, level: float):
        """The sampled rays; farther out when the default reach found nothing."""
        nonlocal falsify_seconds
        t_f = time.perf_counter()
        out = sampled_roa_bound(system, v, level, SampleOptions(seed=seed))
        if out.upper_bound is None:
            out = sampled_roa_bound(system, v, level, SampleOptions(seed=seed, reach=10.0))
        falsify_seconds += time.perf_counter() - t_f
        sources[id(out)] = "sampled rays"
        return out

    def tighter(a, b):
        if a is None or a.upper_bound is None:
            return b
        return b if b is not None and b.upper_bound is not None and b.upper_bound < a.upper_bound else a

    summary: dict = {"system": loaded.name, "file": loaded.path, "V": polynomial_text(V), "V_source": loaded.V_source,
                     "solver": solver, "seed": seed, "assumptions": list(getattr(loaded, "assumptions", ()))}
    witness_json = None
    if search_degree is not None:
        from verify.sos.lyapunov_search import VSearchOptions, search_lyapunov

        found = search_lyapunov(system, V, search_degree, VSearchOptions(roa=options))
        V = found.V
        summary.update({"V": polynomial_text(V), "V_source": f"searched (degree {search_degree})",
                        "search": {"iterations": [{"level": lv, "volume": vol} for lv, vol in found.history],
                                   "volume_box": [list(b) for b in found.box]}})
    if loaded.level is not None:
        res = certify_roa_level(system, V, loaded.level, options)
        verdict, level, cert, check = res.verdict, loaded.level, res.certificate, res.check
        statuses, timings, reason = res.solver_statuses, res.timings, res.reason
        # the falsifiers only run when the exact check fails: they turn INCONCLUSIVE into REFUTED when they can
        if verdict is not Verdict.CERTIFIED and falsify:
            fals = run_rays(V, float(loaded.level))
            if ipopt or fals.upper_bound is None or fals.upper_bound > loaded.level:
                fals = tighter(fals, run_falsifier(V))
        if verdict is not Verdict.CERTIFIED and fals is not None and fals.witness is not None:
            power = roa_power(system, V, options.sos.multiplier_degree)
            claim = res.claim if res.claim is not None else None
            from dataclasses import replace

            wit = replace(fals.witness, level=loaded.level)
            wc = check_witness(wit, claim or _claim(system, V, loaded.level, power))
            if wc.valid:
                verdict, reason = Verdict.REFUTED, "counterexample: V <= level and dV/dt >= 0 (re-checked)"
                witness_json = wit.to_json()
        summary.update({"sdp_level": None, "power": roa_power(system, V, options.sos.multiplier_degree)})
        if verdict is not Verdict.CERTIFIED:
            cert = None if verdict is Verdict.REFUTED else cert
    else:
        res = largest_roa_level(system, V, options)
        if falsify:
            # an upper bound on every certifiable level: is anything lost to the relaxation?
            fals = run_rays(V, float(res.level) if res.level is not None else (res.sdp_level or 1.0))
            gap = relative_gap(res.level, fals.upper_bound)
            if ipopt or res.level is None or (gap is not None and gap > options.escalate_gap):
                fals = tighter(fals, run_falsifier(V))
            if fals.upper_bound is not None:
                res = escalate_roa_level(system, V, options, fals.upper_bound, res)
        verdict, level, cert, check = res.verdict, res.level, res.certificate, res.check
        statuses, timings, reason = res.solver_statuses, res.timings, res.reason
        summary.update({"sdp_level": res.sdp_level, "power": res.power, "reductions": res.notes.get("reductions"),
                        "multiplier_degree": res.notes.get("multiplier_degree", options.sos.multiplier_degree),
                        "degrees_tried": res.notes.get("degrees_tried"), "gap": res.notes.get("gap"),
                        "attempts": [{"level": format_rational(a.level), "verdict": a.verdict.value,
                                      "reason": a.reason, "seconds": round(a.seconds, 4)} for a in res.attempts]})
    written = None
    if certificate_path and cert is not None and verdict is Verdict.CERTIFIED:
        write_certificate(cert, certificate_path)
        written = certificate_path
    summary.update({
        "verdict": verdict.value,
        "level": None if level is None else format_rational(level),
        "level_float": None if level is None else float(level),
        "upper_bound": None if fals is None else fals.upper_bound,
        "upper_bound_source": sources.get(id(fals)) if fals is not None and fals.upper_bound is not None else None,
        "witness": witness_json if witness_json else (None if fals is None or fals.witness is None
                                                      else fals.witness.to_json()),
        "timings": {"build": timings.build, "solve": timings.solve, "check": timings.check,
                    "falsify": falsify_seconds, "total": time.perf_counter() - start},
        "solver_status": list(statuses),
        "certificate": written,
        "check": None if check is None else {
            "valid": check.valid, "failing_identity": check.failing_identity, "reason": check.reason,
            "identities": [{"name": r.name, "epsilon": format_rational(r.epsilon),
                            "min_pivot": None if r.min_pivot is None else float(r.min_pivot)}
                           for r in check.identities]},
        "reason": reason,
    })
    return summary, res


def _claim(system, V, level: Fraction, power: int):
    from proofs.certificate import Claim
    from proofs.claims import LevelClaimData

    return Claim("roa", system, LevelClaimData(V, level, power))


def run(args: argparse.Namespace) -> int:
    from proofs.verdict import Verdict  # see the note at the imports
    from verify.system_file import SystemFileError, load_system_file

    try:
        loaded = load_system_file(args.system)
    except SystemFileError as exc:
        print(f"verify roa: error: {exc}", file=sys.stderr)
        return 2
    search = getattr(args, "search_v", None)
    if search is not None and (search < 2 or search > 8 or search % 2):
        print(f"verify roa: error: --search-V: expected an even degree in 2..8, got {search}", file=sys.stderr)
        return 2
    from ._common import check_output_file, json_text

    check_output_file(args.json_out, "--json")  # before the search: a bad path is exit 2, not a late traceback
    check_output_file(args.certificate, "--certificate")
    summary, _ = roa_report(loaded, args.solver, args.seed, args.time_limit, not args.no_falsify,
                            args.certificate, getattr(args, "budget", 120.0), search, getattr(args, "ipopt", False))
    if args.json_out:
        try:
            with open(args.json_out, "w", encoding="utf-8") as fh:
                fh.write(json_text(summary, kind="roa"))
        except OSError as exc:
            print(f"verify roa: error: cannot write {args.json_out}: {exc.strerror}", file=sys.stderr)
            return 2
    lvl = summary["level_float"]
    print(f"{summary['verdict'].upper()} {loaded.name}: level {summary['level']}"
          + (f" (~{lvl:.6g})" if lvl is not None else "")
          + (f", upper bound {summary['upper_bound']:.6g}" if summary["upper_bound"] is not None else "")
          + (f" (gap {summary['gap']:.2%}, multiplier degree {summary['multiplier_degree']})"
             if summary.get("gap") is not None else "")
          + (f"; {summary['reason']}" if summary["reason"] else ""))
    red = summary.get("reductions")
    if red:
        cone = "DSOS (diagonally dominant Gram matrices, LPs), " if red.get("gram_cone") == "dd" else ""
        print(f"  SOS: {cone}{'Newton-polytope bases' if red['newton_polytope'] else 'full bases'}, "
              f"{red['sign_symmetries']} sign symmetries, {red['gram_blocks']} Gram blocks (largest "
              f"{red['largest_gram_block']}), {red['programs']} SDPs in the certified attempt")
    for note in summary.get("assumptions", []):
        print(f"  assumption: {note}")
    if summary.get("search"):
        steps = summary["search"]["iterations"]
        print(f"  V search (degree {search}): {len(steps)} certified iterates, sampled volume "
              + " -> ".join(f"{s['volume']:.4g}" for s in steps))
    return 0 if summary["verdict"] == Verdict.CERTIFIED.value else 1
