"""Closed-loop error dynamics of every mode of a formation, and the internal dynamics (13)-(14).

Built on the derived control laws of :mod:`hybrid.kinematics` (never on the printed ones).

State of a follower ``j`` (names carry robot names, e.g. ``e_l_R1_R2``):

* SBC on leader ``i``: :math:`e_l = l^d - l`, :math:`e_\\psi = \\psi^d - \\psi`,
  :math:`e_\\theta = \\theta_i - \\theta_j`;
* SSC on leaders ``(i, j)``: :math:`e_{l,ik}, e_{l,jk}`, :math:`e_\\theta = \\theta_i - \\theta_k` (first
  leader), plus the bearings :math:`\\psi_{ik}, \\psi_{jk}` as auxiliary states (they enter
  :math:`\\gamma_{ik}, \\gamma_{jk}`; their rates are derived too, so the system is a closed ODE);
* SDoC on leader ``i``: :math:`e_l`, :math:`e_\\delta = \\delta_0 - \\delta`, :math:`e_\\theta`, auxiliary
  :math:`\\psi_{ij}`, and the boundary direction :math:`\\gamma_{0j} = \\theta_0 - \\theta_j` as an
  exogenous bounded parameter (it depends on the obstacle's shape).

Absolute headings never appear: all formulas are invariant under a common rotation, so the reference
heading is set to zero and :math:`\\theta_r = -h_r` with :math:`h_r = \\theta_{ref} - \\theta_r` the sum
of the :math:`e_\\theta` along the chain of first leaders.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, lru_cache

import sympy as sp

from .closed_loop import FollowerClosedLoop, exact_angle, exact_number, robot_inputs
from .formation import Formation, T
from .kinds import kind_of
from .kinematics import (
    UNICYCLE,
    IOLinearization,
    Unicycle,
    collapse_trig,
    edge_symbols,
    identity_residual,
    real,
    sbc_linearization,
    ssc_linearization,
    trig_normal_form,
)

__all__ = [
    "V_REF", "W_REF", "InternalDynamics", "sbc_internal_dynamics", "ssc_internal_dynamics",
    "FollowerClosedLoop", "ModeClosedLoop", "FormationDerivation", "exact_angle", "exact_number",
]

#: Reference robot inputs (functions of time, bounded parameters for the analysis).
V_REF = real("v_ref")
W_REF = real("omega_ref")


# ------------------------------------------------------------------------------------------------
# (13)-(14), generic symbols
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class InternalDynamics:
    """The orientation error of a follower, (13)-(14), derived from the control law.

    .. math::

        \\dot e_\\theta = \\omega_i - \\omega_j = -\\frac{v_i}{d}\\sin e_\\theta + \\eta

    Attributes
    ----------
    e_theta_dot
        :math:`\\omega_i - \\omega_j` with the derived :math:`\\omega_j` (in ``e_theta`` and bearings).
    nominal
        :math:`-(v_i/d)\\sin e_\\theta`.
    eta
        The perturbation :math:`\\eta = \\dot e_\\theta - \\text{nominal}`, explicit.
    eta_converged
        :math:`\\eta` with the output errors zero (targets ``s = b = 0``).
    vanishing
        Solutions (list of dicts) of ":math:`\\eta \\equiv 0` for every ``e_theta``": the Fourier
        coefficients of :math:`\\eta` in ``e_theta`` all zero.
    nominal_linearization
        :math:`\\partial(\\text{nominal})/\\partial e_\\theta` at 0: ``-v_i/d`` (stable iff ``v_i > 0``).
    """

    controller: str
    e_theta: sp.Symbol
    e_theta_dot: sp.Expr
    nominal: sp.Expr
    eta: sp.Expr
    eta_converged: sp.Expr
    vanishing: tuple[tuple[tuple[sp.Symbol, sp.Expr], ...], ...]
    nominal_linearization: sp.Expr
    substitution: tuple[tuple[sp.Symbol, sp.Expr], ...]


def _vanishing_conditions(expr: sp.Expr, e: sp.Symbol, unknowns) -> tuple:
    """Solve 'every coefficient of the trig polynomial ``expr`` in ``e`` is zero' for ``unknowns``."""
    nf = trig_normal_form(sp.expand(expr), [e])
    S, C = sp.Dummy("S"), sp.Dummy("C")
    poly = sp.Poly(nf.xreplace({sp.sin(e): S, sp.cos(e): C}), S, C)
    coeffs = [sp.expand(c) for c in poly.coeffs()]
    sols = sp.solve(coeffs, list(unknowns), dict=True)
    return tuple(tuple(sorted(s.items(), key=lambda kv: str(kv[0]))) for s in sols)


@cache
def sbc_internal_dynamics(model: Unicycle = UNICYCLE, law: IOLinearization | None = None) -> InternalDynamics:
    """(13)-(14) for SB_ijC with the derived law (or ``law``, e.g. a printed one)."""
    law = law or sbc_linearization(model=model)
    s = edge_symbols("i", "j")
    e = real("e_theta")
    sub = {s.theta_j: s.theta_i - e}
    edot = (s.w_i - law.w).subs(sub)
    nominal = -s.v_i / s.d * sp.sin(e)
    # normal form first (sin^2 + cos^2 = 1 is needed for the v_i terms to cancel), then fold sums back
    inputs = (s.w_i, *law.targets, s.v_i)
    eta = collapse_trig(trig_normal_form(sp.expand((edot - nominal) * s.d), [e, s.psi, s.theta_i]), inputs) / s.d
    sb, bb = law.targets
    eta_conv = collapse_trig(sp.expand(eta.subs({sb: 0, bb: 0}) * s.d), (s.w_i,)) / s.d
    vanish = _vanishing_conditions(eta, e, (s.w_i, sb, bb))
    return InternalDynamics("SBC", e, edot, nominal, eta, eta_conv, vanish,
                            sp.diff(nominal, e).subs(e, 0), tuple(sub.items()))


@cache
def ssc_internal_dynamics(model: Unicycle = UNICYCLE, law: IOLinearization | None = None) -> InternalDynamics:
    """(13)-(14) for S_ikS_jkC, orientation error w.r.t. the first leader ``i``.

    ``vanishing`` holds the conditions under the assumptions of Theorem 2.2 taken exactly
    (:math:`v_i = v_j`, :math:`\\theta_i = \\theta_j`, :math:`\\omega_i = 0`, outputs converged).
    """
    law = law or ssc_linearization(model=model)
    a, b = edge_symbols("i", "k"), edge_symbols("j", "k")
    e = real("e_theta")
    sub = {a.theta_j: a.theta_i - e}
    edot = (a.w_i - law.w).subs(sub)
    nominal = -a.v_i / a.d * sp.sin(e)
    eta = edot - nominal
    s1, s2 = law.targets
    eta_conv = eta.subs({s1: 0, s2: 0})
    exact_assumptions = {b.v_i: a.v_i, b.theta_i: a.theta_i, a.w_i: 0}
    residual = identity_residual(eta_conv.subs(exact_assumptions))
    vanish = ((tuple(sorted(exact_assumptions.items(), key=lambda kv: str(kv[0]))),) if residual == 0 else ())
    return InternalDynamics("SSC", e, edot, nominal, eta, eta_conv, vanish,
                            sp.diff(nominal, e).subs(e, 0), tuple(sub.items()))


# ------------------------------------------------------------------------------------------------
# closed loops of a formation's modes
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ModeClosedLoop:
    """The closed loop of one mode as an explicit ODE (cascaded over the topological order).

    Attributes
    ----------
    states, dynamics
        All followers' states and their rates; ``dynamics`` contain only ``states``, ``params``
        and the reference inputs :data:`V_REF`, :data:`W_REF`.
    inputs
        ``((robot, v, w), ...)``: every robot's closed-loop inputs, cascaded (the reference robot's are
        ``V_REF, W_REF``).
    followers
        The per-follower :class:`FollowerClosedLoop` (local, in leader-input symbols).
    headings
        ``((robot, h_r), ...)`` with :math:`h_r = \\theta_{ref} - \\theta_r` in the states.
    """

    mode: str
    order: tuple[str, ...]
    reference: str
    followers: tuple[FollowerClosedLoop, ...]
    states: tuple[sp.Symbol, ...]
    dynamics: tuple[sp.Expr, ...]
    params: tuple[sp.Symbol, ...]
    inputs: tuple[tuple[str, sp.Expr, sp.Expr], ...]
    headings: tuple[tuple[str, sp.Expr], ...]
    reference_v: sp.Expr
    reference_w: sp.Expr

    @property
    def reference_inputs(self) -> tuple[sp.Symbol, sp.Symbol]:
        return (V_REF, W_REF)

    @property
    def vector_field(self) -> dict[sp.Symbol, sp.Expr]:
        return dict(zip(self.states, self.dynamics, strict=True))

    def follower(self, robot: str) -> FollowerClosedLoop:
        for f in self.followers:
            if f.robot == robot:
                return f
        raise KeyError(robot)

    def with_reference(self) -> tuple[sp.Expr, ...]:
        """``dynamics`` with the config's reference inputs (expressions of :data:`hybrid.formation.T`)."""
        sub = {V_REF: self.reference_v, W_REF: self.reference_w}
        return tuple(e.subs(sub) for e in self.dynamics)

    @property
    def time(self) -> sp.Symbol:
        return T


@dataclass(frozen=True)
class FormationDerivation:
    """Closed-loop derivation for every mode of a :class:`~hybrid.formation.Formation`.

    Examples
    --------
    >>> loop = FormationDerivation(formation).derive("q3")   # doctest: +SKIP
    >>> loop.states, loop.dynamics                            # doctest: +SKIP
    """

    formation: Formation
    model: Unicycle = UNICYCLE

    def derive(self, mode: str) -> ModeClosedLoop:
        return _derive_mode(self.formation, mode, self.model)

    def derive_all(self) -> tuple[ModeClosedLoop, ...]:
        return tuple(self.derive(m.name) for m in self.formation.modes)


@lru_cache(maxsize=64)
def _derive_mode(formation: Formation, mode: str, model: Unicycle) -> ModeClosedLoop:
    ref = formation.reference.robot
    order = formation.topological_order(mode)
    heading: dict[str, sp.Expr] = {ref: sp.Integer(0)}  # h_r = theta_ref - theta_r
    cascaded: dict[str, tuple[sp.Expr, sp.Expr]] = {ref: (V_REF, W_REF)}
    followers: list[FollowerClosedLoop] = []
    states: list[sp.Symbol] = []
    dynamics: list[sp.Expr] = []
    params: list[sp.Symbol] = []
    for robot in order:
        if robot == ref:
            continue
        ctrl = formation.controller(formation.mode(mode).controller_of(robot))
        d = exact_number(formation.robot(robot).d)
        fl = _follower_loop(ctrl, heading, d, model, formation.robot(robot).d)
        followers.append(fl)
        sub = {}
        for leader, (vs, ws) in zip(fl.leaders, fl.leader_inputs, strict=True):
            sub[vs], sub[ws] = cascaded[leader]
        v_c, w_c = fl.v.xreplace(sub), fl.w.xreplace(sub)
        cascaded[robot] = (v_c, w_c)
        if fl.internal is not None:
            heading[robot] = heading[fl.leaders[0]] + fl.internal
        for st, rate in zip(fl.states, fl.rates, strict=True):
            states.append(st)
            dynamics.append(rate.xreplace(sub))
        params.extend(fl.params)
        if not fl.supported:  # AutonNavig: the robot's inputs are exogenous parameters of the mode
            params.extend((fl.v, fl.w))
    return ModeClosedLoop(
        mode, order, ref, tuple(followers), tuple(states), tuple(dynamics), tuple(params),
        tuple((r, *cascaded[r]) for r in order if r in cascaded), tuple(heading.items()),
        formation.reference.v, formation.reference.w,
    )


def _follower_loop(ctrl, heading: dict[str, sp.Expr], d: sp.Expr, model: Unicycle,
                   d_float: float) -> FollowerClosedLoop:
    """The kind's closed loop of ``ctrl``, or free inputs when it has none or a leader has no place yet."""
    loop = None
    if all(ld in heading for ld in ctrl.leaders):
        loop = kind_of(ctrl).closed_loop(ctrl, heading, d, model, d_float)
    if loop is not None:
        return loop
    v, w = robot_inputs(ctrl.robot)
    return FollowerClosedLoop(ctrl.robot, ctrl.name, ctrl.kind, tuple(ctrl.leaders), (), None, (), (), (), v, w, (),
                              None, (), d_float, supported=False)
