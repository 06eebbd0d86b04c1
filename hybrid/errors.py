"""Exceptions for bad user input. The CLI prints ``str(exc)`` on one line and exits 2."""

from __future__ import annotations

__all__ = ["InputError", "ConfigError", "printable"]


class InputError(ValueError):
    """Base class of every error caused by a user's file or flag (never by a bug)."""


class ConfigError(InputError):
    """A config (or other YAML input) file is unreadable or invalid.

    ``str()`` is one line ``FILE: KEY: reason`` per problem; :attr:`key` and :attr:`reason` are the
    first problem's, :attr:`problems` the list of every ``(key, reason)``.
    """

    def __init__(self, file: str, key: str, reason: str, more: list[tuple[str, str]] | None = None):
        key = printable(key)
        self.file, self.key, self.reason = file, key, " ".join(str(reason).split())
        self.problems = [(key, self.reason)] + [(printable(k), " ".join(str(r).split())) for k, r in (more or [])]
        super().__init__("\n".join(f"{file}: {k or '<root>'}: {r}" for k, r in self.problems))


def printable(key) -> str:
    """A key as one printable line: control characters (a key may hold any, e.g. ``\\r``) are escaped."""
    text = str(key)
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in text)
