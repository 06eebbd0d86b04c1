"""``verify synthesize-supervisor CONFIG -o OUT.yaml``: switching rules derived from the certificates.

Certifies the config's controllers (``check-composition``'s domains, goals and prepares relations), builds
rules that hand a robot over to a controller only inside that controller's certified domain
(:mod:`verify.supervisor_synthesis`), writes the config with those rules and re-checks them (parsed back,
``check-guards``). Exit 0 when the written rules are complete and disjoint, 1 otherwise, 2 on bad input.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

from ._common import OutputError, load

__all__ = ["add_parser", "run", "synthesized_yaml"]


def add_parser(subparsers):
    p = subparsers.add_parser("synthesize-supervisor", help="switching rules built from the certified domains",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("config", metavar="CONFIG", help="formation config (YAML)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.yaml", help="where to write the new config")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    return p


def synthesized_yaml(config_path: str, synthesis) -> str:
    """The config's text with its top-level ``switching`` block replaced by the synthesized rules.

    Everything else (comments included) is kept as written; the result is re-parsed by the caller.
    """
    import re

    lines = Path(config_path).read_text().splitlines()
    block = ["# switching rules written by `verify synthesize-supervisor`: a robot is handed over to a controller only",
             "# inside that controller's certified domain (verify/supervisor_synthesis.py); re-run the command rather",
             "# than editing them by hand.", "switching:"]
    for robot in dict.fromkeys(r.robot for r in synthesis.rules):
        block.append(f"  {robot}:")
        for r in synthesis.rules:
            if r.robot == robot:
                block.append(f"    - {{when: {json.dumps(r.when)}, use: {r.use}}}  # {r.why}")
    top = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*\s*:")
    start = next((i for i, ln in enumerate(lines) if ln.startswith("switching:")), None)
    if start is None:
        out = lines + block
    else:
        end = next((i for i in range(start + 1, len(lines)) if top.match(lines[i])), len(lines))
        while end > start + 1 and lines[end - 1].lstrip().startswith("#"):
            end -= 1  # comments just above the next key belong to it
        out = lines[:start] + block + lines[end:]
    return "\n".join(out) + "\n"


def run(args) -> int:
    from verify.composition import CompositionOptions, check_composition
    from verify.guards_check import check_guards
    from verify.supervisor_synthesis import synthesize_rules

    formation = load(args.config)
    out = Path(args.output)
    if out.exists() and out.is_dir():
        raise OutputError(f"{out}: is a directory")
    if not (out.parent if str(out.parent) else Path(".")).exists():
        raise OutputError(f"{out}: directory {out.parent} does not exist")
    start = time.perf_counter()

    def progress(msg):
        if not args.quiet:
            sys.stderr.write(f"[{time.perf_counter() - start:6.1f}s] {msg}\n")

    report = check_composition(formation, args.config, CompositionOptions(switched=False, run=False), progress)
    synthesis = synthesize_rules(formation, report.controllers, report.paths)
    text = synthesized_yaml(args.config, synthesis)
    from hybrid.config import load_config_text  # here: it loads sympy, and `--help` must start fast

    new = load_config_text(text, str(out))  # the written rules parse (and name only known controllers)
    guards = check_guards(new)
    fd, tmp = tempfile.mkstemp(dir=out.parent if str(out.parent) else ".", prefix=f".{out.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    for robot, boxes in synthesis.boxes.items():
        for ctrl, box in boxes:
            print(f"{robot}: {ctrl:10s} box {box}")
    for r in synthesis.rules:
        print(f"{r.robot}: use {r.use:10s} when {r.when}")
    for n in synthesis.notes:
        print(f"note: {n}")
    print(f"switching rules: {'complete and disjoint' if guards.ok else f'{len(guards.issues)} issue(s)'}")
    for i in guards.issues:
        print(f"  {i.kind}: {i.robot}: {i.detail}")
    print(f"wrote {out}")
    return 0 if guards.ok else 1
