"""Atomic file writes: the one home of "a reader (or a crash) never sees half a file".

Every report, table, certificate, cache entry and store record formcert writes goes through :func:`atomic_write_bytes`:
the data goes to a temporary file in the target's directory, is flushed (and fsync'ed when asked), and is
renamed over the target, so the target is either the old file or the complete new one.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from hybrid.errors import InputError

__all__ = ["OutputError", "atomic_write_bytes", "atomic_write_text"]


class OutputError(InputError):
    """An output path that cannot be written (a directory, a missing parent directory)."""


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, durable: bool = False,
                       private: bool = False) -> None:
    """Write ``data`` to ``path`` atomically (temporary file + rename).

    Parameters
    ----------
    path : path-like
        The target file; its directory must exist.
    data : bytes
        The complete new contents.
    durable : bool
        ``fsync`` the data before the rename (stores that must survive a power cut).
    private : bool
        Keep ``mkstemp``'s mode 0600; otherwise the file gets the mode ``open()`` would give it (umask).

    Raises
    ------
    OutputError
        ``path`` is a directory or its parent directory does not exist.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: is a directory")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{path}: directory {parent} does not exist")
    fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            if durable:
                os.fsync(fh.fileno())  # the rename must not overtake the data on a power cut
        if not private:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike, text: str, *, durable: bool = False) -> None:
    """:func:`atomic_write_bytes` of ``text`` encoded as UTF-8."""
    atomic_write_bytes(path, text.encode("utf-8"), durable=durable)
