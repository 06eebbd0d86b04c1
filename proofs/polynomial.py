"""Exact sparse multivariate polynomials with rational coefficients.

A :class:`Polynomial` is a fixed tuple of variable names plus a mapping from exponent tuples to
:class:`fractions.Fraction` coefficients (zero coefficients are never stored). All arithmetic is exact;
there is no floating point anywhere in this module.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Iterable, Mapping, Sequence
from fractions import Fraction

from proofs.exceptions import CertificateFormatError, PolynomialError

__all__ = ["Polynomial", "parse_rational", "format_rational", "monomials_up_to_degree", "MAX_RATIONAL_CHARS",
           "MAX_DEGREE", "MAX_TERMS"]

Monomial = tuple[int, ...]

#: limits on what a certificate may contain (``proofs/FORMAT.md``, "Limits"); above them a file is refused
#: before any arithmetic, so that a small hostile file cannot keep the checker busy
MAX_RATIONAL_CHARS = 1000  # characters of one rational string "p/q" (numerator and denominator digits)
MAX_DEGREE = 64  # total degree of one monomial (exponent list or term of a polynomial)
MAX_TERMS = 20000  # terms of one polynomial

_RATIONAL = re.compile(r"[+-]?(\d+(/\d+)?|\d*\.\d+)")


def parse_rational(text: object, where: str = "value") -> Fraction:
    """Parse ``"p/q"``, ``"p"`` or an int into a Fraction (floats are refused: they are not exact)."""
    if isinstance(text, bool):
        raise CertificateFormatError(f"{where}: expected a rational string, got a boolean")
    if isinstance(text, int):
        if text.bit_length() > 4 * MAX_RATIONAL_CHARS:
            raise CertificateFormatError(f"{where}: integer above the size limit ({MAX_RATIONAL_CHARS} digits)")
        return Fraction(text)
    if not isinstance(text, str):
        raise CertificateFormatError(f"{where}: expected a rational string such as '3/7', got {type(text).__name__}")
    if len(text) > MAX_RATIONAL_CHARS:
        raise CertificateFormatError(f"{where}: rational longer than {MAX_RATIONAL_CHARS} characters")
    if not _RATIONAL.fullmatch(text.strip()):
        raise CertificateFormatError(f"{where}: {text[:40]!r} is not a rational number (p, p/q or a decimal)")
    try:
        value = Fraction(text.strip())
    except (ValueError, ZeroDivisionError):
        raise CertificateFormatError(f"{where}: {text!r} is not a rational number") from None
    return value


def format_rational(value: Fraction | int) -> str:
    """``Fraction(3, 7)`` -> ``"3/7"``; integers without a denominator."""
    value = Fraction(value)
    return str(value.numerator) if value.denominator == 1 else f"{value.numerator}/{value.denominator}"


def monomials_up_to_degree(nvars: int, degree: int, min_degree: int = 0) -> list[Monomial]:
    """All exponent tuples of total degree in ``[min_degree, degree]``, in graded order."""
    result: list[Monomial] = []
    for d in range(max(min_degree, 0), degree + 1):
        for combo in itertools.combinations_with_replacement(range(nvars), d):
            mono = [0] * nvars
            for i in combo:
                mono[i] += 1
            result.append(tuple(mono))
    return result


class Polynomial:
    """Immutable sparse polynomial :math:`p(x) = \\sum_\\alpha c_\\alpha x^\\alpha`, :math:`c_\\alpha \\in \\mathbb{Q}`.

    Parameters
    ----------
    variables : sequence of str
        Names of the variables, in the order of the exponent tuples.
    terms : mapping of exponent tuple to Fraction-like
        Coefficients; zeros are dropped.
    """

    __slots__ = ("_variables", "_terms", "_hash")

    def __init__(self, variables: Sequence[str], terms: Mapping[Monomial, Fraction | int] | None = None):
        self._variables = tuple(variables)
        n = len(self._variables)
        clean: dict[Monomial, Fraction] = {}
        for mono, coeff in (terms or {}).items():
            mono = tuple(int(e) for e in mono)
            if len(mono) != n or any(e < 0 for e in mono):
                raise PolynomialError(f"exponent {mono} does not fit variables {self._variables}")
            c = Fraction(coeff)
            if c:
                clean[mono] = clean.get(mono, Fraction(0)) + c
                if not clean[mono]:
                    del clean[mono]
        self._terms = clean
        self._hash: int | None = None

    @classmethod
    def _exact(cls, variables: tuple[str, ...], terms: dict[Monomial, Fraction]) -> Polynomial:
        """The arithmetic's constructor: ``terms`` has exponent tuples of ``variables``' length and Fraction
        coefficients already (they come from this class's own terms); only the zeros are dropped here."""
        p = object.__new__(cls)
        p._variables = variables
        p._terms = {m: c for m, c in terms.items() if c}
        p._hash = None
        return p

    # ------------------------------------------------------------------ constructors
    @classmethod
    def zero(cls, variables: Sequence[str]) -> Polynomial:
        return cls(variables, {})

    @classmethod
    def constant(cls, variables: Sequence[str], value: Fraction | int) -> Polynomial:
        return cls(variables, {(0,) * len(tuple(variables)): Fraction(value)})

    @classmethod
    def variable(cls, variables: Sequence[str], name: str) -> Polynomial:
        variables = tuple(variables)
        if name not in variables:
            raise PolynomialError(f"unknown variable {name!r}; variables are {variables}")
        mono = tuple(1 if v == name else 0 for v in variables)
        return cls(variables, {mono: Fraction(1)})

    @classmethod
    def monomial(cls, variables: Sequence[str], exponents: Monomial, coeff: Fraction | int = 1) -> Polynomial:
        return cls(variables, {tuple(exponents): Fraction(coeff)})

    # ------------------------------------------------------------------ accessors
    @property
    def variables(self) -> tuple[str, ...]:
        return self._variables

    @property
    def terms(self) -> dict[Monomial, Fraction]:
        """A copy of the coefficient mapping."""
        return dict(self._terms)

    def items(self) -> Iterable[tuple[Monomial, Fraction]]:
        return self._terms.items()

    def coefficient(self, mono: Monomial) -> Fraction:
        return self._terms.get(tuple(mono), Fraction(0))

    def support(self) -> list[Monomial]:
        return sorted(self._terms)

    def is_zero(self) -> bool:
        return not self._terms

    def degree(self) -> int:
        """Total degree (``-1`` for the zero polynomial)."""
        return max((sum(m) for m in self._terms), default=-1)

    def min_degree(self) -> int:
        return min((sum(m) for m in self._terms), default=-1)

    def degree_in(self, name: str) -> int:
        i = self._variables.index(name)
        return max((m[i] for m in self._terms), default=-1)

    def depends_on(self, name: str) -> bool:
        return self.degree_in(name) > 0

    def __len__(self) -> int:
        return len(self._terms)

    # ------------------------------------------------------------------ arithmetic
    def _coerce(self, other: object) -> Polynomial:
        if isinstance(other, Polynomial):
            if other._variables != self._variables:
                raise PolynomialError(f"variables differ: {self._variables} vs {other._variables}")
            return other
        if isinstance(other, int | Fraction):
            return Polynomial.constant(self._variables, other)
        return NotImplemented  # type: ignore[return-value]

    def __add__(self, other: object) -> Polynomial:
        other = self._coerce(other)
        if other is NotImplemented:
            return NotImplemented
        result = dict(self._terms)
        for m, c in other._terms.items():
            result[m] = result.get(m, Fraction(0)) + c
        return Polynomial._exact(self._variables, result)

    __radd__ = __add__

    def __neg__(self) -> Polynomial:
        return Polynomial._exact(self._variables, {m: -c for m, c in self._terms.items()})

    def __sub__(self, other: object) -> Polynomial:
        other = self._coerce(other)
        if other is NotImplemented:
            return NotImplemented
        return self + (-other)

    def __rsub__(self, other: object) -> Polynomial:
        return (-self) + other

    def __mul__(self, other: object) -> Polynomial:
        other = self._coerce(other)
        if other is NotImplemented:
            return NotImplemented
        result: dict[Monomial, Fraction] = {}
        for m1, c1 in self._terms.items():
            for m2, c2 in other._terms.items():
                m = tuple(a + b for a, b in zip(m1, m2, strict=True))
                result[m] = result.get(m, Fraction(0)) + c1 * c2
        return Polynomial._exact(self._variables, result)

    __rmul__ = __mul__

    def scale(self, factor: Fraction | int) -> Polynomial:
        factor = Fraction(factor)
        return Polynomial._exact(self._variables, {m: c * factor for m, c in self._terms.items()})

    def __pow__(self, exponent: int) -> Polynomial:
        if not isinstance(exponent, int) or exponent < 0:
            raise PolynomialError("only non-negative integer powers")
        result = Polynomial.constant(self._variables, 1)
        base = self
        while exponent:
            if exponent & 1:
                result = result * base
            base = base * base
            exponent >>= 1
        return result

    def __eq__(self, other: object) -> bool:
        if isinstance(other, int | Fraction):
            other = Polynomial.constant(self._variables, other)
        if not isinstance(other, Polynomial):
            return NotImplemented
        return self._variables == other._variables and self._terms == other._terms

    def __hash__(self) -> int:
        if self._hash is None:
            self._hash = hash((self._variables, frozenset(self._terms.items())))
        return self._hash

    # ------------------------------------------------------------------ calculus
    def diff(self, name: str) -> Polynomial:
        """Partial derivative with respect to variable ``name``."""
        i = self._variables.index(name)
        result: dict[Monomial, Fraction] = {}
        for m, c in self._terms.items():
            if m[i]:
                mm = list(m)
                mm[i] -= 1
                result[tuple(mm)] = c * m[i]
        return Polynomial._exact(self._variables, result)

    def gradient(self, names: Sequence[str]) -> tuple[Polynomial, ...]:
        return tuple(self.diff(n) for n in names)

    def lie_derivative(self, field: Sequence[Polynomial], names: Sequence[str]) -> Polynomial:
        """:math:`\\nabla V \\cdot f = \\sum_i \\partial V/\\partial x_i\\, f_i` over the state names."""
        if len(field) != len(names):
            raise PolynomialError(f"vector field has {len(field)} components for {len(names)} states")
        total = Polynomial.zero(self._variables)
        for name, fi in zip(names, field, strict=True):
            total = total + self.diff(name) * fi
        return total

    # ------------------------------------------------------------------ evaluation / substitution
    def evaluate(self, point: Mapping[str, Fraction] | Sequence[Fraction]) -> Fraction:
        """Exact value at a rational point (a mapping by name or a sequence in variable order)."""
        if isinstance(point, Mapping):
            values = [Fraction(point[v]) for v in self._variables]
        else:
            values = [Fraction(v) for v in point]
            if len(values) != len(self._variables):
                raise PolynomialError("point has the wrong dimension")
        total = Fraction(0)
        for m, c in self._terms.items():
            term = c
            for v, e in zip(values, m, strict=True):
                if e:
                    term *= v**e
            total += term
        return total

    def evaluate_generic(self, values: Sequence[object], convert=float) -> object:
        """Evaluate with any ring-like values (floats, mpmath intervals); ``convert`` maps a Fraction.

        Not used for exact decisions on floats; with ``mpmath.iv`` values it gives rigorous enclosures.
        """
        total = convert(Fraction(0))
        for m, c in self._terms.items():
            term = convert(c)
            for v, e in zip(values, m, strict=True):
                if e:
                    term = term * v**e
            total = total + term
        return total

    def scale_variables(self, factors: Mapping[str, Fraction]) -> Polynomial:
        """Substitute :math:`x_i \\to d_i x_i` (exact)."""
        d = [Fraction(factors.get(v, 1)) for v in self._variables]
        result = {}
        for m, c in self._terms.items():
            k = c
            for di, e in zip(d, m, strict=True):
                if e:
                    k *= di**e
            result[m] = k
        return Polynomial._exact(self._variables, result)

    def substitute(self, mapping: Mapping[str, Polynomial]) -> Polynomial:
        """Replace variables by polynomials (in the same variable tuple as the images)."""
        images = [mapping.get(v) for v in self._variables]
        target_vars = next((p.variables for p in images if p is not None), self._variables)
        images = [p if p is not None else Polynomial.variable(target_vars, v) for p, v in zip(images, self._variables,
                                                                                           strict=True)]
        total = Polynomial.zero(target_vars)
        cache: dict[tuple[int, int], Polynomial] = {}
        for m, c in self._terms.items():
            term = Polynomial.constant(target_vars, c)
            for i, e in enumerate(m):
                if e:
                    if (i, e) not in cache:
                        cache[(i, e)] = images[i] ** e
                    term = term * cache[(i, e)]
            total = total + term
        return total

    def rename(self, variables: Sequence[str]) -> Polynomial:
        """Embed into a larger (or reordered) variable tuple by name."""
        variables = tuple(variables)
        missing = [v for v in self._variables if v not in variables and self.depends_on(v)]
        if missing:
            raise PolynomialError(f"variables {missing} are not in {variables}")
        index = {v: i for i, v in enumerate(self._variables)}
        result = {}
        for m, c in self._terms.items():
            result[tuple(m[index[v]] if v in index else 0 for v in variables)] = c
        return Polynomial(variables, result)

    # ------------------------------------------------------------------ conversion
    @classmethod
    def from_sympy(cls, expr: object, variables: Sequence[str]) -> Polynomial:
        """Convert a sympy expression that is polynomial in ``variables`` with rational coefficients."""
        import sympy as sp

        variables = tuple(variables)
        symbols = [sp.Symbol(v, real=True) for v in variables]
        expr = sp.sympify(expr)
        # map any symbol by name onto our real symbols so assumptions do not matter
        by_name = {s.name: s for s in symbols}
        replace = {}
        for s in expr.free_symbols:
            if s.name not in by_name:
                raise PolynomialError(f"unknown name {s.name!r} (variables: {', '.join(variables)})")
            replace[s] = by_name[s.name]
        expr = sp.expand(expr.xreplace(replace))
        try:
            poly = sp.Poly(expr, *symbols) if symbols else None
        except sp.PolynomialError as exc:
            raise PolynomialError(f"not a polynomial: {exc}") from None
        if poly is None:
            if not expr.is_Rational:
                raise PolynomialError(f"not a rational constant: {expr}")
            return cls.constant(variables, Fraction(int(expr.p), int(expr.q)))
        terms = {}
        for mono, coeff in poly.terms():
            if not coeff.is_Rational:
                raise PolynomialError(f"coefficient {coeff} is not rational")
            terms[tuple(int(e) for e in mono)] = Fraction(int(coeff.p), int(coeff.q))
        return cls(variables, terms)

    def to_sympy(self, symbols: Mapping[str, object] | None = None):
        import sympy as sp

        syms = [symbols[v] if symbols else sp.Symbol(v, real=True) for v in self._variables]
        total = sp.Integer(0)
        for m, c in self._terms.items():
            term = sp.Rational(c.numerator, c.denominator)
            for s, e in zip(syms, m, strict=True):
                if e:
                    term *= s**e
            total += term
        return total

    def to_json(self) -> list[list[object]]:
        """Explicit term list ``[[exponents...], "p/q"]`` in sorted monomial order."""
        return [[list(m), format_rational(c)] for m, c in sorted(self._terms.items())]

    @classmethod
    def from_json(cls, data: object, variables: Sequence[str], where: str = "polynomial") -> Polynomial:
        variables = tuple(variables)
        if not isinstance(data, list):
            raise CertificateFormatError(f"{where}: expected a list of [exponents, coefficient] terms")
        if len(data) > MAX_TERMS:
            raise CertificateFormatError(f"{where}: {len(data)} terms, above the limit {MAX_TERMS}")
        terms: dict[Monomial, Fraction] = {}
        for k, item in enumerate(data):
            if not (isinstance(item, list) and len(item) == 2 and isinstance(item[0], list)):
                raise CertificateFormatError(f"{where}[{k}]: expected [[exponents...], \"p/q\"]")
            mono = item[0]
            if len(mono) != len(variables) or not all(isinstance(e, int) and not isinstance(e, bool) and e >= 0
                                                      for e in mono):
                raise CertificateFormatError(f"{where}[{k}]: exponents must be {len(variables)} non-negative ints")
            if sum(mono) > MAX_DEGREE:
                raise CertificateFormatError(f"{where}[{k}]: degree {sum(mono)} above the limit {MAX_DEGREE}")
            key = tuple(mono)
            if key in terms:
                raise CertificateFormatError(f"{where}[{k}]: repeated monomial {mono}")
            terms[key] = parse_rational(item[1], f"{where}[{k}]")
        return cls(variables, terms)

    def __repr__(self) -> str:
        if not self._terms:
            return "Polynomial(0)"
        return f"Polynomial({self.to_sympy()})"
