"""Atomic file writes for the search and the command line: :mod:`hybrid.files` is their one home (the lowest
floor that writes files, so that the model cache of :mod:`hybrid.disk_cache` can use them too)."""

from hybrid.files import OutputError, atomic_write_bytes, atomic_write_text

__all__ = ["OutputError", "atomic_write_bytes", "atomic_write_text"]
