"""Safe expression grammar: text -> sympy, never ``eval`` (part of the trusted core; ``hybrid.expr`` re-exports it).

Every string a user writes (reference inputs such as ``0.1*sin(0.2*t)``, dynamics of a
``verify roa`` system, guard expressions such as ``l13 < l23 and l23 > r1``) goes through the
LALR grammar below. Only whitelisted functions and the names the caller declares are accepted;
anything else is an :class:`ExpressionError` naming the offending token.

Numbers are converted to exact rationals (``0.1`` becomes ``1/10``), so that an expression means
the same thing to the symbolic derivation, the exact checker and the simulator.
"""

from __future__ import annotations

from collections.abc import Mapping
from fractions import Fraction
from typing import TYPE_CHECKING

from lark import Lark, Token, Transformer, v_args
from lark.exceptions import LarkError, UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, VisitError

from proofs.polynomial import Polynomial

if TYPE_CHECKING:
    import sympy as sp

__all__ = ["ExpressionError", "parse_expression", "parse_guard", "FUNCTIONS", "free_names"]  # noqa: F822 (__getattr__)


#: largest exponent of a number literal (``1e400``) and of a numeric power (``x^400``): bigger ones would make
#: sympy build huge integers before anything is checked
MAX_LITERAL_EXPONENT = 400


class ExpressionError(ValueError):
    """A string is not a valid expression of the safe grammar (the message says why)."""


_GRAMMAR = r"""
?start_expr: sum
?start_guard: disj

?disj: conj
     | disj "or" conj           -> or_
?conj: neg
     | conj "and" neg           -> and_
?neg: "not" neg                 -> not_
    | comparison
    | "(" disj ")"
comparison: sum COMPOP sum

?sum: product
    | sum "+" product           -> add
    | sum "-" product           -> sub
?product: unary
    | product "*" unary         -> mul
    | product "/" unary         -> div
?unary: power
    | "-" unary                 -> neg_
    | "+" unary
?power: atom
    | atom ("^" | "**") unary   -> pow
?atom: NUMBER                   -> number
     | NAME "(" [sum ("," sum)*] ")" -> call
     | NAME                     -> name
     | "(" sum ")"

COMPOP: "<=" | ">=" | "<" | ">" | "==" | "!="
NAME: /[A-Za-z_][A-Za-z_0-9]*/
NUMBER: /(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?/
%import common.WS
%ignore WS
"""

#: Functions a user may call: name -> (sympy's name of the function, arity). sympy is imported only when an
#: expression is built as a sympy tree (:func:`parse_expression`), not for :func:`parse_polynomial`, so that
#: ``verify roa`` on a polynomial system starts without it.
FUNCTION_NAMES: dict[str, tuple[str, int]] = {
    "sin": ("sin", 1),
    "cos": ("cos", 1),
    "tan": ("tan", 1),
    "exp": ("exp", 1),
    "log": ("log", 1),
    "sqrt": ("sqrt", 1),
    "abs": ("Abs", 1),
    "atan2": ("atan2", 2),
    "asin": ("asin", 1),
    "acos": ("acos", 1),
    "atan": ("atan", 1),
    "min": ("Min", 2),
    "max": ("Max", 2),
}
_KEYWORDS = {"and", "or", "not"}


def __getattr__(name: str):
    """``FUNCTIONS`` (name -> (sympy function, arity)) is built on first use (sympy's import time)."""
    if name == "FUNCTIONS":
        import sympy

        return {k: (getattr(sympy, fn), arity) for k, (fn, arity) in FUNCTION_NAMES.items()}
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

_PARSERS: dict[str, Lark] = {}


def _parser(start: str) -> Lark:
    if start not in _PARSERS:
        _PARSERS[start] = Lark(_GRAMMAR, start=start, parser="lalr", maybe_placeholders=False)
    return _PARSERS[start]


def _to_fraction(text: str) -> Fraction:
    mantissa, _, exponent = text.lower().partition("e")
    if exponent and abs(int(exponent)) > MAX_LITERAL_EXPONENT:
        raise ExpressionError(f"number {text!r}: exponent above {MAX_LITERAL_EXPONENT}")
    if len(mantissa) > MAX_LITERAL_EXPONENT:
        raise ExpressionError(f"number literal longer than {MAX_LITERAL_EXPONENT} digits")
    return Fraction(text)  # exact: '0.1' -> 1/10, '1e-3' -> 1/1000


def _to_rational(text: str):
    import sympy as sp  # a sympy tree is being built (parse_expression): sympy is loaded already

    frac = _to_fraction(text)
    return sp.Rational(frac.numerator, frac.denominator)


@v_args(inline=True)
class _ToSympy(Transformer):
    def __init__(self, names: Mapping[str, sp.Basic]):
        import sympy  # only when a sympy tree is asked for (start-up time of sympy-free callers)

        super().__init__()
        self._names = names
        self._sp = sympy
        self._functions = {k: (getattr(sympy, fn), arity) for k, (fn, arity) in FUNCTION_NAMES.items()}

    def number(self, tok: Token):
        return _to_rational(str(tok))

    def name(self, tok: Token):
        key = str(tok)
        if key in self._names:
            return self._names[key]
        if key == "pi":
            return self._sp.pi
        if key in FUNCTION_NAMES:
            raise ExpressionError(f"function '{key}' used without arguments (column {tok.column})")
        known = ", ".join(sorted(self._names)) or "none"
        raise ExpressionError(f"unknown name '{key}' (column {tok.column}); known names: {known}")

    def call(self, tok: Token, *args):
        key = str(tok)
        if key not in self._functions:
            raise ExpressionError(f"unknown function '{key}' (column {tok.column})")
        fn, arity = self._functions[key]
        if len(args) != arity:
            raise ExpressionError(f"function '{key}' takes {arity} argument(s), got {len(args)}")
        return fn(*args)

    def add(self, a, b):
        return a + b

    def sub(self, a, b):
        return a - b

    def mul(self, a, b):
        return a * b

    def div(self, a, b):
        if b == 0:
            raise ExpressionError("division by zero")
        return a / b

    def neg_(self, a):
        return -a

    def pow(self, a, b):
        sp = self._sp
        if isinstance(b, sp.Number) and abs(b) > MAX_LITERAL_EXPONENT:
            raise ExpressionError(f"power {b} above {MAX_LITERAL_EXPONENT}")
        if isinstance(a, sp.Number) and not isinstance(b, sp.Number):
            return a**b
        if isinstance(a, sp.Number) and isinstance(b, sp.Number) and a != 0 and abs(a) != 1 and (
                sp.log(abs(a), 2) * abs(b)).evalf() > 4096:
            raise ExpressionError(f"constant {a}^{b} is too large")
        return a**b

    def comparison(self, a, op: Token, b):
        sp = self._sp
        ops = {"<": sp.StrictLessThan, "<=": sp.LessThan, ">": sp.StrictGreaterThan,
               ">=": sp.GreaterThan, "==": sp.Eq, "!=": sp.Ne}
        return ops[str(op)](a, b, evaluate=False)

    def and_(self, a, b):
        return self._sp.And(a, b, evaluate=False)

    def or_(self, a, b):
        return self._sp.Or(a, b, evaluate=False)

    def not_(self, a):
        return self._sp.Not(a, evaluate=False)


def _parse(text: object, names: Mapping[str, sp.Basic], start: str):
    if not isinstance(text, str | int | float) or isinstance(text, bool):
        raise ExpressionError(f"expected an expression string, got {type(text).__name__}")
    text = str(text)
    if not text.strip():
        raise ExpressionError("empty expression")
    if len(text) > 10_000:
        raise ExpressionError("expression longer than 10000 characters")
    bad = [k for k in names if k in _KEYWORDS or k in FUNCTION_NAMES]
    if bad:
        raise ExpressionError(f"reserved word used as a name: {bad[0]}")
    try:
        tree = _parser(start).parse(text)
    except UnexpectedCharacters as exc:
        raise ExpressionError(f"syntax error at column {exc.column}: unexpected {text[exc.pos_in_stream]!r}") from None
    except UnexpectedEOF:
        raise ExpressionError("syntax error: unexpected end of expression") from None
    except UnexpectedInput as exc:
        col = getattr(exc, "column", "?")
        tok = getattr(exc, "token", None)
        what = f"unexpected {str(tok)!r}" if tok is not None and str(tok) else "unexpected end of expression"
        raise ExpressionError(f"syntax error at column {col}: {what}") from None
    except LarkError as exc:  # pragma: no cover - defensive
        raise ExpressionError(f"syntax error: {exc}") from None
    try:
        return _ToSympy(names).transform(tree)
    except VisitError as exc:
        if isinstance(exc.orig_exc, ExpressionError):
            raise exc.orig_exc from None
        raise ExpressionError(f"invalid expression: {exc.orig_exc}") from None
    except RecursionError:
        raise ExpressionError("expression nested too deeply") from None


def parse_expression(text: object, names: Mapping[str, sp.Basic]) -> sp.Expr:
    """Parse an arithmetic expression.

    Parameters
    ----------
    text : str
        The expression, e.g. ``"0.1*sin(0.2*t)"``.
    names : mapping of str to sympy objects
        The only free names allowed, e.g. ``{"t": sympy.Symbol("t", real=True)}``.

    Returns
    -------
    sympy.Expr
        With exact rational constants.

    Raises
    ------
    ExpressionError
        On a syntax error, an unknown name or function, or a comparison where a value is expected.
    """
    try:
        result = _parse(text, names, "start_expr")
    except RecursionError:
        raise ExpressionError("expression nested too deeply") from None
    import sympy as sp  # built by _ToSympy: loaded already

    if not isinstance(result, sp.Expr):
        raise ExpressionError("expected an arithmetic expression")
    return result


def parse_guard(text: object, names: Mapping[str, sp.Basic]) -> sp.Basic:
    """Parse a guard: comparisons joined by ``and``, ``or``, ``not`` and parentheses.

    Returns an unevaluated sympy Boolean (``And``/``Or``/``Not`` of relationals).
    """
    try:
        result = _parse(text, names, "start_guard")
    except ExpressionError as exc:
        if not str(exc).startswith("syntax error"):
            raise
        try:
            _parse(text, names, "start_expr")
        except ExpressionError:
            raise exc from None
        raise ExpressionError("a guard must be a comparison such as 'l13 < r1'") from None
    import sympy as sp  # built by _ToSympy: loaded already

    if isinstance(result, sp.Expr):
        raise ExpressionError("a guard must be a comparison such as 'l13 < r1'")
    return result


def free_names(expr: sp.Basic) -> set[str]:
    """Names of the free symbols of a parsed expression."""
    return {str(s) for s in expr.free_symbols}


# ---------------------------------------------------------------------------------------------- direct polynomials
class _NotPolynomial(Exception):
    """The fast path does not apply (the sympy path decides)."""


class _Angle:
    __slots__ = ("name",)

    def __init__(self, name: str):
        self.name = name


@v_args(inline=True)
class _ToPolynomial(Transformer):
    """Grammar tree -> :class:`proofs.polynomial.Polynomial`, ``sin``/``cos`` of a bare angle -> its recast names."""

    def __init__(self, variables, angles, names):
        super().__init__()
        self._variables = tuple(variables)
        self._angles = angles
        self._names = names

    def _poly(self, x):
        if isinstance(x, _Angle):
            raise _NotPolynomial
        return x

    def number(self, tok: Token):
        return Polynomial.constant(self._variables, _to_fraction(str(tok)))

    def name(self, tok: Token):
        key = str(tok)
        if key in self._angles:
            return _Angle(key)
        if key not in self._names or key not in self._variables:
            raise _NotPolynomial
        return Polynomial.variable(self._variables, key)

    def call(self, tok: Token, *args):
        key = str(tok)
        if key not in ("sin", "cos") or len(args) != 1 or not isinstance(args[0], _Angle):
            raise _NotPolynomial
        s_name, c_name = self._angles[args[0].name]
        return Polynomial.variable(self._variables, s_name if key == "sin" else c_name)

    def add(self, a, b):
        return self._poly(a) + self._poly(b)

    def sub(self, a, b):
        return self._poly(a) - self._poly(b)

    def mul(self, a, b):
        return self._poly(a) * self._poly(b)

    def div(self, a, b):
        b = self._poly(b)
        if b.degree() > 0 or b.is_zero():
            raise _NotPolynomial
        return self._poly(a).scale(1 / b.coefficient((0,) * len(self._variables)))

    def neg_(self, a):
        return -self._poly(a)

    def pow(self, a, b):
        b = self._poly(b)
        if b.degree() > 0:
            raise _NotPolynomial
        k = b.coefficient((0,) * len(self._variables))
        if k.denominator != 1 or not 0 <= k <= MAX_LITERAL_EXPONENT:
            raise _NotPolynomial
        return self._poly(a) ** int(k)


def parse_polynomial(text: str, variables, angles: Mapping[str, tuple[str, str]], names=None):
    """The exact polynomial of ``text`` over ``variables`` with ``sin(a)``, ``cos(a)`` of each angle ``a``
    replaced by its ``(sin, cos)`` names, or None when the text is not directly of that form (then the
    sympy path of :mod:`proofs.recast` decides, e.g. ``sin(2*e)``). ``names``: the variables the text may
    use (default all). No sympy, no eval: the grammar's tree is evaluated in exact polynomial arithmetic.
    """
    if not isinstance(text, str) or not text.strip() or len(text) > 10_000:
        return None
    try:
        tree = _parser("start_expr").parse(text)
        allowed = set(variables) if names is None else set(names)
        result = _ToPolynomial(variables, angles, allowed).transform(tree)
    except (LarkError, RecursionError, ExpressionError, _NotPolynomial):
        return None
    except VisitError:
        return None
    return None if isinstance(result, _Angle) else result
