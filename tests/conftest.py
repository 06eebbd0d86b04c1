"""Tests mirror the packages (``tests/proofs/``, ``tests/hybrid/``, ``tests/sim/``, ``tests/verify/...``), so a
module's tests are found by its path. Shared test fixtures live here at the top: ``formcert_systems`` (ROA
systems written by others) and ``formcert_regions`` (published numbers), importable from every subfolder."""

import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def pytest_configure(config):
    """One derivation cache (:mod:`hybrid.disk_cache`) per test session, unless ``FORMCERT_CACHE_DIR`` is set.

    Set here, in the process that starts the xdist workers, so that the workers, the ``verify`` subprocesses and
    the notebook kernels inherit it: a sympy model is derived once per session, not once per process, and no
    test reads entries an earlier session (or another checkout) wrote.
    """
    if os.environ.get("PYTEST_XDIST_WORKER") or "FORMCERT_CACHE_DIR" in os.environ:
        return
    config._formcert_cache = tempfile.TemporaryDirectory(prefix="formcert-test-cache-")
    os.environ["FORMCERT_CACHE_DIR"] = config._formcert_cache.name


def pytest_unconfigure(config):
    holder = getattr(config, "_formcert_cache", None)
    if holder is not None:
        os.environ.pop("FORMCERT_CACHE_DIR", None)
        holder.cleanup()
