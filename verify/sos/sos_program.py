"""An SOS program as an object: decision polynomials (free or SOS), affine polynomial constraints,
Positivstellensatz constraints, a linear objective, one solve.

.. math::
    \\text{find } c, Q_j \\succeq 0 \\quad \\text{s.t.} \\quad p_i(x; c, Q) = z_i^T Q_i z_i \\ (\\text{SOS}),
    \\quad \\text{optimise } w^T c,

where every :math:`p_i` is affine in the decision variables. Polynomials whose coefficients are decision
variables are :class:`AffinePolynomial` (monomial -> sparse row over the variables, plus a constant), built
by :meth:`SosProgram.new_free`, :meth:`SosProgram.new_sos`, :meth:`AffinePolynomial.linear` and arithmetic
with exact :class:`~proofs.polynomial.Polynomial` data. :meth:`SosProgram.add_psatz` states

.. math::
    p = \\sigma_0 + \\sum_i \\sigma_i g_i + \\sum_k \\lambda_k h_k,
    \\qquad \\sigma_i \\text{ SOS}, \\ \\lambda_k \\text{ free},

over the bases of a :class:`~verify.sos.program.BasisChoice` (:func:`~verify.sos.program.choose_bases`).
:meth:`SosProgram.solve` matches coefficients in one sparse system per constraint and hands one cvxpy
problem to the solver boundary (:func:`verify.solvers.solve`), or, with ``SolverOptions(interface="direct")``
and Clarabel, the conic data itself (:func:`verify.solvers.clarabel_backend.solve_conic`: one variable per
Gram entry of each upper triangle, equalities as the zero cone, each Gram block as a PSD-triangle cone);
the result holds the raw decision values, which the caller rounds to rationals
(:meth:`SosProgramResult.dyadic`, :meth:`SosProgramResult.coefficients`).

This is the one builder of the SOS programs: every fixed-V Positivstellensatz program
(:func:`verify.sos.program.solve_psatz`, whose Gram matrices are rounded into the certificates) and every
search for an unknown V -- the V-s alternation of :mod:`verify.roa`, the V step of
:mod:`verify.sos.lyapunov_search` and the common-Lyapunov V search of :mod:`verify.formation.switched`.

Nothing here is trusted: a solution is numeric; whatever is built from it is re-checked by
:mod:`proofs.checker` (the V search re-certifies every iterate from scratch).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
import scipy.sparse as sps

from proofs.polynomial import Monomial, Polynomial
from verify.solvers import BackendResult, SolverOptions, SolveStatus, clarabel_backend, solve

__all__ = ["AffinePolynomial", "BasisChoice", "SosProgram", "SosProgramResult"]


def _add(a: Monomial, b: Monomial) -> Monomial:
    return tuple(x + y for x, y in zip(a, b, strict=True))


@dataclass(frozen=True)
class BasisChoice:
    """Monomial bases of one Positivstellensatz identity (:func:`verify.sos.program.choose_bases`): the total
    degree, sigma_0's basis, and per named hypothesis (SOS multiplier) or equality (free multiplier) its basis."""

    total_degree: int
    sigma0: tuple[Monomial, ...]
    multipliers: tuple[tuple[str, tuple[Monomial, ...]], ...]
    free: tuple[tuple[str, tuple[Monomial, ...]], ...]


@dataclass(frozen=True)
class AffinePolynomial:
    """:math:`\\sum_\\alpha (c_\\alpha + \\sum_j a_{\\alpha j} u_j) x^\\alpha` over decision variables :math:`u`.

    ``terms`` maps a monomial to ``(constant, {column: coefficient})``.
    """

    variables: tuple[str, ...]
    terms: dict[Monomial, tuple[float, dict[int, float]]] = field(default_factory=dict)

    @classmethod
    def constant(cls, p: Polynomial) -> AffinePolynomial:
        return cls(p.variables, {m: (float(c), {}) for m, c in p.items()})

    @classmethod
    def linear(cls, variables: tuple[str, ...], columns: Sequence[int],
               polys: Sequence[Polynomial]) -> AffinePolynomial:
        """:math:`\\sum_j u_{c_j} p_j` over existing decision columns :math:`c_j` (e.g. a V's coefficients
        applied to each template term's Lie derivative)."""
        terms: dict[Monomial, tuple[float, dict[int, float]]] = {}
        for j, p in zip(columns, polys, strict=True):
            for m, c in p.items():
                r = terms.setdefault(m, (0.0, {}))[1]
                r[j] = r.get(j, 0.0) + float(c)
        return cls(tuple(variables), terms)

    def __add__(self, other: AffinePolynomial | Polynomial) -> AffinePolynomial:
        if isinstance(other, Polynomial):
            other = AffinePolynomial.constant(other)
        out = {m: (c, dict(r)) for m, (c, r) in self.terms.items()}
        for m, (c, r) in other.terms.items():
            c0, r0 = out.get(m, (0.0, {}))
            for j, a in r.items():
                r0[j] = r0.get(j, 0.0) + a
            out[m] = (c0 + c, r0)
        return AffinePolynomial(self.variables, out)

    def __sub__(self, other: AffinePolynomial | Polynomial) -> AffinePolynomial:
        return self + (other.scale(-1) if isinstance(other, AffinePolynomial) else other.scale(-1))

    def scale(self, k: float | Fraction) -> AffinePolynomial:
        k = float(k)
        return AffinePolynomial(self.variables, {m: (c * k, {j: a * k for j, a in r.items()})
                                                 for m, (c, r) in self.terms.items()})

    def times(self, p: Polynomial) -> AffinePolynomial:
        """Product with an exact polynomial (its coefficients as floats)."""
        out: dict[Monomial, tuple[float, dict[int, float]]] = {}
        items = [(m, float(c)) for m, c in p.items()]
        for m1, (c, r) in self.terms.items():
            for m2, k in items:
                m = _add(m1, m2)
                c0, r0 = out.get(m, (0.0, {}))
                for j, a in r.items():
                    r0[j] = r0.get(j, 0.0) + a * k
                out[m] = (c0 + c * k, r0)
        return AffinePolynomial(self.variables, out)


@dataclass(frozen=True)
class SosProgramResult:
    """Backend result, the values of the decision columns (None unless SOLVED) and the objective."""

    backend: BackendResult
    values: np.ndarray | None
    objective: float | None
    build_seconds: float
    sizes: dict[str, object] = field(default_factory=dict)

    def coefficients(self, columns: Sequence[int], denominator: int = 10**6) -> list[Fraction]:
        """Decision values of ``columns`` rounded to rationals (limit_denominator)."""
        if self.values is None:
            raise ValueError("the program was not solved")
        return [Fraction(float(self.values[j])).limit_denominator(denominator) for j in columns]

    def gram(self, first: int, size: int) -> np.ndarray:
        """The solved Gram matrix of :meth:`SosProgram.new_gram` (``first`` column, ``size`` x ``size``)."""
        if self.values is None:
            raise ValueError("the program was not solved")
        return self.values[first:first + size * size].reshape((size, size), order="F")

    def dyadic(self, columns: Sequence[int], bits: int) -> list[Fraction]:
        """Decision values of ``columns`` rounded to the nearest multiple of :math:`2^{-bits}`."""
        if self.values is None:
            raise ValueError("the program was not solved")
        return [Fraction(round(float(self.values[j]) * 2**bits), 2**bits) for j in columns]


class SosProgram:
    """Decision polynomials, SOS constraints and a linear objective; see the module docstring.

    Parameters
    ----------
    variables : tuple of str
        The indeterminates of every polynomial of the program.
    gram_cone : {"psd", "dd"}
        Cone of every Gram matrix: positive semidefinite (an SDP), or diagonally dominant,
        :math:`Q_{ii} \\ge \\sum_{j \\ne i} |Q_{ij}|` (DSOS: a linear program, a subset of the PSD cone, so
        whatever it finds the exact PSD check accepts as well).
    """

    def __init__(self, variables: tuple[str, ...], gram_cone: str = "psd") -> None:
        if gram_cone not in ("psd", "dd"):
            raise ValueError("gram_cone: expected 'psd' or 'dd'")
        self.gram_cone = gram_cone
        self.variables = tuple(variables)
        self._columns = 0
        self._psd_blocks: list[tuple[int, int, str]] = []  # (first column, size, name): vec(Q), column-major
        self._equalities: list[AffinePolynomial] = []
        self._objective: dict[int, float] = {}
        self._sense = "minimize"
        self._bounds: list[tuple[int, float | None, float | None]] = []
        self._inequalities: list[tuple[dict[int, float], float]] = []
        self._linear_equalities: list[tuple[dict[int, float], float]] = []

    # ------------------------------------------------------------------ decision polynomials
    def _new_columns(self, count: int) -> range:
        first = self._columns
        self._columns += count
        return range(first, first + count)

    def new_scalar(self) -> int:
        """One free scalar decision variable; returns its column."""
        return self._new_columns(1)[0]

    def new_free(self, polys: Sequence[Polynomial]) -> tuple[AffinePolynomial, list[int]]:
        """:math:`\\sum_j u_j p_j` with free :math:`u`; returns the polynomial and the columns of :math:`u`."""
        cols = list(self._new_columns(len(polys)))
        terms: dict[Monomial, tuple[float, dict[int, float]]] = {}
        for j, p in zip(cols, polys, strict=True):
            for m, c in p.items():
                terms.setdefault(m, (0.0, {}))[1][j] = float(c)
        return AffinePolynomial(self.variables, terms), cols

    def new_sos(self, basis: Sequence[Monomial]) -> AffinePolynomial:
        """:math:`z^T Q z` with a new PSD Gram matrix :math:`Q` over ``basis`` (zero for an empty basis)."""
        return self.new_gram(basis)[0]

    def new_gram(self, basis: Sequence[Monomial], name: str = "") -> tuple[AffinePolynomial, int]:
        """:math:`z^T Q z` and the first column of :math:`\\mathrm{vec}(Q)` (column-major; read the solved
        matrix back with :meth:`SosProgramResult.gram`); an empty basis gives zero and column -1. ``name``
        names the PSD variable ``Q_<name>`` in the solver's problem."""
        n = len(basis)
        if n == 0:
            return AffinePolynomial(self.variables), -1
        first = self._new_columns(n * n)[0]
        self._psd_blocks.append((first, n, name))
        terms: dict[Monomial, tuple[float, dict[int, float]]] = {}
        for i in range(n):
            for j in range(n):
                m = _add(basis[i], basis[j])
                _, r = terms.setdefault(m, (0.0, {}))
                r[first + j * n + i] = 1.0
        return AffinePolynomial(self.variables, terms), first

    # ------------------------------------------------------------------ constraints and objective
    def add_sos(self, p: AffinePolynomial, basis: Iterable[Monomial]) -> None:
        """Require ``p`` to be a sum of squares of the monomials in ``basis`` (a new Gram block)."""
        self._equalities.append(p - self.new_sos(tuple(basis)))

    def add_zero(self, p: AffinePolynomial) -> None:
        """Require every coefficient of ``p`` to vanish."""
        self._equalities.append(p)

    def add_psatz(self, p: AffinePolynomial, bases: BasisChoice,
                  hypotheses: Sequence[tuple[str, Polynomial]] = (),
                  equalities: Sequence[tuple[str, Polynomial]] = ()) -> None:
        """Require :math:`p = \\sigma_0 + \\sum_i \\sigma_i g_i + \\sum_k \\lambda_k h_k`: a new SOS multiplier
        :math:`\\sigma_i` per ``bases.multipliers`` entry (the hypothesis :math:`g_i \\ge 0` of that name), a new
        free multiplier :math:`\\lambda_k` per ``bases.free`` entry (the equality :math:`h_k = 0` of that name),
        and :math:`\\sigma_0` SOS over ``bases.sigma0``."""
        hyp, eq = dict(hypotheses), dict(equalities)
        for name, basis in bases.multipliers:
            p = p - self.new_sos(basis).times(hyp[name])
        for name, basis in bases.free:
            lam, _ = self.new_free([Polynomial.monomial(self.variables, m) for m in basis])
            p = p - lam.times(eq[name])
        self.add_sos(p, bases.sigma0)

    def add_bounds(self, column: int, lower: float | None = None, upper: float | None = None) -> None:
        self._bounds.append((column, lower, upper))

    def add_linear_le(self, coefficients: dict[int, float], bound: float) -> None:
        """Require :math:`\\sum_j a_j u_j \\le b` (``coefficients`` = :math:`a`, ``bound`` = :math:`b`)."""
        self._inequalities.append((dict(coefficients), float(bound)))

    def add_linear_eq(self, coefficients: dict[int, float], value: float) -> None:
        """Require :math:`\\sum_j a_j u_j = b` (one row of the equality system)."""
        self._linear_equalities.append((dict(coefficients), float(value)))

    def set_objective(self, weights: dict[int, float], sense: str = "minimize") -> None:
        if sense not in ("minimize", "maximize"):
            raise ValueError("sense: expected 'minimize' or 'maximize'")
        self._objective, self._sense = dict(weights), sense

    # ------------------------------------------------------------------ solve
    def _rows(self):
        """Equalities (every coefficient of every SOS constraint, then the linear ones) and inequalities as
        sparse matrices over the decision columns: (A, b, G, h) for A u = b, G u <= h (G None without any)."""
        rows, cols, vals, rhs = [], [], [], []
        k = 0
        for p in self._equalities:  # every SOS constraint became "p - z^T Q z == 0" when it was added
            for _, (c, r) in p.terms.items():
                if not r and abs(c) == 0.0:
                    continue
                for j, a in r.items():
                    rows.append(k)
                    cols.append(j)
                    vals.append(a)
                rhs.append(-c)
                k += 1
        for coeffs, value in self._linear_equalities:
            for j, a in coeffs.items():
                rows.append(k)
                cols.append(j)
                vals.append(a)
            rhs.append(value)
            k += 1
        a_mat = sps.csr_matrix((vals, (rows, cols)), shape=(k, self._columns))
        g_mat, h = None, None
        if self._inequalities:
            r_i, c_i, v_i = [], [], []
            for k_i, (coeffs, _) in enumerate(self._inequalities):
                for j, a in coeffs.items():
                    r_i.append(k_i)
                    c_i.append(j)
                    v_i.append(a)
            g_mat = sps.csr_matrix((v_i, (r_i, c_i)), shape=(len(self._inequalities), self._columns))
            h = np.asarray([b for _, b in self._inequalities])
        return a_mat, np.asarray(rhs, dtype=float), g_mat, h

    def _weights(self) -> np.ndarray:
        w = np.zeros(self._columns)
        for j, a in self._objective.items():
            w[j] = a
        return w

    def solve(self, options: SolverOptions = SolverOptions()) -> SosProgramResult:  # noqa: B008
        """One program solved at the solver boundary; ``values`` is None unless the status is SOLVED.

        Through cvxpy (every equality one sparse system in the decision columns), or with
        ``options.interface == "direct"``, Clarabel and PSD Gram matrices, as conic data straight to Clarabel.
        """
        if options.interface == "direct" and options.solver == "clarabel" and self.gram_cone == "psd":
            return self._solve_direct(options)
        return self._solve_cvxpy(options)

    def _solve_direct(self, options: SolverOptions) -> SosProgramResult:
        start = time.perf_counter()
        # one variable per free column and per upper-triangle entry of each Gram matrix (Q_ij = Q_ji)
        var_of = np.arange(self._columns)
        psd_entries: list[list[int]] = []  # per block: its variables in Clarabel's triangle order
        for first, n, _ in sorted(self._psd_blocks):
            order = []
            for j in range(n):
                for i in range(j + 1):
                    order.append(first + j * n + i)
                    var_of[first + i * n + j] = first + j * n + i  # the lower entry is the upper one
            psd_entries.append(order)
        used = np.unique(var_of)
        index = np.full(self._columns, -1)
        index[used] = np.arange(len(used))
        nvar = len(used)
        m_map = sps.csc_matrix((np.ones(self._columns), (np.arange(self._columns), index[var_of])),
                               shape=(self._columns, nvar))
        a_mat, rhs, g_mat, h = self._rows()
        blocks, b_parts, cones = [(a_mat @ m_map).tocsc()], [rhs], [("zero", a_mat.shape[0])]
        nonneg_rows, nonneg_b = [], []
        if g_mat is not None:
            nonneg_rows.append((g_mat @ m_map).tocsc())
            nonneg_b.append(h)
        if self._bounds:
            r_b, c_b, v_b, h_b = [], [], [], []
            for j, lo, hi in self._bounds:
                for sign, value in ((-1.0, lo), (1.0, hi)):
                    if value is not None:
                        r_b.append(len(h_b))
                        c_b.append(index[var_of[j]])
                        v_b.append(sign)
                        h_b.append(sign * value)
            nonneg_rows.append(sps.csc_matrix((v_b, (r_b, c_b)), shape=(len(h_b), nvar)))
            nonneg_b.append(np.asarray(h_b, dtype=float))
        if nonneg_rows:
            blocks += nonneg_rows
            b_parts += nonneg_b
            cones.append(("nonneg", sum(r.shape[0] for r in nonneg_rows)))
        root2 = 2.0**0.5
        for order, (_, n, _) in zip(psd_entries, sorted(self._psd_blocks), strict=True):
            scale = [1.0 if i == j else root2 for j in range(n) for i in range(j + 1)]
            blocks.append(sps.csc_matrix((-np.asarray(scale), (np.arange(len(order)), index[order])),
                                         shape=(len(order), nvar)))
            b_parts.append(np.zeros(len(order)))
            cones.append(("psd", n))
        w = self._weights()
        sign = 1.0 if self._sense == "minimize" else -1.0
        q = sign * (m_map.T @ w)
        a_all = sps.vstack(blocks, format="csc")
        build = time.perf_counter() - start
        sizes = {"columns": self._columns, "rows": a_mat.shape[0], "gram_sizes": [n for _, n, _ in self._psd_blocks]}
        result, x = clarabel_backend.solve_conic(q, a_all, np.concatenate(b_parts), cones, options)
        if result.status is not SolveStatus.SOLVED or x is None:
            return SosProgramResult(result, None, None, build, sizes)
        values = m_map @ x
        return SosProgramResult(result, values, float(w @ values), build, sizes)

    def _solve_cvxpy(self, options: SolverOptions) -> SosProgramResult:
        import cvxpy as cp  # here, not at the top: the direct interface (`verify roa`) never loads cvxpy

        start = time.perf_counter()
        # columns in order: PSD blocks as vec(Q) of PSD variables, everything else as free scalars
        segments, cons, grams = [], [], []
        at = 0
        for first, n, name in sorted(self._psd_blocks):
            if first > at:
                segments.append(cp.Variable(first - at))
            label = {"name": f"Q_{name}"} if name else {}
            if self.gram_cone == "dd":
                q = cp.Variable((n, n), symmetric=True, **label)
                cons.append(cp.sum(cp.abs(q), axis=1) <= 2 * cp.diag(q))  # |Q_ii| counted once: Q_ii >= sum |Q_ij|
            else:
                q = cp.Variable((n, n), PSD=True, **label)
            grams.append(q)
            segments.append(cp.vec(q, order="F"))
            at = first + n * n
        if self._columns > at:
            segments.append(cp.Variable(self._columns - at))
        u = cp.hstack(segments) if len(segments) > 1 else segments[0]
        a_mat, rhs, g_mat, h = self._rows()
        k = a_mat.shape[0]
        if k:
            cons.append(a_mat @ u == rhs)
        if g_mat is not None:
            cons.append(g_mat @ u <= h)
        for j, lo, hi in self._bounds:
            if lo is not None:
                cons.append(u[j] >= lo)
            if hi is not None:
                cons.append(u[j] <= hi)
        w = self._weights()
        goal = cp.Minimize(w @ u) if self._sense == "minimize" else cp.Maximize(w @ u)
        problem = cp.Problem(goal, cons)
        build = time.perf_counter() - start
        sizes = {"columns": self._columns, "rows": k, "gram_sizes": [n for _, n, _ in self._psd_blocks]}
        result = solve(problem, options)
        if result.status is not SolveStatus.SOLVED or u.value is None:
            return SosProgramResult(result, None, None, build, sizes)
        return SosProgramResult(result, np.asarray(u.value, dtype=float), float(w @ u.value), build, sizes)
