"""``verify derive CONFIG [--json FILE]``: check the paper's formulas line by line for a config.

Prints the claims table (id, verdict, condition or counterexample, evidence) and optionally writes
every row as JSON. Exit 0 when the derivation ran (a refuted claim of the paper is a finding, not a
failure of the tool), 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
import time

from hybrid.errors import InputError

from ._common import check_output_file, load, write_json_atomic

__all__ = ["add_parser", "run", "DeriveOutputError"]


class DeriveOutputError(InputError):
    """The ``--json`` file cannot be written."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "derive", help="derive the paper's kinematics, control laws and closed loops and check each claim",
        description="Check the paper's formulas line by line for a formation config: prints the claims table "
                    "(id, verdict, condition or counterexample, evidence); exit 0 when the derivation ran.",
    )
    p.add_argument("config", metavar="CONFIG", help="formation config (YAML)")
    p.add_argument("--json", metavar="FILE", dest="json_file", help="write every claim as JSON to FILE")
    p.add_argument("--width", type=int, default=110, help="wrap the table at this width (default 110)")
    return p


def run(args) -> int:
    from hybrid.paper_claims import build_claims  # heavy (sympy derivations): import only when used

    formation = load(args.config)
    check_output_file(args.json_file, "--json")
    start = time.perf_counter()
    claims = build_claims(formation)
    elapsed = time.perf_counter() - start
    counts = {v: sum(c.verdict == v for c in claims) for v in ("confirmed", "conditional", "refuted")}
    if args.json_file:
        payload = {"config": str(args.config), "formation": formation.name,
                   "claims": [c.as_dict() for c in claims], "counts": counts}
        try:
            write_json_atomic(args.json_file, payload, kind="claims")
        except OSError as exc:
            raise DeriveOutputError(f"{args.json_file}: cannot write: {exc.strerror}") from None
    out = sys.stdout
    out.write(f"claims of 'Hybrid Control of Formations of Robots' for {formation.name} "
              f"({len(formation.robots)} robots, {len(formation.modes)} modes)\n")
    id_w = max(len(c.id) for c in claims)
    width = max(args.width, 60)
    for c in claims:
        out.write(f"{c.id:<{id_w}}  {c.verdict:<11}  ")
        indent = " " * (id_w + 15)
        body = textwrap.wrap(c.condition_or_counterexample, width - len(indent)) or [""]
        out.write(body[0] + "\n")
        for line in body[1:]:
            out.write(indent + line + "\n")
        for line in textwrap.wrap("evidence: " + c.evidence, width - len(indent)):
            out.write(indent + line + "\n")
    out.write(f"{len(claims)} claims: {counts['confirmed']} confirmed, {counts['conditional']} conditional, "
              f"{counts['refuted']} refuted ({elapsed:.1f} s)\n")
    return 0
