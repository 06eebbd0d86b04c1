"""The ``verify`` command line: ``verify VERB ...`` (also ``python -m verify``).

Exit codes: 0 success / all claims hold, 1 a check failed (a gap, a refuted claim, an invalid
certificate), 2 bad input (one line on stderr naming file, key and reason; no traceback).

Start-up is kept short: :func:`build_parser` imports no verb module (and so no sympy, cvxpy, ...)
unless it is asked for that verb's parser; ``verify --version`` and ``verify --help`` import nothing
heavy, and ``verify VERB ...`` imports only that verb's module.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from hybrid.errors import InputError

from . import __version__

#: verb -> (module implementing it, one-line help shown by ``verify --help``); see :mod:`verify.commands`
VERBS: dict[str, tuple[str, str]] = {
    "model": ("verify.commands.model", "print the formation model"),
    "check-guards": ("verify.commands.check_guards",
                     "decide exactly (z3) whether switching rules cover every case and never overlap"),
    "derive": ("verify.commands.derive",
               "derive the paper's kinematics, control laws and closed loops and check each claim"),
    "roa": ("verify.commands.roa", "largest certified region of attraction of a polynomial system"),
    "check-certificate": ("verify.commands.check_certificate",
                          "check a formcert certificate exactly (rational arithmetic)"),
    "bounds": ("verify.commands.bounds",
               "certified orientation bounds and admissible initial orientations (Theorems 2.1, 2.2)"),
    "check-composition": ("verify.commands.check_composition",
                          "certify every controller's domain and goal and every prepares relation"),
    "simulate": ("verify.commands.simulate", "simulate a formation (batch RK4, camera model, EKF, supervisor)"),
    "montecarlo": ("verify.commands.montecarlo", "Monte Carlo check of controllers' regions (ideal and EKF)"),
    "sweep": ("verify.commands.sweep",
              "composition check (and Monte Carlo) over a grid or random design of config parameters"),
    "report": ("verify.commands.report",
               "the whole check as one self-contained HTML page (and Markdown): figures, verdicts, bounds"),
    "synthesize-supervisor": ("verify.commands.synthesize_supervisor",
                              "write the config with switching rules built from the certified domains"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, like every other bad input
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _verb_of(argv: list[str]) -> str | None:
    """The verb named on the command line (the first argument that is not an option), if any."""
    for arg in argv:
        if not arg.startswith("-"):
            return arg if arg in VERBS else None
    return None


def build_parser(verb: str | None = None) -> argparse.ArgumentParser:
    """The ``verify`` parser; only ``verb``'s module is imported (none when ``verb`` is None).

    Parameters
    ----------
    verb : str, optional
        The verb whose full argument list is wanted. The other verbs get a placeholder sub-parser
        with their one-line help, so ``verify --help`` lists every verb without importing any.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = _Parser(prog="verify", description="formcert: certify hybrid formation control of robots.")
    parser.add_argument("--version", action="version", version=f"formcert {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", parser_class=_Parser)
    for name, entry in VERBS.items():
        # an entry is (module, one-line help); a bare module name is accepted too (no help line then)
        module_name, help_text = (entry, None) if isinstance(entry, str) else entry
        if name != verb:
            sub.add_parser(name, help=help_text, add_help=False)
            continue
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


def _bad_input(exc: ValueError) -> bool:
    """The model's :class:`InputError` or the campaign engine's ``CampaignInputError`` (not a bug).

    The campaign's class is looked up among the loaded modules: importing it here would load numpy at
    start-up, and it cannot have been raised if its module was never imported.
    """
    campaign = sys.modules.get("verify.campaign.errors")
    return isinstance(exc, InputError) or (campaign is not None and isinstance(exc, campaign.CampaignInputError))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_verb_of(argv))
    args = parser.parse_args(argv)
    if not getattr(args, "verb", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args))
    except ValueError as exc:  # bad input: one line per problem (a config error can carry several)
        if not _bad_input(exc):
            raise
        for line in str(exc).splitlines() or [type(exc).__name__]:
            sys.stderr.write(f"error: {line}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
