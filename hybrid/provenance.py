"""What produced a result: the one home of ``versions()``, recorded in every report, simulation and store."""

from __future__ import annotations

import platform
from importlib.metadata import PackageNotFoundError, version

__all__ = ["versions", "RECORDED_PACKAGES"]

#: every package whose version can change a result
RECORDED_PACKAGES = ("formcert", "numpy", "scipy", "sympy", "cvxpy", "clarabel", "scs", "casadi", "z3-solver",
                     "python-flint", "numba")


def versions() -> dict[str, str]:
    """Versions of Python, the platform and every package in :data:`RECORDED_PACKAGES` ("not installed" if absent).

    Read from the installed distributions' metadata, so no package is imported.
    """
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in RECORDED_PACKAGES:
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out
