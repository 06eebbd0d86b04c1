"""One module per verb of the ``verify`` command line.

Each module exposes ``add_parser(subparsers) -> argparse.ArgumentParser`` and
``run(args) -> int`` (the exit code). :mod:`verify.cli` lists them in :data:`verify.cli.VERBS`.
"""
