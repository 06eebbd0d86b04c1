"""The ``verify`` command line: ``verify VERB ...`` (also ``python -m verify``).

Exit codes: 0 success / all claims hold, 1 a check failed (a gap, a refuted claim, an invalid
certificate), 2 bad input (one line on stderr naming file, key and reason; no traceback).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from hybrid.errors import InputError

from . import __version__

#: verb -> module implementing it (see :mod:`verify.commands`)
VERBS: dict[str, str] = {
    "model": "verify.commands.model",
    "check-guards": "verify.commands.check_guards",
    "derive": "verify.commands.derive",
    "roa": "verify.commands.roa",
    "check-certificate": "verify.commands.check_certificate",
    "bounds": "verify.commands.bounds",
    "check-composition": "verify.commands.check_composition",
    "simulate": "verify.commands.simulate",
    "montecarlo": "verify.commands.montecarlo",
    "sweep": "verify.commands.sweep",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, like every other bad input
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="verify", description="formcert: certify hybrid formation control of robots.")
    parser.add_argument("--version", action="version", version=f"formcert {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", parser_class=_Parser)
    for module_name in VERBS.values():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue  # verb not built yet
            raise
        p = module.add_parser(sub)
        p.add_argument("--version", action="version", version=f"formcert {__version__}")
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "verb", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args))
    except InputError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
