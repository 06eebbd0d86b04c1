"""Internal (orientation) dynamics of a follower, as exact polynomial systems for certificates.

The outputs of SBC and SSC obey exact linear dynamics (claims ``eq5``/``eq8`` of ``verify derive``);
what needs a proof is the internal dynamics :math:`e_\\theta = \\theta_i - \\theta_j`, equation (13):

.. math::

    \\dot e_\\theta = \\omega_i - \\omega_j(e_\\theta, \\text{outputs}, v_i, \\omega_i, \\dots).

The follower's :math:`\\omega_j` is the control law (by default the one *derived* by input-output
linearisation in :mod:`hybrid.kinematics`; tests substitute mutated laws). Everything the internal
dynamics depend on besides :math:`e_\\theta` becomes a bounded, possibly time-varying parameter:

* the leader's inputs :math:`v_i \\in [V_{lo}, V_{hi}]`, :math:`|\\omega_i| \\le W` (Theorem 2.1's
  assumptions, or a leader's own certified envelope in a cascade);
* the output errors :math:`|e_l| \\le E_l`, :math:`|k_2 e_\\psi| \\le k_2 E_\\psi`, and the actual
  bearing through a rational box around :math:`(\\cos\\psi, \\sin\\psi)` for :math:`|\\psi-\\psi^d|\\le E_\\psi`.

A claim "for all parameters in the box" is pointwise in time, so it holds for time-varying
parameters too. :math:`e_\\theta` is recast exactly as :math:`(s, c) = (\\sin e_\\theta, \\cos e_\\theta)`.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from functools import cache, lru_cache

import sympy as sp

from hybrid.disk_cache import disk_cached
from hybrid.formation import SBC, SSC
from hybrid.recast import STATES, E, polynomial_system, recast_polynomial, reduce_circles
from proofs.certificate import SystemSpec
from proofs.controllers import ControllerSpec, LeaderSpec, SbcSpec, SscSpec
from proofs.polynomial import Polynomial

from .exact import arc_box, to_fraction

__all__ = ["Envelope", "OutputBox", "InternalModel", "sbc_internal_model", "ssc_internal_model",
           "SBC_PARAMETERS", "SSC_PARAMETERS", "recast_polynomial", "polynomial_system"]

SBC_PARAMETERS = ("v_l", "w_l", "e_l", "b", "c_psi", "s_psi")
SSC_PARAMETERS = ("v_i", "v_j", "w_i", "e_li", "e_lj", "c_pi", "s_pi", "c_pj", "s_pj", "c_dt", "s_dt")


@dataclass(frozen=True)
class Envelope:
    """Bounds on a leader's inputs: :math:`v \\in [v_{lo}, v_{hi}]`, :math:`|\\omega| \\le w`."""

    v_lo: Fraction
    v_hi: Fraction
    w: Fraction

    @classmethod
    def from_floats(cls, v_lo, v_hi, w) -> Envelope:
        return cls(to_fraction(v_lo), to_fraction(v_hi), to_fraction(w))


@dataclass(frozen=True)
class OutputBox:
    """Half-widths of the output errors the internal-dynamics claim allows (radians for bearings)."""

    e_l: Fraction
    e_psi: Fraction = Fraction(0)


@dataclass(frozen=True)
class InternalModel:
    """The internal dynamics of one controller as a polynomial system plus its provenance."""

    controller: str
    system: SystemSpec
    e_dot: sp.Expr  # in e and the parameter symbols (trig of e kept): the original dynamics
    parameters: tuple[str, ...]
    box: tuple[tuple[Fraction, Fraction], ...]
    follower_inputs: tuple[sp.Expr, sp.Expr] | None = None  # (v, w) of the follower, same symbols
    #: when set, ``follower_inputs`` are (v, w) multiplied by this expression, positive on the box (SSC's
    #: determinant): the inputs themselves are rational, their scaled numerators polynomial
    input_scale: sp.Expr | None = None
    #: the controller the checker derives this system from (``proofs.controllers``); None for mutated laws
    spec: ControllerSpec | None = None

    def polynomial(self, expr: sp.Expr) -> Polynomial:
        """An expression in ``e`` (through sin/cos) and the parameters, recast exactly into (s_e, c_e)."""
        return recast_polynomial(expr, self.parameters)

    def e_dot_numeric(self):
        """``f(e, *params) -> e'`` (numpy), for falsification and plots."""
        return _lambdified(self.e_dot, self.parameters)


def _q(x: Fraction) -> sp.Rational:
    return sp.Rational(x.numerator, x.denominator)


@lru_cache(maxsize=256)
def _lambdified(e_dot: sp.Expr, params: tuple[str, ...]):
    syms = [E] + [sp.Symbol(p, real=True) for p in params]
    return sp.lambdify(syms, e_dot, "numpy", cse=True)


@cache
@disk_cached
def _derived_sbc_w() -> sp.Expr:
    from hybrid.kinematics import sbc_linearization

    return sbc_linearization().w


@cache
@disk_cached
def _derived_sbc_v() -> sp.Expr:
    from hybrid.kinematics import sbc_linearization

    return sbc_linearization().v


@cache
@disk_cached
def _derived_ssc_w() -> sp.Expr:
    from hybrid.kinematics import ssc_linearization

    return ssc_linearization().w


@cache
@disk_cached
def _derived_ssc_v() -> sp.Expr:
    from hybrid.kinematics import ssc_linearization

    return ssc_linearization().v


def sbc_internal_model(ctrl: SBC, d: float, env: Envelope, box: OutputBox,
                       law_w: sp.Expr | None = None, law_v: sp.Expr | None = None) -> InternalModel:
    """Internal dynamics of SB_ijC with the leader's inputs in ``env`` and outputs in ``box``.

    ``law_w`` is the follower's angular velocity in the symbols of :func:`hybrid.kinematics.sbc_linearization`
    (``s_ij, b_ij, l_ij, psi_ij, theta_i, theta_j, v_i, omega_i, d``); default: the derived law.
    """
    e_dot, v_follower, w_follower = _sbc_symbolic(to_fraction(ctrl.k1), to_fraction(ctrl.l_d), to_fraction(d),
                                                  law_w, law_v)
    (clo, chi), (slo, shi) = arc_box(ctrl.psi_d, float(box.e_psi))
    k2 = to_fraction(ctrl.k2)
    pbox = ((env.v_lo, env.v_hi), (-env.w, env.w), (-box.e_l, box.e_l), (-k2 * box.e_psi, k2 * box.e_psi),
            (clo, chi), (slo, shi))
    spec = None
    if law_w is None and law_v is None:  # the derived law: the checker re-derives it from this spec
        spec = SbcSpec(ctrl.name, ctrl.robot, ctrl.leader, to_fraction(ctrl.k1), k2, to_fraction(d),
                       to_fraction(ctrl.l_d), Fraction(ctrl.psi_d), box.e_l, box.e_psi, (env.v_lo, env.v_hi),
                       (-env.w, env.w))
    return InternalModel(ctrl.name, polynomial_system(e_dot, SBC_PARAMETERS, pbox), e_dot, SBC_PARAMETERS, pbox,
                         (v_follower, w_follower), spec=spec)


@lru_cache(maxsize=128)
@disk_cached
def _sbc_symbolic(k1: Fraction, l_d: Fraction, d: Fraction, law_w, law_v):
    """The box-independent part of :func:`sbc_internal_model`: (e', v_follower, w_follower)."""
    w_law = law_w if law_w is not None else _derived_sbc_w()
    sym = {str(s): s for s in w_law.free_symbols}
    v, w, el, b, cp, spsi = (sp.Symbol(p, real=True) for p in SBC_PARAMETERS)
    psi = sym.get("psi_ij", sp.Symbol("psi_ij", real=True))
    theta_i = sym.get("theta_i", sp.Symbol("theta_i", real=True))
    theta_j = sym.get("theta_j", sp.Symbol("theta_j", real=True))
    subs = {
        sym.get("s_ij", sp.Symbol("s_ij")): _q(k1) * el,
        sym.get("b_ij", sp.Symbol("b_ij")): b,
        sym.get("l_ij", sp.Symbol("l_ij")): _q(l_d) - el,
        sym.get("d", sp.Symbol("d")): _q(d),
        sym.get("v_i", sp.Symbol("v_i")): v,
        sym.get("omega_i", sp.Symbol("omega_i")): w,
        theta_i: E + theta_j,
    }
    def follower(law):
        out = sp.expand_trig(sp.expand(law.subs(subs)))
        return reduce_circles(out.subs({sp.sin(psi): spsi, sp.cos(psi): cp}), [(spsi, cp)])

    w_follower = follower(w_law)
    v_follower = follower(law_v if law_v is not None else _derived_sbc_v())
    e_dot = reduce_circles(sp.expand(w - w_follower), [(spsi, cp)])
    if theta_j in e_dot.free_symbols or psi in e_dot.free_symbols:
        raise ValueError("SBC internal dynamics did not reduce to (e, parameters)")
    return e_dot, v_follower, w_follower


@lru_cache(maxsize=32)
@disk_cached
def _ssc_recast(k1: Fraction, d: Fraction, law_w: sp.Expr | None) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """``(num, num_v, den)`` of the SSC laws in the recast parameters: ``w = num/den``, ``v = num_v/den``.

    Depends on the gain, ``d`` and the law only, not on the box: the domain search rebuilds the model at
    many box sizes and reuses this (the sympy expansion is most of a model's cost).
    """
    w_law = law_w if law_w is not None else _derived_ssc_w()
    sym = {str(s): s for s in w_law.free_symbols}
    get = lambda n: sym.get(n, sp.Symbol(n, real=True))
    vi, vj, _, eli, elj, cpi, spi, cpj, spj, cdt, sdt = (sp.Symbol(p, real=True) for p in SSC_PARAMETERS)
    dt = sp.Symbol("dtheta", real=True)
    subs = {
        get("s_ik"): _q(k1) * eli, get("s_jk"): _q(k1) * elj, get("d"): _q(d),
        get("v_i"): vi, get("v_j"): vj,
        get("theta_i"): E + get("theta_k"), get("theta_j"): E + get("theta_k") - dt,
    }
    num, den = sp.fraction(sp.together(w_law.subs(subs)))
    # the speed law has the same determinant up to a constant factor: den * v is a polynomial too
    num_v, den_v = sp.fraction(sp.together(_derived_ssc_v().subs(subs)))
    num_v = sp.expand(num_v * sp.cancel(den / den_v))
    trig = {sp.sin(get("psi_ik")): spi, sp.cos(get("psi_ik")): cpi, sp.sin(get("psi_jk")): spj,
            sp.cos(get("psi_jk")): cpj, sp.sin(dt): sdt, sp.cos(dt): cdt}
    pairs = [(spi, cpi), (spj, cpj), (sdt, cdt)]
    num = reduce_circles(sp.expand(sp.expand_trig(sp.expand(num))).subs(trig), pairs)
    num_v = reduce_circles(sp.expand(sp.expand_trig(sp.expand(num_v))).subs(trig), pairs)
    den = reduce_circles(sp.expand(sp.expand_trig(sp.expand(den))).subs(trig), pairs)
    if den.has(E):
        raise ValueError("SSC determinant depends on e; cannot rescale time")
    return num, num_v, den


def ssc_internal_model(ctrl: SSC, d: float, env_i: Envelope, env_j: Envelope, box: OutputBox,
                       bearings: tuple[tuple[float, float], tuple[float, float]],
                       relative_heading: tuple[float, float], law_w: sp.Expr | None = None,
                       orientation: int | None = None) -> tuple[InternalModel, Polynomial, int]:
    """Internal dynamics of S_ikS_jkC, :math:`e = \\theta_i - \\theta_k` (first leader), time-rescaled.

    The law divides by :math:`d\\sin(\\gamma_{jk} - \\gamma_{ik})`, which does not depend on :math:`e`.
    The returned system is the internal dynamics multiplied by ``orientation * den`` (``den`` that
    denominator as a polynomial in the parameters, ``orientation`` its sign on the box): a positive
    time rescaling, which preserves invariant and attracting sets. Returns ``(model, D, orientation)``
    with ``D = orientation * den``, whose positivity on the box must be certified separately.

    ``bearings`` are ``(centre, half-width)`` of the actual bearings psi_ik, psi_jk; ``relative_heading``
    the same for theta_i - theta_j (Theorem 2.2's :math:`\\delta_\\theta`).
    """
    num, num_v, den = _ssc_recast(to_fraction(ctrl.k1), to_fraction(d), law_w)
    wi = sp.Symbol("w_i", real=True)
    params = SSC_PARAMETERS
    (ci_lo, ci_hi), (si_lo, si_hi) = arc_box(*bearings[0])
    (cj_lo, cj_hi), (sj_lo, sj_hi) = arc_box(*bearings[1])
    (cd_lo, cd_hi), (sd_lo, sd_hi) = arc_box(*relative_heading)
    pbox = ((env_i.v_lo, env_i.v_hi), (env_j.v_lo, env_j.v_hi), (-env_i.w, env_i.w), (-box.e_l, box.e_l),
            (-box.e_l, box.e_l), (ci_lo, ci_hi), (si_lo, si_hi), (cj_lo, cj_hi), (sj_lo, sj_hi), (cd_lo, cd_hi),
            (sd_lo, sd_hi))
    if orientation is None:
        centre = {sp.Symbol(p, real=True): _q((lo + hi) / 2) for p, (lo, hi) in zip(params, pbox, strict=True)}
        orientation = 1 if den.subs(centre) > 0 else -1
    e_dot_scaled = sp.expand(orientation * (den * wi - num))
    D = Polynomial.from_sympy(sp.expand(orientation * den), STATES + params)
    scale = sp.expand(orientation * den)
    spec = None
    if law_w is None:  # the configured law: the checker re-derives it from the spec (side included)
        arcs = tuple((Fraction(c), Fraction(h)) for c, h in (*bearings, relative_heading))
        spec = SscSpec(ctrl.name, ctrl.robot, tuple(ctrl.leaders), to_fraction(ctrl.k1), to_fraction(d),
                       tuple(to_fraction(x) for x in ctrl.l_d), ctrl.side, box.e_l,
                       ((env_i.v_lo, env_i.v_hi), (env_j.v_lo, env_j.v_hi)), (-env_i.w, env_i.w), arcs)
    model = InternalModel(ctrl.name, polynomial_system(e_dot_scaled, params, pbox), e_dot_scaled, params, pbox,
                          (sp.expand(orientation * num_v), sp.expand(orientation * num)), scale, spec)
    return model, D, orientation


SBC_JOINT_PARAMETERS = ("v_g", "w_g", "e_lL", "b_L", "c_psiL", "s_psiL", "s_eL", "c_eL",
                        "e_l", "b", "c_psi", "s_psi")


def sbc_joint_model(ctrl: SBC, d: float, leader_ctrl: SBC, d_leader: float, grand_env: Envelope,
                    leader_box: OutputBox, leader_e_bound: float, box: OutputBox,
                    law_w: sp.Expr | None = None, law_v: sp.Expr | None = None) -> InternalModel:
    """Internal dynamics of SB_LjC when the leader L itself runs SB_gLC and sits in its goal.

    Instead of a box around the leader's inputs (an envelope), the leader's (v_L, w_L) are its own
    control law evaluated at its state: orientation error ``e_L`` in ``[-bound, bound]`` (a rational box
    around its sine and cosine), output errors in ``leader_box``, and its leader's inputs in
    ``grand_env``. This keeps the correlation between the leader's turning and its heading error that
    an envelope throws away.
    """
    e_dot, v_follower, w_follower = _joint_symbolic(
        (to_fraction(ctrl.k1), to_fraction(ctrl.l_d), to_fraction(d)),
        (to_fraction(leader_ctrl.k1), to_fraction(leader_ctrl.l_d), to_fraction(d_leader)), law_w, law_v)
    leader = sbc_internal_model(leader_ctrl, d_leader, grand_env, leader_box, law_w, law_v)
    (clo, chi), (slo, shi) = arc_box(ctrl.psi_d, float(box.e_psi))
    (cl_lo, cl_hi), (sl_lo, sl_hi) = arc_box(0.0, leader_e_bound)
    k2 = to_fraction(ctrl.k2)
    pbox = leader.box[:6] + ((sl_lo, sl_hi), (cl_lo, cl_hi), (-box.e_l, box.e_l), (-k2 * box.e_psi, k2 * box.e_psi),
                             (clo, chi), (slo, shi))
    spec = None
    if leader.spec is not None and law_w is None and law_v is None:
        spec = SbcSpec(ctrl.name, ctrl.robot, ctrl.leader, to_fraction(ctrl.k1), k2, to_fraction(d),
                       to_fraction(ctrl.l_d), Fraction(ctrl.psi_d), box.e_l, box.e_psi, None, None,
                       leader_law=LeaderSpec(leader.spec, Fraction(leader_e_bound)))
    return InternalModel(ctrl.name, polynomial_system(e_dot, SBC_JOINT_PARAMETERS, pbox), e_dot,
                         SBC_JOINT_PARAMETERS, pbox, (v_follower, w_follower), spec=spec)


@lru_cache(maxsize=64)
@disk_cached
def _joint_symbolic(follower: tuple, leader_params: tuple, law_w, law_v):
    k1, l_d, d = follower
    v_l, w_l = _sbc_symbolic(*leader_params, law_w, law_v)[1:]
    rename = {sp.Symbol(a, real=True): sp.Symbol(b, real=True) for a, b in
              zip(SBC_PARAMETERS, ("v_g", "w_g", "e_lL", "b_L", "c_psiL", "s_psiL"), strict=True)}
    s_l, c_l = sp.Symbol("s_eL", real=True), sp.Symbol("c_eL", real=True)

    def as_params(expr):
        out = sp.expand(sp.expand_trig(expr)).subs({sp.sin(E): s_l, sp.cos(E): c_l})
        return sp.expand(out.xreplace(rename))

    v_leader, w_leader = as_params(v_l), as_params(w_l)
    w_law = law_w if law_w is not None else _derived_sbc_w()
    v_law = law_v if law_v is not None else _derived_sbc_v()
    sym = {str(s): s for s in w_law.free_symbols | v_law.free_symbols}
    get = lambda n: sym.get(n, sp.Symbol(n, real=True))
    el, b, cp, spsi = (sp.Symbol(p, real=True) for p in ("e_l", "b", "c_psi", "s_psi"))
    subs = {
        get("s_ij"): _q(k1) * el, get("b_ij"): b, get("l_ij"): _q(l_d) - el,
        get("d"): _q(d), get("v_i"): v_leader, get("omega_i"): w_leader,
        get("theta_i"): E + get("theta_j"),
    }
    pairs = [(spsi, cp), (sp.Symbol("s_psiL", real=True), sp.Symbol("c_psiL", real=True)), (s_l, c_l)]

    def follower(law):
        out = sp.expand_trig(sp.expand(law.subs(subs)))
        return reduce_circles(out.subs({sp.sin(get("psi_ij")): spsi, sp.cos(get("psi_ij")): cp}), pairs)

    w_follower, v_follower = follower(w_law), follower(v_law)
    e_dot = reduce_circles(sp.expand(w_leader - w_follower), pairs)
    return e_dot, v_follower, w_follower
