"""Helpers shared by the verb modules: config loading, output paths, strict JSON, provenance, progress.

Every JSON report a verb writes goes through :func:`write_json_atomic`: strict JSON (``NaN`` and
``inf`` become ``null``, never the non-standard tokens), with ``format`` (``formcert-<kind>/1``),
``formcert_version`` and ``units`` keys first. Every output path is checked by
:func:`check_output_file` / :func:`check_output_dir` *before* the work starts, so a typo in a folder
name is a one-line error (exit 2) and not a traceback after a long run.
"""

from __future__ import annotations

import json
import math
import os
import sys
import threading
import time
from pathlib import Path

from verify.files import OutputError, atomic_write_text

#: the unit convention of every JSON report (stated in the file under ``units``)
UNITS = ("SI units: lengths in m, times in s, speeds in m/s, turn rates in rad/s; angles in rad, except keys "
         "ending in _deg (degrees)")


def add_config_argument(parser) -> None:
    parser.add_argument("config", metavar="CONFIG", help="formation config (YAML)")


def load(path: str):
    """Load a formation config (:func:`hybrid.config.load_config`)."""
    from hybrid.config import load_config

    return load_config(path)


# ---- output paths, checked before any work ---------------------------------------------------------
def check_output_file(path, flag: str, suffixes: tuple[str, ...] | None = None) -> Path | None:
    """Refuse (``OutputError``) an output file that cannot be written, before any work is done.

    Parameters
    ----------
    path : str or os.PathLike or None
        The file named on the command line (None: the flag was not given; nothing is checked).
    flag : str
        The flag's name for the message (``--json``).
    suffixes : tuple of str, optional
        Allowed lower-case suffixes (``(".png", ".svg")``).

    Returns
    -------
    pathlib.Path or None
    """
    if path is None:
        return None
    p = Path(path)
    if suffixes and p.suffix.lower() not in suffixes:
        raise OutputError(f"{flag} {p}: the file must end in {' or '.join(suffixes)}")
    if p.is_dir():
        raise OutputError(f"{flag} {p}: is a directory, not a file")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise OutputError(f"{flag} {p}: directory {parent} does not exist")
    if not parent.is_dir():
        raise OutputError(f"{flag} {p}: {parent} is not a directory")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"{flag} {p}: directory {parent} is not writable")
    if p.exists() and not os.access(p, os.W_OK):
        raise OutputError(f"{flag} {p}: file is not writable")
    return p


def check_output_dir(path, flag: str) -> Path | None:
    """Refuse an output directory that cannot be created or written (it may exist, or its parent must)."""
    if path is None:
        return None
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise OutputError(f"{flag} {p}: exists and is not a directory")
        if not os.access(p, os.W_OK):
            raise OutputError(f"{flag} {p}: directory is not writable")
        return p
    parent = p.parent if str(p.parent) else Path(".")
    probe = parent
    while not probe.exists():  # mkdir -p would create the missing parents: the first existing one decides
        probe = probe.parent
    if not probe.is_dir():
        raise OutputError(f"{flag} {p}: {probe} is not a directory")
    if not os.access(probe, os.W_OK):
        raise OutputError(f"{flag} {p}: directory {probe} is not writable")
    return p


# ---- strict JSON -----------------------------------------------------------------------------------
def strict(obj):
    """A copy of ``obj`` that :func:`json.dumps` accepts with ``allow_nan=False``.

    ``NaN``/``inf`` become ``None``, numpy scalars and arrays become Python numbers and lists,
    tuples become lists, ``Fraction`` becomes its exact string ``"p/q"``, other objects their ``str``.
    """
    if obj is None or isinstance(obj, bool | str):
        return obj
    if isinstance(obj, int):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): strict(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        return [strict(v) for v in obj]
    tolist = getattr(obj, "tolist", None)  # numpy arrays and scalars
    if callable(tolist):
        return strict(tolist())
    from fractions import Fraction

    if isinstance(obj, Fraction):
        return f"{obj.numerator}/{obj.denominator}" if obj.denominator != 1 else str(obj.numerator)
    if hasattr(obj, "name") and hasattr(obj, "value") and type(obj).__module__ != "builtins":  # enums
        return obj.name
    try:
        f = float(obj)
    except (TypeError, ValueError):
        return str(obj)
    return f if math.isfinite(f) else None


def report_header(kind: str) -> dict:
    """``format``, ``formcert_version`` and ``units``: the first keys of every JSON report."""
    from verify import __version__

    return {"format": f"formcert-{kind}/1", "formcert_version": __version__, "units": UNITS}


def json_text(data, kind: str | None = None) -> str:
    """Strict JSON text of ``data`` (with the report header when ``kind`` is given)."""
    if kind is not None:
        data = {**report_header(kind), **{k: v for k, v in data.items() if k not in ("format", "formcert_version")}}
    return json.dumps(strict(data), indent=2, allow_nan=False) + "\n"


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write text so that a reader never sees half a file (see :mod:`verify.files`)."""
    atomic_write_text(path, text)


def write_json_atomic(path: str | os.PathLike, data, kind: str | None = None) -> None:
    """Write a strict JSON report atomically (``kind``: adds ``format: formcert-<kind>/1`` and the version)."""
    write_text_atomic(path, json_text(data, kind))


def stderr(msg: str) -> None:
    sys.stderr.write(msg + "\n")
    sys.stderr.flush()


# ---- progress --------------------------------------------------------------------------------------
class Progress:
    """Progress lines on stderr, ``[  12.3s] message``, with a heartbeat on long silent steps.

    Whatever the stream (a terminal or a log file), a line appears at least every ``heartbeat``
    seconds while work is going on: when the work itself says nothing, the heartbeat repeats the
    last message with the time spent in it. ``quiet`` silences everything.

    Use as a context manager (the heartbeat thread stops on exit) and call it with each message.
    """

    def __init__(self, quiet: bool = False, heartbeat: float = 3.0, stream=None):
        self.quiet, self.heartbeat = quiet, heartbeat
        self.stream = stream if stream is not None else sys.stderr
        self.start = time.perf_counter()
        self._last_msg = "starting"
        self._msg_time = self._line_time = self.start
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None

    def __call__(self, msg: str) -> None:
        with self._lock:
            self._last_msg = msg
            self._msg_time = self._line_time = time.perf_counter()
            self._write(msg)

    def _write(self, msg: str) -> None:
        if not self.quiet:
            self.stream.write(f"[{time.perf_counter() - self.start:6.1f}s] {msg}\n")
            self.stream.flush()

    def _beat(self) -> None:
        while not self._stop.wait(min(0.5, self.heartbeat)):
            with self._lock:
                now = time.perf_counter()
                if now - self._line_time >= self.heartbeat:
                    self._write(f"... still {self._last_msg} ({now - self._msg_time:.0f} s in this step)")
                    self._line_time = now

    def __enter__(self):
        if not self.quiet and self.heartbeat > 0:
            self._thread = threading.Thread(target=self._beat, name="formcert-progress", daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        return False
