"""Gram-matrix SOS programs for one Positivstellensatz identity, solved numerically, rounded to rationals.

The program for :class:`~verify.sos.reductions.PsatzData` is

.. math::
    t_0 + \\gamma t_1 - \\varepsilon e = z_0^T Q_0 z_0 + \\sum_i (z_i^T Q_i z_i)\\, g_i + \\sum_k \\lambda_k h_k,
    \\qquad Q_i \\succeq 0,

matched coefficient by coefficient (a sparse linear system in the Gram entries), built as one
:class:`~verify.sos.sos_program.SosProgram`. Three objectives:

* ``"margin"``: fixed :math:`\\gamma,\\varepsilon`; :math:`Q_0 = P + \\tau I`, maximise :math:`\\tau \\le 1`
  (an interior solution survives rounding and the exact projection);
* ``"level"``: maximise :math:`\\gamma` (only when the level enters affinely through :math:`t_1`);
* ``"epsilon"``: maximise :math:`\\varepsilon \\le 1`.

Nothing here is trusted: the rational identity it returns goes to :mod:`proofs.checker`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from proofs.polynomial import Monomial, Polynomial, monomials_up_to_degree
from verify.solvers import BackendResult, SolverOptions
from verify.sos.basis import half_newton_basis, minkowski_support, prune_diagonal
from verify.sos.reductions import PsatzData, RawSolution
from verify.sos.sos_program import AffinePolynomial, BasisChoice, SosProgram
from verify.sos.symmetry import character, sign_symmetries, split_by_character

__all__ = ["SosOptions", "ProgramResult", "solve_psatz", "choose_bases", "BasisChoice"]


@dataclass(frozen=True)
class SosOptions:
    """Degrees and numerics of the SOS programs.

    Attributes
    ----------
    multiplier_degree : int
        Minimum degree of the multiplier of the highest-degree hypothesis: the total degree is the even
        number >= max(deg target, max_i deg g_i + multiplier_degree). (Too high a multiplier degree can
        make the leading forms incompatible and the Gram margin zero; the roa search raises the power
        of the target multiplier instead.)
    total_degree : int or None
        Override of the total (even) degree of the identity.
    rounding_denominator : int
        Gram entries are rounded to multiples of ``1/rounding_denominator``.
    eigen_floor : float
        Multiplier Gram eigenvalues are lifted to at least ``eigen_floor * max(1, largest)`` before
        rounding, so a numerically singular PSD multiplier stays PSD after rounding.
    """

    multiplier_degree: int = 0
    total_degree: int | None = None
    rounding_denominator: int = 2**34
    eigen_floor: float = 1e-11
    newton_reduction: bool = True
    # restrict each multiplier to the state degrees that balance the target's lowest form (smaller programs;
    # a preference, not a necessity: a V with cubic terms can need the lower ones)
    low_degree_multipliers: bool = True
    # never restrict a multiplier above its half degree (else its basis is empty and the multiplier is zero)
    cap_low_degree: bool = False
    sign_symmetry: bool = False  # block-diagonal Gram matrices by parity character (verify.sos.symmetry)
    single_program: bool = False  # strict obligations: one SDP (epsilon tied to the margin) instead of two
    # a strict obligation "quadratic form >= eps * quadratic form" with no hypotheses has a unique Gram matrix
    # over the linear monomials: take it (and eps from its smallest generalised eigenvalue) without an SDP
    closed_form_quadratic: bool = False
    # "psd" (SOS: SDPs) or "dd" (DSOS: diagonally dominant Gram matrices, linear programs; the rounded
    # matrices go to the same exact PSD check)
    gram_cone: str = "psd"


@dataclass(frozen=True)
class ProgramResult:
    """A solved (or failed) program: backend result, timings and the rounded solution."""

    backend: BackendResult
    solution: RawSolution | None
    objective: float | None
    build_seconds: float
    bases: BasisChoice
    message: str = ""
    sizes: dict[str, int] = field(default_factory=dict)


def _even_up(d: int) -> int:
    return d + (d % 2)


def choose_bases(data: PsatzData, options: SosOptions) -> BasisChoice:
    """Total degree, multiplier bases (full) and the sigma_0 basis (Newton polytope + pruning)."""
    n = len(data.variables)
    degs = [data.target.degree()]
    if data.level_direction is not None:
        degs.append(data.level_direction.degree())
    if data.hypotheses:
        degs.append(max(g.degree() for _, g in data.hypotheses) + options.multiplier_degree)
    total = options.total_degree or _even_up(max(max(degs), 2))
    ns = data.n_states if data.n_states is not None else n

    def sdeg(m: Monomial) -> int:
        return sum(m[:ns])

    def min_sdeg(p: Polynomial) -> int:
        return min((sdeg(m) for m, _ in p.items()), default=0)

    # Partial (state-degree) Newton argument: if the target vanishes to order k_t in the states for every
    # parameter value, every term sigma_i g_i must too, so sigma_i's basis needs state degree
    # >= ceil((k_t - k_g)/2). (Sound as a reduction: it only restricts the search.)
    k_t = min_sdeg(data.target)
    if not data.margin.is_zero():
        k_t = min(k_t, min_sdeg(data.margin))
    if data.level_direction is not None:
        k_t = min(k_t, min_sdeg(data.level_direction))
    multipliers = []
    possible: set[Monomial] = set(m for m, _ in data.target.items())
    if data.level_direction is not None:
        possible |= {m for m, _ in data.level_direction.items()}
    k_all = k_t  # lowest state degree any term of the identity can have
    for name, g in data.hypotheses:
        half = (total - g.degree()) // 2
        if half < 0:
            continue
        # never above the half degree: a hypothesis whose lowest form is negative (dV/dt) can meet sigma_0's
        # lowest form below the target's order, so the restriction is a preference, not a requirement
        low = max(0, -(-(k_t - min_sdeg(g)) // 2)) if options.newton_reduction and options.low_degree_multipliers else 0
        if options.cap_low_degree:
            low = min(low, half)
        k_all = min(k_all, 2 * low + min_sdeg(g))
        basis = tuple(m for m in monomials_up_to_degree(n, half) if sdeg(m) >= low)
        multipliers.append((name, basis))
        possible |= minkowski_support(minkowski_support(basis, basis), [m for m, _ in g.items()])
    free = []
    for name, h in data.equalities:
        d = total - h.degree()
        if d < 0:
            continue
        basis = tuple(monomials_up_to_degree(n, d))  # free multipliers: no sign argument applies
        free.append((name, basis))
        possible |= minkowski_support(basis, [m for m, _ in h.items()])
    if options.newton_reduction:
        sigma0 = half_newton_basis(possible, n, total // 2)
        sigma0 = [m for m in sigma0 if sdeg(m) >= -(-k_all // 2)]
        sigma0 = prune_diagonal(sigma0, possible)
    else:
        sigma0 = monomials_up_to_degree(n, total // 2)
    return BasisChoice(total, tuple(sigma0), tuple(multipliers), tuple(free))


def _round(x: float, denominator: int) -> Fraction:
    return Fraction(round(float(x) * denominator), denominator)


def _round_psd(matrix: np.ndarray, denominator: int, floor: float) -> tuple[tuple[Fraction, ...], ...]:
    sym = 0.5 * (matrix + matrix.T)
    if sym.size:
        w, u = np.linalg.eigh(sym)
        lift = floor * max(1.0, float(np.max(np.abs(w))))
        w = np.maximum(w, lift)
        sym = (u * w) @ u.T
    n = sym.shape[0]
    out = [[Fraction(0)] * n for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            out[i][j] = out[j][i] = _round(sym[i, j], denominator)
    return tuple(tuple(row) for row in out)


def _symmetries(data: PsatzData) -> list[tuple[int, ...]]:
    polys = [data.target, data.margin] + [g for _, g in data.hypotheses] + [h for _, h in data.equalities]
    if data.level_direction is not None:
        polys.append(data.level_direction)
    return sign_symmetries(polys, len(data.variables))


def _block_diagonal(parts) -> tuple[tuple[Monomial, ...], tuple[tuple[Fraction, ...], ...]]:
    """One Gram matrix over the concatenated bases of the blocks (zeros between blocks)."""
    basis = tuple(m for b, _ in parts for m in b)
    n = len(basis)
    out = [[Fraction(0)] * n for _ in range(n)]
    at = 0
    for b, gram in parts:
        for i in range(len(b)):
            for j in range(len(b)):
                out[at + i][at + j] = gram[i][j]
        at += len(b)
    return basis, tuple(tuple(row) for row in out)


def solve_psatz(data: PsatzData, objective: str, solver: SolverOptions, options: SosOptions,
                level: Fraction | None = None, epsilon: Fraction = Fraction(0),
                bases: BasisChoice | None = None) -> ProgramResult:
    """Build and solve one program (a :class:`~verify.sos.sos_program.SosProgram`); round the multipliers of a
    SOLVED program to rationals.

    Parameters
    ----------
    objective : {"margin", "level", "epsilon", "margin_epsilon"}
    level : Fraction, optional
        Fixed level (``"margin"``/``"epsilon"`` with a ``level_direction``).
    epsilon : Fraction
        Fixed epsilon (``"margin"``/``"level"``).
    """
    start = time.perf_counter()
    bases = bases or choose_bases(data, options)
    symmetries = _symmetries(data) if options.sign_symmetry else []

    def split(basis: tuple[Monomial, ...]) -> list[tuple[Monomial, ...]]:
        return split_by_character(basis, symmetries) if symmetries and basis else [basis]

    v = data.variables
    prog = SosProgram(v, options.gram_cone)
    tau = prog.new_scalar() if objective in ("margin", "margin_epsilon") else None
    gamma = prog.new_scalar() if objective == "level" else None
    eps_var = prog.new_scalar() if objective == "epsilon" else None
    # the identity as "Gram terms + multipliers (+ objective terms) - fixed data == 0", one row per monomial
    identity = AffinePolynomial(v)
    blocks: list[tuple[str, tuple[Monomial, ...], int]] = []
    hyps = dict(data.hypotheses)
    specs = [("1", sub, None) for sub in split(bases.sigma0)]
    specs += [(name, sub, hyps[name]) for name, basis in bases.multipliers for sub in split(basis)]
    for name, basis, g in specs:  # sigma_0 and the multipliers, one Gram block per parity character
        if not basis:
            continue
        gram, first = prog.new_gram(basis, name)
        blocks.append((name, basis, first))
        identity = identity + (gram if g is None else gram.times(g))
        if name == "1" and tau is not None:  # sigma_0 = P + tau I: an interior solution survives rounding
            squares = Polynomial(v, {tuple(2 * a for a in m): Fraction(1) for m in basis})
            identity = identity + AffinePolynomial.linear(v, [tau], [squares])
    lambdas = []
    for name, basis in bases.free:
        if symmetries:  # an invariant equality needs only an invariant multiplier
            zero = tuple(0 for _ in symmetries)
            basis = tuple(m for m in basis if character(m, symmetries) == zero)
        lam, cols = prog.new_free([Polynomial.monomial(v, m) for m in basis])
        lambdas.append((name, basis, cols))
        identity = identity + lam.times(dict(data.equalities)[name])
    fixed = AffinePolynomial.constant(data.target)
    if objective == "level":
        identity = identity - AffinePolynomial.linear(v, [gamma], [data.level_direction])
    elif level is not None:
        fixed = fixed + AffinePolynomial.constant(data.level_direction).scale(float(level))
    if objective == "margin_epsilon":  # epsilon = tau: one program instead of "epsilon" then "margin"
        identity = identity + AffinePolynomial.linear(v, [tau], [data.margin])
    elif objective == "epsilon":
        identity = identity + AffinePolynomial.linear(v, [eps_var], [data.margin])
    else:
        fixed = fixed - AffinePolynomial.constant(data.margin).scale(float(epsilon))
    prog.add_zero(identity - fixed)
    goal = {"margin": tau, "margin_epsilon": tau, "level": gamma, "epsilon": eps_var}[objective]
    if objective != "level":
        prog.add_bounds(goal, upper=1.0)
    prog.set_objective({goal: 1.0}, "maximize")
    out = prog.solve(solver)
    build = time.perf_counter() - start - out.backend.solve_seconds
    sizes = {"rows": out.sizes.get("rows", 0), "gram_sizes": [len(b) for _, b, _ in blocks],
             "free": sum(len(b) for _, b, _ in lambdas), "sign_symmetries": len(symmetries)}
    if out.values is None:
        return ProgramResult(out.backend, None, None, build, bases, f"solver status {out.backend.raw_status}", sizes)
    den, floor = options.rounding_denominator, options.eigen_floor
    merged: dict[str, list[tuple[tuple[Monomial, ...], tuple[tuple[Fraction, ...], ...]]]] = {}
    for name, basis, first in blocks:
        val = out.gram(first, len(basis))
        if tau is not None and name == "1":
            val = val + float(out.values[tau]) * np.eye(len(basis))
        merged.setdefault(name, []).append((basis, _round_psd(val, den, 0.0 if name == "1" else floor)))
    sos = [(name, *_block_diagonal(parts)) for name, parts in merged.items()]
    free = []
    for name, basis, cols in lambdas:
        coeffs = {m: _round(out.values[j], den) for m, j in zip(basis, cols, strict=True)}
        free.append((name, Polynomial(data.variables, coeffs)))
    objective_value = float(out.values[goal])
    if objective == "margin_epsilon":
        # half of tau as the identity's epsilon: the other half stays in sigma_0 (the exact projection moves it)
        half = max(float(out.values[tau]), 0.0) / 2
        epsilon = Fraction(math.floor(half * 2**40), 2**40)
    sol = RawSolution(epsilon, tuple(sos), tuple(free), level)
    return ProgramResult(out.backend, sol, objective_value, build, bases, "", sizes)
