"""Exceptions for bad user input. The CLI prints ``str(exc)`` on one line and exits 2."""

from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """Base class of every error caused by a user's file or flag (never by a bug)."""
