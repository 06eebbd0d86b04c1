"""Output kinematics of leader-follower unicycles, derived from the geometry with sympy.

The style follows :mod:`sympy.physics.mechanics`: a derivation object is built from symbols, one verb
(:meth:`~EdgeGeometry.derive`) does the work, and the results are frozen dataclasses whose fields are
sympy expressions. Nothing here knows the paper's printed formulas; :mod:`hybrid.paper_claims` compares them
with what is derived here.

Geometry (the coordinator's convention, :data:`COORDINATOR`): the follower's controlled point is
:math:`P_j = C_j + d\\,u(\\theta_j)` with :math:`u(a) = (\\cos a, \\sin a)`, and

.. math::

    P_j - C_i = l_{ij}\\, u(\\theta_i + \\psi_{ij}), \\qquad
    \\gamma_{ij} = \\theta_i + \\psi_{ij} - \\theta_j .

Differentiating this identity along the unicycle kinematics (1) and projecting onto
:math:`u(\\theta_i+\\psi)` and its normal gives :math:`\\dot l` and :math:`\\dot\\psi` by a linear solve.
Other conventions (:class:`Convention`) change the geometry so that tests can show the printed
formulas fail for them.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache

import mpmath
import sympy as sp
from sympy.simplify.fu import TR10i

__all__ = [
    "Convention", "COORDINATOR", "Unicycle", "UNICYCLE", "EdgeSymbols", "edge_symbols",
    "OutputKinematics", "EdgeGeometry", "edge_kinematics", "ObstacleDistance", "DistanceKinematics",
    "IOLinearization", "InputOutputLinearization", "sbc_linearization", "ssc_linearization",
    "sdoc_linearization", "trig_normal_form", "identity_residual", "numeric_residual", "real",
    "collapse_trig",
]


def real(name: str) -> sp.Symbol:
    """A real sympy symbol (every symbol of the derivations is real)."""
    return sp.Symbol(name, real=True)


# ------------------------------------------------------------------------------------------------
# the model (1)
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Unicycle:
    """Kinematic model ``(x', y', theta') = rates(v, w, theta)``; the default is the paper's (1).

    .. math::

        \\dot x = v\\cos\\theta, \\quad \\dot y = v\\sin\\theta, \\quad \\dot\\theta = \\omega
    """

    rates: Callable[[sp.Expr, sp.Expr, sp.Expr], tuple[sp.Expr, sp.Expr, sp.Expr]]

    def __call__(self, v, w, theta):
        return tuple(self.rates(v, w, theta))


UNICYCLE = Unicycle(lambda v, w, th: (v * sp.cos(th), v * sp.sin(th), w))


# ------------------------------------------------------------------------------------------------
# conventions
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Convention:
    """How separation and bearing are measured.

    Parameters
    ----------
    point_sign
        ``+1``: the controlled point is ``d`` ahead of the axle; ``-1``: behind it.
    bearing_sense
        ``+1``: bearing counter-clockwise from the leader heading; ``-1``: clockwise.
    separation_to
        ``"point"``: ``l`` ends at the follower's controlled point; ``"centre"``: at its centre.
    separation_from
        ``"centre"``: ``l`` starts at the leader's centre; ``"follower"``: it is the vector from the
        follower's point to the leader's centre (bearing then measured from the follower heading).
    bearing_of
        ``"point"`` or ``"centre"``: which follower point the bearing ``psi`` is the angle of.
    """

    point_sign: int = 1
    bearing_sense: int = 1
    separation_to: str = "point"
    separation_from: str = "centre"
    bearing_of: str = "point"

    @property
    def polar(self) -> bool:
        """True when ``l`` and ``psi`` are the polar coordinates of one and the same vector."""
        return self.separation_to == self.bearing_of and self.separation_from == "centre"


#: The convention stated in :mod:`hybrid.formation` (and under which the paper's formulas hold).
COORDINATOR = Convention()


# ------------------------------------------------------------------------------------------------
# symbols
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EdgeSymbols:
    """Symbols of one leader -> follower edge (``i`` -> ``j``)."""

    leader: str
    follower: str
    l: sp.Symbol
    psi: sp.Symbol
    theta_i: sp.Symbol
    theta_j: sp.Symbol
    v_i: sp.Symbol
    w_i: sp.Symbol
    v_j: sp.Symbol
    w_j: sp.Symbol
    d: sp.Symbol

    @property
    def gamma(self) -> sp.Expr:
        """:math:`\\gamma_{ij} = \\theta_i + \\psi_{ij} - \\theta_j` (as in (4))."""
        return self.theta_i + self.psi - self.theta_j

    @property
    def e_theta(self) -> sp.Expr:
        return self.theta_i - self.theta_j


@cache
def edge_symbols(leader: str = "i", follower: str = "j", d: str | None = None) -> EdgeSymbols:
    """Symbols ``l_ij, psi_ij, theta_i, theta_j, v_i, omega_i, v_j, omega_j, d`` of an edge."""
    tag = f"{leader}{follower}" if len(leader) == 1 and len(follower) == 1 else f"{leader}_{follower}"
    return EdgeSymbols(
        leader, follower, real(f"l_{tag}"), real(f"psi_{tag}"), real(f"theta_{leader}"),
        real(f"theta_{follower}"), real(f"v_{leader}"), real(f"omega_{leader}"), real(f"v_{follower}"),
        real(f"omega_{follower}"), real(d or ("d" if len(follower) == 1 else f"d_{follower}")),
    )


# ------------------------------------------------------------------------------------------------
# exact identity checks
# ------------------------------------------------------------------------------------------------
def _trig_atoms(expr: sp.Expr) -> set[sp.Symbol]:
    out: set[sp.Symbol] = set()
    for f in expr.atoms(sp.sin, sp.cos, sp.tan):
        out |= f.args[0].free_symbols
    return out


def trig_normal_form(expr: sp.Expr, angles: Iterable[sp.Symbol] | None = None) -> sp.Expr:
    """Canonical form of a trigonometric polynomial modulo :math:`\\sin^2 a + \\cos^2 a = 1`.

    Every ``sin``/``cos`` of a sum of ``angles`` is expanded into products of ``sin a``, ``cos a``;
    these are replaced by symbols ``S_a``, ``C_a`` and every power ``S_a^k`` with ``k >= 2`` is
    reduced with :math:`S_a^2 = 1 - C_a^2`. The ideal generators have coprime leading terms, so the
    result is zero exactly when ``expr`` vanishes identically (as a function of real angles).
    """
    expr = sp.sympify(expr)
    angles = list(angles) if angles is not None else sorted(_trig_atoms(expr), key=str)
    expr = expr.rewrite(sp.tan, sp.sin) if expr.has(sp.tan) else expr
    expanded = sp.expand_trig(sp.expand(expr))
    subs, s_syms = {}, []
    for a in angles:
        S, C = sp.Dummy(f"S_{a}"), sp.Dummy(f"C_{a}")
        subs[sp.sin(a)], subs[sp.cos(a)] = S, C
        s_syms.append((S, C))
    poly_expr = sp.expand(expanded.xreplace(subs))
    if poly_expr == 0:
        return sp.Integer(0)
    gens = [g for pair in s_syms for g in pair]
    if not gens:
        return poly_expr
    if not poly_expr.is_polynomial(*gens):  # trig in a denominator: the numerator decides zero-ness
        poly_expr = sp.expand(sp.fraction(sp.together(poly_expr))[0])
    poly = sp.Poly(poly_expr, *gens)
    reduced = sp.Integer(0)
    for monom, coeff in poly.terms():
        term = sp.sympify(coeff)
        for idx in range(0, len(gens), 2):
            ks, kc = monom[idx], monom[idx + 1]
            S, C = gens[idx], gens[idx + 1]
            term *= S ** (ks % 2) * C**kc * (1 - C**2) ** (ks // 2)
        reduced += term
    reduced = sp.expand(reduced)
    back = {}
    for a, (S, C) in zip(angles, s_syms, strict=True):
        back[S], back[C] = sp.sin(a), sp.cos(a)
    return reduced.xreplace(back)


def identity_residual(expr: sp.Expr, angles: Iterable[sp.Symbol] | None = None) -> sp.Expr:
    """The normal form of the numerator of ``together(expr)``: zero iff ``expr == 0`` identically.

    Denominators are only cleared (never multiplied out), so the identity holds wherever they are
    non-zero.
    """
    num, _ = sp.fraction(sp.together(sp.sympify(expr)))
    return trig_normal_form(num, angles)


def numeric_residual(expr: sp.Expr, samples: int = 12, seed: int = 0, dps: int = 40,
                     fixed: Mapping[sp.Symbol, float] | None = None,
                     ranges: Mapping[sp.Symbol, tuple[float, float]] | None = None) -> tuple[float, dict]:
    """Largest ``|expr|`` over random points (mpmath, ``dps`` digits) and the point where it occurs.

    Symbols not in ``fixed`` are drawn from ``ranges`` (default ``[0.2, 1.5]``), so separations and
    speeds stay positive and no denominator vanishes generically.
    """
    fixed = dict(fixed or {})
    ranges = dict(ranges or {})
    expr = sp.sympify(expr).subs({k: sp.Float(v, dps) for k, v in fixed.items()})
    syms = sorted(expr.free_symbols, key=str)
    fn = sp.lambdify(syms, expr, "mpmath")
    rng = random.Random(seed)
    worst, where = 0.0, {}
    with mpmath.workdps(dps):
        for _ in range(samples):
            point = {s: rng.uniform(*ranges.get(s, (0.2, 1.5))) for s in syms}
            val = abs(fn(*(mpmath.mpf(point[s]) for s in syms)))
            if val >= worst:
                worst, where = float(val), point
    return worst, {str(k): v for k, v in where.items()} | {str(k): v for k, v in fixed.items()}


def _sum_to_angle(expr: sp.Expr) -> sp.Expr:
    """``cos a cos b + sin a sin b -> cos(a - b)`` and friends (fu's TR10i; much cheaper than trigsimp)."""
    out = TR10i(sp.factor_terms(sp.expand(expr)))
    return out if sp.count_ops(out) <= sp.count_ops(expr) else expr


def collapse_trig(expr: sp.Expr, inputs: Sequence[sp.Symbol] = ()) -> sp.Expr:
    """Readable form: collect ``expr`` in ``inputs`` and fold each (small) trig coefficient into sums."""
    expr = sp.expand(expr)
    if not inputs:
        return _sum_to_angle(expr)
    poly = sp.Poly(expr, *inputs)
    out = sp.Integer(0)
    for monom, coeff in poly.terms():
        term = _sum_to_angle(coeff)
        for g, k in zip(inputs, monom, strict=True):
            term *= g**k
        out += term
    return out


# ------------------------------------------------------------------------------------------------
# leader -> follower edge
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OutputKinematics:
    """Derived rates of the separation and bearing of one edge.

    Attributes
    ----------
    l_dot, psi_dot
        :math:`\\dot l_{ij}`, :math:`\\dot\\psi_{ij}` in terms of ``l, psi, theta_i, theta_j`` and the
        inputs; under :data:`COORDINATOR`

        .. math::

            \\dot l = v_j\\cos\\gamma + d\\omega_j\\sin\\gamma - v_i\\cos\\psi, \\qquad
            \\dot\\psi = \\frac{v_i\\sin\\psi - v_j\\sin\\gamma + d\\omega_j\\cos\\gamma}{l} - \\omega_i .
    l_dot_raw, psi_dot_raw
        The same before collecting (straight out of the linear solve).
    point_velocity
        :math:`\\dot P_j` from (1) (a 2-tuple).
    """

    symbols: EdgeSymbols
    convention: Convention
    l_dot: sp.Expr
    psi_dot: sp.Expr
    l_dot_raw: sp.Expr
    psi_dot_raw: sp.Expr
    point_velocity: tuple[sp.Expr, sp.Expr]

    @property
    def inputs(self) -> tuple[sp.Symbol, ...]:
        s = self.symbols
        return (s.v_i, s.w_i, s.v_j, s.w_j)


@dataclass(frozen=True)
class EdgeGeometry:
    """Derivation of :math:`\\dot l_{ij}`, :math:`\\dot\\psi_{ij}` from the geometry of one edge.

    Only conventions whose ``l`` and ``psi`` describe one vector (:attr:`Convention.polar`) have a
    polar form; the others are checked numerically in raw coordinates (:meth:`raw_outputs`).
    """

    symbols: EdgeSymbols = field(default_factory=edge_symbols)
    convention: Convention = COORDINATOR
    model: Unicycle = UNICYCLE

    def _unit(self, a):
        return sp.Matrix([sp.cos(a), sp.sin(a)])

    def point_velocity(self) -> sp.Matrix:
        """:math:`\\dot P_j` obtained by differentiating ``P_j = C_j + sigma d u(theta_j)`` along (1)."""
        s, c = self.symbols, self.convention
        x, y, th = real("x_tmp"), real("y_tmp"), s.theta_j
        offset = c.point_sign if c.separation_to == "point" else 0
        point = sp.Matrix([x + offset * s.d * sp.cos(th), y + offset * s.d * sp.sin(th)])
        rates = self.model(s.v_j, s.w_j, th)
        return point.jacobian([x, y, th]) * sp.Matrix(rates)

    def derive(self) -> OutputKinematics:
        """Differentiate ``P_j - C_i = l u(theta_i + kappa psi)`` along (1) and solve for ``(l', psi')``.

        .. math::

            \\dot P_j - \\dot C_i = \\dot l\\, u(\\phi) + l\\dot\\phi\\, u^\\perp(\\phi), \\qquad
            \\phi = \\theta_i + \\kappa\\psi .
        """
        s, c = self.symbols, self.convention
        if not c.polar:
            raise ValueError("this convention has no polar form; use raw_outputs() and numeric checks")
        leader_rates = self.model(s.v_i, s.w_i, s.theta_i)
        rel_velocity = self.point_velocity() - sp.Matrix(leader_rates[:2])
        phi = s.theta_i + c.bearing_sense * s.psi
        basis = sp.Matrix.hstack(self._unit(phi), s.l * sp.Matrix([-sp.sin(phi), sp.cos(phi)]))
        # linear solve by Cramer's rule; det(basis) = l (cos^2 + sin^2) reduces to l exactly
        sol = basis.adjugate() * rel_velocity / trig_normal_form(basis.det())
        l_rate, phi_rate = sol[0], sol[1]
        psi_rate = c.bearing_sense * (phi_rate - leader_rates[2])
        inputs = (s.v_i, s.w_i, s.v_j, s.w_j)
        return OutputKinematics(
            s, c, collapse_trig(l_rate, inputs), collapse_trig(sp.expand(psi_rate * s.l), inputs) / s.l,
            l_rate, psi_rate, (rel_velocity[0] + leader_rates[0], rel_velocity[1] + leader_rates[1]),
        )

    # -- raw coordinates (any convention), for numeric checks -------------------------------------
    def raw_outputs(self) -> tuple[dict[str, sp.Expr], dict[sp.Symbol, sp.Expr]]:
        """``(l, psi)`` as functions of raw poses and their time derivatives along (1).

        Returns ``({"l": l, "psi": psi, "l_dot": .., "psi_dot": ..}, pose symbols -> values)``; the
        pose symbols are ``x_i, y_i, theta_i, x_j, y_j, theta_j``.
        """
        s, c = self.symbols, self.convention
        xi, yi, xj, yj = real(f"x_{s.leader}"), real(f"y_{s.leader}"), real(f"x_{s.follower}"), \
            real(f"y_{s.follower}")
        thi, thj = s.theta_i, s.theta_j
        point = (xj + c.point_sign * s.d * sp.cos(thj), yj + c.point_sign * s.d * sp.sin(thj))
        centre = (xj, yj)
        sep_end = point if c.separation_to == "point" else centre
        brg_end = point if c.bearing_of == "point" else centre
        if c.separation_from == "centre":
            lvec = (sep_end[0] - xi, sep_end[1] - yi)
            bvec = (brg_end[0] - xi, brg_end[1] - yi)
            ref_heading = thi
        else:  # the follower looks at the leader
            lvec = (xi - sep_end[0], yi - sep_end[1])
            bvec = (xi - brg_end[0], yi - brg_end[1])
            ref_heading = thj
        l_expr = sp.sqrt(lvec[0] ** 2 + lvec[1] ** 2)
        psi_expr = c.bearing_sense * (sp.atan2(bvec[1], bvec[0]) - ref_heading)
        coords = (xi, yi, thi, xj, yj, thj)
        rates = (*self.model(s.v_i, s.w_i, thi), *self.model(s.v_j, s.w_j, thj))
        out = {"l": l_expr, "psi": psi_expr}
        for key, e in (("l_dot", l_expr), ("psi_dot", psi_expr)):
            out[key] = sum(sp.diff(e, q) * r for q, r in zip(coords, rates, strict=True))
        return out, dict(zip(coords, coords, strict=True))


# ------------------------------------------------------------------------------------------------
# distance to an obstacle
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DistanceKinematics:
    """Derived rate of the distance :math:`\\delta` from ``P_j`` to a smooth convex obstacle.

    ``delta_dot`` is :math:`v_j\\sin\\gamma_{0j} - d\\omega_j\\cos\\gamma_{0j}` with
    :math:`\\gamma_{0j} = \\theta_0 - \\theta_j`; ``independent_of`` lists the symbols (speed of the
    nearest boundary point) that the first-order optimality condition eliminated.
    """

    delta_dot: sp.Expr
    delta_dot_raw: sp.Expr
    theta_0: sp.Symbol
    delta: sp.Symbol
    independent_of: tuple[sp.Symbol, ...]


@dataclass(frozen=True)
class ObstacleDistance:
    """Derivation of :math:`\\dot\\delta` for :math:`\\delta = |P_j - q|`, ``q`` the nearest boundary point.

    The nearest point moves along the boundary tangent :math:`t = u(\\theta_0)` with an arbitrary
    speed :math:`\\mu` (that is all the first-order condition :math:`(P_j - q)\\cdot t = 0` says for a
    smooth convex boundary), and the outward normal is :math:`n = (\\sin\\theta_0, -\\cos\\theta_0)`.
    """

    symbols: EdgeSymbols = field(default_factory=edge_symbols)
    model: Unicycle = UNICYCLE
    #: ``+1``: outward normal ``(sin th0, -cos th0)`` (coordinator); ``-1``: the opposite choice
    normal_sign: int = 1
    #: ``+1``: ``delta`` measured from the controlled point ``P_j``; ``-1``: from a point behind the axle
    point_sign: int = 1

    def derive(self) -> DistanceKinematics:
        s = self.symbols
        th0, delta, mu = real("theta_0"), sp.Symbol("delta", positive=True), real("mu")
        X, Y = real("X"), real("Y")  # P_j - q
        point_vel = EdgeGeometry(s, Convention(point_sign=self.point_sign), self.model).point_velocity()
        q_vel = sp.Matrix([mu * sp.cos(th0), mu * sp.sin(th0)])
        rel = point_vel - q_vel
        dist = sp.sqrt(X**2 + Y**2)
        raw = sp.diff(dist, X) * rel[0] + sp.diff(dist, Y) * rel[1]
        # at the nearest point P_j - q = delta n
        n = self.normal_sign
        raw = raw.subs({X: n * delta * sp.sin(th0), Y: -n * delta * sp.cos(th0)})
        raw = sp.simplify(raw)
        rate = collapse_trig(raw, (s.v_j, s.w_j, mu))
        return DistanceKinematics(rate, raw, th0, delta, (mu,))


# ------------------------------------------------------------------------------------------------
# input-output linearisation
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class IOLinearization:
    """Result of an input-output linearisation :math:`A(x)\\,(v, \\omega)^T + c(x) = r`.

    Attributes
    ----------
    outputs
        Output names, e.g. ``("l", "psi")``.
    rates
        Derived output rates (affine in the follower inputs).
    decoupling_matrix, drift
        ``A`` and ``c`` above.
    determinant
        ``det A`` collapsed (``d/l`` for SBC, ``d sin(gamma_jk - gamma_ik)`` for SSC,
        ``-d cos(gamma_0j - gamma_ij)`` for SDoC).
    singular_set
        Factors of the determinant's numerator and denominator that must not vanish
        (human-readable conditions ``expr != 0``).
    v, w
        The unique control law (linear solve) making the outputs' rates equal ``targets``.
    targets
        The assigned rates (symbols ``s_ij``, ``b_ij``, ...).
    """

    controller: str
    outputs: tuple[str, ...]
    rates: tuple[sp.Expr, ...]
    follower_inputs: tuple[sp.Symbol, sp.Symbol]
    decoupling_matrix: sp.ImmutableMatrix
    drift: tuple[sp.Expr, ...]
    determinant: sp.Expr
    singular_set: tuple[sp.Expr, ...]
    targets: tuple[sp.Symbol, ...]
    v: sp.Expr
    w: sp.Expr
    angles: tuple[sp.Symbol, ...]


@dataclass(frozen=True)
class InputOutputLinearization:
    """Solve ``rates(v, w) = targets`` for the follower inputs ``(v, w)``.

    .. math::

        (v, \\omega)^T = \\frac{\\operatorname{adj} A}{\\det A}\\,(r - c), \\qquad
        \\dot y = A(x)\\,(v, \\omega)^T + c(x)

    Parameters
    ----------
    rates
        Output rates, affine in ``follower_inputs``.
    targets
        Symbols for the assigned output rates (``s_ij``, ``b_ij``, ...).
    angles
        The angle symbols the results depend on (for normal forms).
    """

    controller: str
    outputs: tuple[str, ...]
    rates: tuple[sp.Expr, ...]
    follower_inputs: tuple[sp.Symbol, sp.Symbol]
    targets: tuple[sp.Symbol, ...]
    angles: tuple[sp.Symbol, ...]

    def derive(self) -> IOLinearization:
        A, b = sp.linear_eq_to_matrix([sp.expand(r) for r in self.rates], list(self.follower_inputs))
        drift = tuple(-x for x in b)  # rates = A u + drift
        # Cramer's rule: u = adj(A) (targets - drift) / det(A); keeps the printed shape of (2)-(11)
        det_raw = sp.expand(A.det())
        det_c = sp.trigsimp(_collapse_rational(det_raw, ()))  # small: trigsimp is affordable here
        rhs = sp.Matrix([t - c for t, c in zip(self.targets, drift, strict=True)])
        numer = A.adjugate() * rhs
        num, den = sp.fraction(sp.together(det_c))
        v, w = (_quotient(sp.expand(n * den), num) for n in numer)
        factors = []
        for part in (num, den):
            for fac, _ in sp.factor_list(part)[1]:
                factors.append(fac)
        return IOLinearization(self.controller, self.outputs, self.rates, self.follower_inputs, sp.ImmutableMatrix(A),
                               drift, det_c, tuple(factors), self.targets, v, w, self.angles)


def _quotient(numerator: sp.Expr, denominator: sp.Expr) -> sp.Expr:
    """``numerator / denominator`` with their common polynomial factor cancelled."""
    g = sp.gcd(numerator, denominator)
    return sp.expand(numerator / g) / sp.expand(denominator / g)


def _collapse_rational(expr: sp.Expr, inputs: Sequence[sp.Symbol]) -> sp.Expr:
    num, den = sp.fraction(sp.together(expr))
    den = _sum_to_angle(sp.factor(den))
    num = collapse_trig(num, [i for i in inputs if num.has(i)])
    return num / den


# ------------------------------------------------------------------------------------------------
# the three controllers, generic symbols
# ------------------------------------------------------------------------------------------------
@cache
def edge_kinematics(leader: str, follower: str, convention: Convention = COORDINATOR,
                    model: Unicycle = UNICYCLE) -> OutputKinematics:
    """The derived rates of ``l`` and ``psi`` of the edge ``leader -> follower`` (generic symbols, cached)."""
    return EdgeGeometry(edge_symbols(leader, follower), convention, model).derive()


@cache
def sbc_linearization(convention: Convention = COORDINATOR, model: Unicycle = UNICYCLE) -> IOLinearization:
    """SB_ijC: outputs ``(l_ij, psi_ij)``, targets ``(s_ij, b_ij)``."""
    e = edge_kinematics("i", "j", convention, model)
    s = e.symbols
    return InputOutputLinearization(
        "SBC", ("l", "psi"), (e.l_dot, e.psi_dot), (s.v_j, s.w_j), (real("s_ij"), real("b_ij")),
        (s.theta_i, s.theta_j, s.psi),
    ).derive()


@cache
def ssc_linearization(model: Unicycle = UNICYCLE) -> IOLinearization:
    """S_ikS_jkC: outputs ``(l_ik, l_jk)``, targets ``(s_ik, s_jk)``."""
    a, b = edge_kinematics("i", "k", COORDINATOR, model), edge_kinematics("j", "k", COORDINATOR, model)
    sa, sb = a.symbols, b.symbols
    return InputOutputLinearization(
        "SSC", ("l_ik", "l_jk"), (a.l_dot, b.l_dot), (sa.v_j, sa.w_j), (real("s_ik"), real("s_jk")),
        (sa.theta_i, sb.theta_i, sa.theta_j, sa.psi, sb.psi),
    ).derive()


@cache
def sdoc_linearization(model: Unicycle = UNICYCLE) -> IOLinearization:
    """SDoC: outputs ``(l_ij, delta)``, targets ``(s_ij, s_0j)``."""
    e = edge_kinematics("i", "j", COORDINATOR, model)
    dist = ObstacleDistance(e.symbols, model).derive()
    s = e.symbols
    return InputOutputLinearization(
        "SDoC", ("l", "delta"), (e.l_dot, dist.delta_dot), (s.v_j, s.w_j), (real("s_ij"), real("s_0j")),
        (s.theta_i, s.theta_j, s.psi, dist.theta_0),
    ).derive()
