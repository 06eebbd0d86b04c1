"""Safe expression grammar for user input: :mod:`proofs.expr` (the trusted core owns the grammar), with the
errors raised as :class:`hybrid.errors.InputError` so that the CLI reports them as bad input (exit 2).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from proofs import expr as _core
from proofs.expr import free_names

from .errors import InputError

if TYPE_CHECKING:
    import sympy as sp

__all__ = ["ExpressionError", "parse_expression", "parse_guard", "FUNCTIONS", "free_names"]  # noqa: F822 (__getattr__)


def __getattr__(name: str):
    """``FUNCTIONS`` from :mod:`proofs.expr`, built on first use (it imports sympy)."""
    if name == "FUNCTIONS":
        return _core.FUNCTIONS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class ExpressionError(InputError, _core.ExpressionError):
    """A string is not a valid expression of the safe grammar (the message says why)."""


def parse_expression(text: object, names: Mapping[str, sp.Basic]) -> sp.Expr:
    """:func:`proofs.expr.parse_expression`, raising :class:`ExpressionError`."""
    try:
        return _core.parse_expression(text, names)
    except _core.ExpressionError as exc:
        raise ExpressionError(str(exc)) from None


def parse_guard(text: object, names: Mapping[str, sp.Basic]) -> sp.Basic:
    """:func:`proofs.expr.parse_guard`, raising :class:`ExpressionError`."""
    try:
        return _core.parse_guard(text, names)
    except _core.ExpressionError as exc:
        raise ExpressionError(str(exc)) from None
