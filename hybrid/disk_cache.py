"""A disk cache for pure symbolic derivations (sympy), shared by every process of a machine.

Building a controller's closed loop in sympy (the linearising laws, the internal dynamics of a follower and
of a follower whose leader runs its own law, the recast into sines and cosines) costs seconds per process,
and every ``verify`` command, notebook kernel and test worker used to pay it again. A function decorated
with :func:`disk_cached` stores its result under a key of

* the function's module and name and its arguments (sympy objects by ``srepr``, so that ``x`` with and
  without assumptions are different keys),
* the source of every module of formcert (:func:`source_digest`: any edit to the code is a miss), and
* the versions of Python, sympy and python-flint,

and loads it on the next call with the same key, in any process.

**What it may hold.** Only results of deterministic functions of their arguments, on the search side of
the checker: a model loaded from the cache is used to *search* for certificates, and the trusted checker
(:mod:`proofs`) re-derives every closed loop it accepts from the controller's specification without this
cache or sympy, so a damaged entry can make a search fail, never make a wrong certificate pass. A file
that cannot be read is a miss (the result is computed and stored again); a directory that cannot be
written leaves the caching out, never the result.

**Where.** ``$FORMCERT_CACHE_DIR/models`` if that variable is set, else ``$XDG_CACHE_HOME/formcert/models``
(``~/.cache/formcert/models``). ``FORMCERT_CACHE_DIR=off`` (or empty) turns the cache off. Entries are
pickles written atomically; as with any pickle store, the directory must be one you trust.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib.util
import os
import pickle
import platform
from collections.abc import Callable
from fractions import Fraction
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import sympy

from .files import atomic_write_bytes

__all__ = ["CACHE_ENV", "cache_root", "source_digest", "disk_cached", "derivation_key"]

#: the environment variable naming the cache root ("off" or empty: no disk cache)
CACHE_ENV = "FORMCERT_CACHE_DIR"
#: the packages whose source is part of every key
PACKAGES = ("proofs", "hybrid", "verify", "sim")
#: bump when the entry layout changes
FORMAT = "formcert-derivation-cache/1"


def cache_root() -> Path | None:
    """The cache root (see the module docstring), or None when the cache is turned off."""
    value = os.environ.get(CACHE_ENV)
    if value is not None:
        return None if value.strip().lower() in ("", "off", "none", "0") else Path(value)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "formcert"


@functools.cache
def source_digest() -> str:
    """SHA-256 over the relative path and bytes of every ``.py`` file of formcert's packages (computed once)."""
    h = hashlib.sha256()
    for package in PACKAGES:
        spec = importlib.util.find_spec(package)  # locates the package without importing it
        if spec is None or not spec.submodule_search_locations:
            continue
        root = Path(next(iter(spec.submodule_search_locations))).resolve()
        for path in sorted(root.rglob("*.py")):
            h.update(f"{package}/{path.relative_to(root)}".encode())
            h.update(b"\0")
            h.update(path.read_bytes())
            h.update(b"\0")
    return h.hexdigest()


@functools.cache
def _versions() -> str:
    out = [platform.python_version()]
    for pkg in ("sympy", "python-flint"):
        try:
            out.append(f"{pkg}={version(pkg)}")
        except PackageNotFoundError:
            out.append(f"{pkg}=absent")
    return ";".join(out)


def _spell(value) -> str:
    """An unambiguous spelling of an argument, or TypeError when there is none.

    Only values whose spelling determines them are accepted: None, booleans, integers, floats (``repr`` is
    exact), strings, Fractions, sympy objects (``srepr``: names *and* assumptions), and tuples, lists and
    dataclasses of these, spelled field by field. Anything else (a lambda, an object printed by its address,
    a container whose ``repr`` could merge two different values) is not cached.
    """
    if value is None or isinstance(value, bool | int | float | str | Fraction):
        return f"{type(value).__name__}:{value!r}"
    if isinstance(value, sympy.Basic):
        return sympy.srepr(value)
    if isinstance(value, tuple | list):
        return f"{type(value).__name__}({', '.join(_spell(v) for v in value)})"
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = ", ".join(f"{f.name}={_spell(getattr(value, f.name))}" for f in dataclasses.fields(value))
        return f"{type(value).__module__}.{type(value).__qualname__}({fields})"
    raise TypeError(f"no unambiguous spelling for a {type(value).__name__}")


def derivation_key(function: Callable, args: tuple) -> str:
    """The cache key of ``function(*args)`` (hex SHA-256)."""
    h = hashlib.sha256()
    for part in (FORMAT, function.__module__, function.__qualname__, _spell(args), source_digest(), _versions()):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


def disk_cached(function: Callable) -> Callable:
    """Decorate a deterministic function of hashable arguments so that its results persist on disk.

    Positional arguments only (they are the key). Combine with :func:`functools.lru_cache` (outside) to
    keep a process from reading the same entry twice.
    """

    @functools.wraps(function)
    def wrapper(*args):
        root = cache_root()
        if root is None:
            return function(*args)
        try:
            path = root / "models" / f"{derivation_key(function, args)}.pickle"
        except TypeError:  # an argument without a stable spelling: computed, never cached
            return function(*args)
        try:
            return pickle.loads(path.read_bytes())
        except FileNotFoundError:
            pass
        except Exception:  # a truncated or foreign entry is a miss, whatever unpickling raised
            pass
        value = function(*args)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(path, pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        except (OSError, pickle.PicklingError, TypeError, AttributeError):
            pass  # an unwritable cache, or a value that does not pickle: the result stands, uncached
        return value

    wrapper.uncached = function  # the derivation itself, for tests that must run it
    return wrapper
