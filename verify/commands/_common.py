"""Helpers shared by the verb modules: config loading, JSON output, provenance."""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
from pathlib import Path

from hybrid.config import load_config
from hybrid.errors import InputError
from hybrid.formation import Formation


class OutputError(InputError):
    """An output path cannot be written."""


def add_config_argument(parser) -> None:
    parser.add_argument("config", metavar="CONFIG", help="formation config (YAML)")


def load(path: str) -> Formation:
    return load_config(path)


def versions() -> dict[str, str]:
    """Versions of everything that can change a result (recorded in every report)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("formcert", "numpy", "scipy", "sympy", "cvxpy", "clarabel", "scs", "casadi", "z3-solver",
                "python-flint"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def write_json_atomic(path: str | os.PathLike, data) -> None:
    """Write JSON so that a reader never sees half a file (temp file + rename)."""
    path = Path(path)
    if path.exists() and path.is_dir():
        raise OutputError(f"{path}: is a directory")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.exists():
        raise OutputError(f"{path}: directory {parent} does not exist")
    fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, indent=2, sort_keys=False, default=str)
            fh.write("\n")
        # mkstemp creates the file 0600; a report is an ordinary file: the mode open() would give it
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def stderr(msg: str) -> None:
    sys.stderr.write(msg + "\n")
    sys.stderr.flush()
