"""Exact, invertible reductions applied to a Positivstellensatz problem before the numeric solve.

Like cvxpy's reduction chain, each step has ``apply`` (problem -> problem) and ``invert``
(solution of the reduced problem -> solution of the original one). All data are rational and all
factors powers of two, so the inversion is exact and the certificate speaks of the original problem.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace
from fractions import Fraction

from proofs.polynomial import Monomial, Polynomial

__all__ = ["PsatzData", "RawSolution", "Translate", "ScaleVariables", "NormalizeCoefficients", "ReductionChain",
           "power_of_two", "downward_closure"]


@dataclass(frozen=True)
class PsatzData:
    """:math:`t_0 + \\gamma t_1 - \\varepsilon e = \\sigma_0 + \\sum \\sigma_i g_i + \\sum \\lambda_k h_k`.

    ``level_direction`` is :math:`t_1` (``None`` when the level is fixed).
    """

    name: str
    variables: tuple[str, ...]
    target: Polynomial
    margin: Polynomial
    hypotheses: tuple[tuple[str, Polynomial], ...]
    equalities: tuple[tuple[str, Polynomial], ...]
    level_direction: Polynomial | None = None
    n_states: int | None = None  # the first n_states variables are states (the rest parameters)


@dataclass(frozen=True)
class RawSolution:
    """Rational multipliers of a :class:`PsatzData` (Gram matrices per multiplied name, ``"1"`` = sigma_0)."""

    epsilon: Fraction
    sos: tuple[tuple[str, tuple[Monomial, ...], tuple[tuple[Fraction, ...], ...]], ...]
    free: tuple[tuple[str, Polynomial], ...]
    level: Fraction | None = None
    notes: dict[str, float] = field(default_factory=dict)


def power_of_two(x: float) -> Fraction:
    """Nearest power of two (exact rational) to a positive float."""
    if not x > 0 or not math.isfinite(x):
        return Fraction(1)
    e = round(math.log2(x))
    return Fraction(2) ** e


def _max_abs(p: Polynomial) -> float:
    return max((abs(float(c)) for _, c in p.items()), default=1.0) or 1.0


def downward_closure(basis: tuple[Monomial, ...]) -> tuple[Monomial, ...]:
    """All monomials dividing some monomial of ``basis`` (graded order)."""
    out: set[Monomial] = set()
    for m in basis:
        out.update(itertools.product(*(range(e + 1) for e in m)))
    return tuple(sorted(out, key=lambda t: (sum(t), tuple(-x for x in t))))


@dataclass(frozen=True)
class Translate:
    """Substitute :math:`x = y + x^*` so the equilibrium sits at the origin of the solved problem.

    A Gram matrix in the monomials :math:`z(y)` becomes :math:`T^T Q T` in the monomials of the
    downward closure, where :math:`z(x - x^*) = T z(x)`; congruence keeps it exactly PSD. The
    inversion needs an *exact* identity (see :func:`verify.sos.certify.exact_identity`).
    """

    shift: tuple[tuple[str, Fraction], ...]

    def _images(self, variables: tuple[str, ...], sign: int) -> dict[str, Polynomial]:
        return {v: Polynomial.variable(variables, v) + sign * c for v, c in self.shift}

    def apply(self, data: PsatzData) -> PsatzData:
        img = self._images(data.variables, +1)

        def s(p: Polynomial | None) -> Polynomial | None:
            return None if p is None else p.substitute(img)

        return replace(data, target=s(data.target), margin=s(data.margin),
                       hypotheses=tuple((n, s(g)) for n, g in data.hypotheses),
                       equalities=tuple((n, s(h)) for n, h in data.equalities),
                       level_direction=s(data.level_direction))

    def invert(self, sol: RawSolution, variables: tuple[str, ...]) -> RawSolution:
        img = self._images(variables, -1)
        sos = []
        for name, basis, gram in sol.sos:
            closure = downward_closure(basis)
            index = {m: k for k, m in enumerate(closure)}
            # rows of T: (x - x*)^beta in the closure monomials
            t_rows = []
            for beta in basis:
                poly = Polynomial.monomial(variables, beta).substitute(img)
                t_rows.append({index[m]: c for m, c in poly.items()})
            n = len(closure)
            q = [[Fraction(0)] * n for _ in range(n)]
            for a, ra in enumerate(t_rows):
                for b, rb in enumerate(t_rows):
                    g = gram[a][b]
                    if not g:
                        continue
                    for i, ti in ra.items():
                        gi = g * ti
                        for j, tj in rb.items():
                            q[i][j] += gi * tj
            sos.append((name, closure, tuple(tuple(r) for r in q)))
        free = tuple((n, p.substitute(img)) for n, p in sol.free)
        return replace(sol, sos=tuple(sos), free=free)


@dataclass(frozen=True)
class ScaleVariables:
    """Substitute :math:`x_i = d_i y_i` (powers of two :math:`d_i`)."""

    factors: tuple[tuple[str, Fraction], ...]

    def apply(self, data: PsatzData) -> PsatzData:
        f = dict(self.factors)

        def s(p: Polynomial | None) -> Polynomial | None:
            return None if p is None else p.scale_variables(f)

        return replace(data, target=s(data.target), margin=s(data.margin),
                       hypotheses=tuple((n, s(g)) for n, g in data.hypotheses),
                       equalities=tuple((n, s(h)) for n, h in data.equalities),
                       level_direction=s(data.level_direction))

    def invert(self, sol: RawSolution, variables: tuple[str, ...]) -> RawSolution:
        # sigma(x) = z(x/d)^T Q z(x/d): Q_x = S Q S with S = diag(d^-alpha)
        inv = {v: 1 / d for v, d in self.factors}
        d = [inv.get(v, Fraction(1)) for v in variables]

        def weight(m: Monomial) -> Fraction:
            w = Fraction(1)
            for di, e in zip(d, m, strict=True):
                if e:
                    w *= di**e
            return w

        sos = []
        for name, basis, gram in sol.sos:
            w = [weight(m) for m in basis]
            sos.append((name, basis, tuple(tuple(w[i] * gram[i][j] * w[j] for j in range(len(basis)))
                                           for i in range(len(basis)))))
        free = tuple((n, p.scale_variables(inv)) for n, p in sol.free)
        return replace(sol, sos=tuple(sos), free=free)


@dataclass(frozen=True)
class NormalizeCoefficients:
    """Divide target/margin by :math:`c_t` and each constraint by :math:`c_i` (powers of two).

    Then :math:`\\sigma_0 = c_t\\sigma_0'`, :math:`\\sigma_i = (c_t/c_i)\\sigma_i'`, same for :math:`\\lambda_k`;
    :math:`\\varepsilon` and the level are unchanged.
    """

    target_scale: Fraction
    constraint_scales: tuple[tuple[str, Fraction], ...]

    @classmethod
    def for_data(cls, data: PsatzData) -> NormalizeCoefficients:
        ct = power_of_two(_max_abs(data.target))
        scales = tuple((n, power_of_two(_max_abs(g))) for n, g in data.hypotheses + data.equalities)
        return cls(ct, scales)

    def apply(self, data: PsatzData) -> PsatzData:
        c = dict(self.constraint_scales)
        ct = self.target_scale
        return replace(data, target=data.target.scale(1 / ct), margin=data.margin.scale(1 / ct),
                       hypotheses=tuple((n, g.scale(1 / c[n])) for n, g in data.hypotheses),
                       equalities=tuple((n, h.scale(1 / c[n])) for n, h in data.equalities),
                       level_direction=None if data.level_direction is None else data.level_direction.scale(1 / ct))

    def invert(self, sol: RawSolution, variables: tuple[str, ...]) -> RawSolution:
        c = dict(self.constraint_scales)
        ct = self.target_scale
        sos = []
        for name, basis, gram in sol.sos:
            k = ct if name == "1" else ct / c[name]
            sos.append((name, basis, tuple(tuple(k * q for q in row) for row in gram)))
        free = tuple((n, p.scale(ct / c[n])) for n, p in sol.free)
        return replace(sol, sos=tuple(sos), free=free)


@dataclass(frozen=True)
class ReductionChain:
    steps: tuple[Translate | ScaleVariables | NormalizeCoefficients, ...]

    def apply(self, data: PsatzData) -> PsatzData:
        for step in self.steps:
            data = step.apply(data)
        return data

    def invert(self, sol: RawSolution, variables: tuple[str, ...]) -> RawSolution:
        for step in reversed(self.steps):
            sol = step.invert(sol, variables)
        return sol
