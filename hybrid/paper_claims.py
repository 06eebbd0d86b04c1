"""The paper's claims table: every numbered formula and theorem of the paper, checked against the derivation.

Each printed formula is transcribed ONCE, in :data:`hybrid.paper.PAPER` (a frozen
:class:`~hybrid.paper.PrintedFormulas`), and
every check compares it with what :mod:`hybrid.kinematics` / :mod:`hybrid.derivation` derive. Tests
pass a mutated copy (``dataclasses.replace(PAPER, eq2=...)``) to :func:`build_claims` and must see the
corresponding claim refuted. Evidence is a residual in normal form (text ``"0"`` when it vanishes
identically) or a numeric witness evaluated at the config's robots, gains and ``d``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
import sympy as sp

from .derivation import FormationDerivation, exact_angle, sbc_internal_dynamics, ssc_internal_dynamics
from .formation import Formation, ssc_point
from .kinds import kind_of, of_kind
from .kinematics import (
    UNICYCLE,
    EdgeGeometry,
    ObstacleDistance,
    Unicycle,
    edge_symbols,
    identity_residual,
    numeric_residual,
    real,
    sbc_linearization,
    sdoc_linearization,
    ssc_linearization,
)
from .paper import PAPER, P, PaperSymbols, PrintedFormulas

__all__ = ["PaperClaim", "PrintedFormulas", "PAPER", "PaperSymbols", "P", "build_claims", "VERDICTS",
           "convention_residuals"]

VERDICTS = ("confirmed", "refuted", "conditional")


@dataclass(frozen=True)
class PaperClaim:
    """One row of the paper's claims table (a verdict on a printed formula; not a certificate claim)."""

    id: str
    statement: str
    verdict: str
    condition_or_counterexample: str
    evidence: str

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.verdict!r}")

    def as_dict(self) -> dict[str, str]:
        return {"id": self.id, "statement": self.statement, "verdict": self.verdict,
                "condition_or_counterexample": self.condition_or_counterexample, "evidence": self.evidence}


_ij, _ik, _jk = P.ij, P.ik, P.jk
_l, _psi, _thi, _thj, _vi, _wi, _vj, _wj, _d = (_ij.l, _ij.psi, _ij.theta_i, _ij.theta_j, _ij.v_i, _ij.w_i,
                                               _ij.v_j, _ij.w_j, _ij.d)


# ------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------
@cache
def _model(eq1: tuple) -> Unicycle:
    """The kinematic model the derivations use: the printed (1) (shared object when unchanged)."""
    if eq1 == PAPER.eq1:
        return UNICYCLE
    return Unicycle(lambda v, w, th: tuple(e.subs({P.v: v, P.w: w, P.theta: th}, simultaneous=True) for e in eq1))


def _txt(expr) -> str:
    text = sp.sstr(expr)
    return text if len(text) <= 300 else text[:297] + "..."


def _res_txt(res) -> str:
    return "residual (normal form mod sin^2+cos^2=1) = " + ", ".join(_txt(r.normal) for r in res)


def _sbc_defs(printed: PrintedFormulas) -> dict:
    gamma, s, b = printed.eq4
    return {P.gamma_ij: gamma, P.s_ij: s, P.b_ij: b}


def _ssc_defs() -> dict:
    return {P.gamma_ik: _ik.gamma, P.gamma_jk: _jk.gamma}


def _sdoc_defs(printed: PrintedFormulas) -> dict:
    return {P.gamma_ij: printed.eq4[0], P.gamma_0j: printed.eq9[0]}


def _robot_ds(f: Formation, kind: str) -> list[float]:
    """The offsets ``d`` of the robots that have a controller of ``kind``."""
    return sorted({f.robot(c.robot).d for c in of_kind(f.controllers, kind)})


def _numeric_at_config(residuals, ds: list[float], extra_fixed: dict | None = None) -> str:
    """Numeric witness of a residual at each of the config's ``d`` values (mpmath, 40 digits)."""
    parts = []
    for dval in ds or [0.1]:
        worst = 0.0
        for r in residuals:
            val, _ = numeric_residual(r.raw, samples=6, fixed={_d: dval, **(extra_fixed or {})})
            worst = max(worst, val)
        parts.append(f"max |residual| at d = {dval:g} over random states: {worst:.1e}")
    return "; ".join(parts)


def _witness(residuals, ds) -> tuple[str, dict]:
    for dval in ds or [0.1]:
        for r in residuals:
            val, where = numeric_residual(r.raw, samples=6, fixed={_d: dval})
            if val > 1e-20:
                point = ", ".join(f"{k}={v:.4g}" for k, v in sorted(where.items()))
                return f"|residual| = {val:.4g} at {point}", where
    return "", {}


# ------------------------------------------------------------------------------------------------
# the individual claims
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Residual:
    """``printed - derived``: ``raw`` as built, ``normal`` its exact normal form (0 iff an identity)."""

    raw: sp.Expr
    normal: sp.Expr

    def subs(self, values) -> Residual:
        return Residual(self.raw.subs(values), sp.expand(self.normal.subs(values)))


def _R(diff: sp.Expr) -> Residual:
    return Residual(sp.sympify(diff), identity_residual(diff))


@cache
def _generic_checks(printed: PrintedFormulas) -> dict[str, tuple]:
    """Symbolic residuals that do not depend on the config (cached per printed formula set)."""
    model = _model(printed.eq1)
    out: dict[str, tuple] = {}
    xd, yd, thd = printed.eq1
    out["eq1"] = (_R(xd * sp.sin(P.theta) - yd * sp.cos(P.theta)),
                  _R(xd**2 + yd**2 - P.v**2), _R(thd - P.w))

    sbc = sbc_linearization(model=model)
    defs = _sbc_defs(printed)
    printed_v, printed_w = printed.eq2.subs(defs), printed.eq3.subs(defs)
    s_sym, b_sym = sbc.targets
    derived_v = sbc.v.subs({s_sym: printed.eq4[1], b_sym: printed.eq4[2]})
    derived_w = sbc.w.subs({s_sym: printed.eq4[1], b_sym: printed.eq4[2]})
    out["eq2-3"] = (_R(printed_v - derived_v), _R(printed_w - derived_w))

    edge = EdgeGeometry(edge_symbols("i", "j"), model=model).derive()
    closed = {_vj: printed_v, _wj: printed_w}
    l_cl, psi_cl = edge.l_dot.xreplace(closed), edge.psi_dot.xreplace(closed)
    out["eq5-exact"] = (_R(l_cl - printed.eq5[0]), _R(psi_cl - printed.eq5[1]))
    # (5) as a linearisation: Jacobians in (l, psi) at the output equilibrium l = l^d, psi = psi^d
    at_eq = {_l: P.l_d, _psi: P.psi_d}
    lin = []
    for rate, printed_rate in ((l_cl, printed.eq5[0]), (psi_cl, printed.eq5[1])):
        for x in (_l, _psi):
            lin.append(_R((sp.diff(rate, x) - sp.diff(printed_rate, x)).subs(at_eq)))
        lin.append(_R((rate - printed_rate).subs(at_eq)))
    out["eq5"] = tuple(lin)
    out["eq4-rates"] = (sp.diff(printed.eq4[1], _l), sp.diff(printed.eq4[2], _psi))

    ssc = ssc_linearization(model=model)
    sdefs = _ssc_defs()
    p6, p7 = printed.eq6.subs(sdefs), printed.eq7.subs(sdefs)
    out["eq6-7"] = (_R(p6 - ssc.v), _R(p7 - ssc.w))
    ea = EdgeGeometry(edge_symbols("i", "k"), model=model).derive()
    eb = EdgeGeometry(edge_symbols("j", "k"), model=model).derive()
    ssc_targets = {ssc.targets[0]: P.k1 * (P.l_ik_d - _ik.l), ssc.targets[1]: P.k1 * (P.l_jk_d - _jk.l)}
    p6c, p7c = p6.subs(ssc_targets), p7.subs(ssc_targets)
    closed = {_ik.v_j: p6c, _ik.w_j: p7c}
    out["eq8"] = (_R(ea.l_dot.xreplace(closed) - printed.eq8[0]),
                  _R(eb.l_dot.xreplace(closed) - printed.eq8[1]))
    out["ssc-det"] = (_R(ssc.determinant - _d * sp.sin(P.gamma_jk - P.gamma_ik).subs(sdefs)),)
    # collinearity: the cross product of the directions of l_ik and l_jk
    cross = sp.sin(_jk.theta_i + _jk.psi - _ik.theta_i - _ik.psi)
    out["ssc-collinear"] = (_R(ssc.determinant - _d * cross),)

    dist = ObstacleDistance(edge_symbols("i", "j"), model=model).derive()
    sdefs2 = _sdoc_defs(printed)
    out["eq9"] = (_R(printed.eq9[1].subs(sdefs2) - edge.l_dot),
                  _R(printed.eq9[2].subs(sdefs2).subs(P.theta_0, dist.theta_0) - dist.delta_dot),
                  _R(printed.eq9[3] - model(_vj, _wj, _thj)[2]))
    sdoc = sdoc_linearization(model=model)
    p10, p11 = printed.eq10.subs(sdefs2), printed.eq11.subs(sdefs2)
    out["eq10-11"] = (_R(p10 - sdoc.v), _R(p11 - sdoc.w))
    s_t = {sdoc.targets[0]: printed.eq4[1], sdoc.targets[1]: P.k0 * (P.delta_0 - dist.delta)}
    closed = {_vj: p10.subs(s_t), _wj: p11.subs(s_t)}
    out["eq12"] = (_R(edge.l_dot.xreplace(closed) - printed.eq12[0]),
                   _R(dist.delta_dot.xreplace(closed) - printed.eq12[1].subs(P.delta, dist.delta)))
    out["sdoc-det"] = sdoc.determinant
    # the l vector direction u(theta_i + psi) against the outward normal (sin th0, -cos th0)
    normal_cross = sp.cos(_thi + _psi) * (-sp.cos(dist.theta_0)) - sp.sin(_thi + _psi) * sp.sin(dist.theta_0)
    out["sdoc-collinear"] = (_R(sdoc.determinant - _d * normal_cross),)

    # (13): derivative of e_theta = theta_i - theta_j along (1)
    out["eq13"] = (_R(model(_vi, _wi, _thi)[2] - model(_vj, _wj, _thj)[2] - printed.eq13),)
    return out


def _verdict(residuals) -> str:
    return "confirmed" if all(r.normal == 0 for r in residuals) else "refuted"


def _identity_claim(cid, statement, residuals, ds, ok_text, fail_text) -> PaperClaim:
    verdict = _verdict(residuals)
    if verdict == "confirmed":
        ev = _res_txt(residuals) + "; " + _numeric_at_config(residuals, ds)
        return PaperClaim(cid, statement, verdict, ok_text, ev)
    witness, _ = _witness(residuals, ds)
    return PaperClaim(cid, statement, verdict, fail_text + (f"; counterexample: {witness}" if witness else ""),
                 _res_txt(residuals))


def build_claims(formation: Formation, printed: PrintedFormulas = PAPER) -> list[PaperClaim]:
    """Evaluate every claim of the paper for ``formation`` against the (possibly mutated) ``printed``."""
    g = _generic_checks(printed)
    sbc_ds = _robot_ds(formation, "SBC") or [r.d for r in formation.robots[:1]]
    ssc_ds = _robot_ds(formation, "SSC") or sbc_ds
    sdoc_ds = _robot_ds(formation, "SDoC") or sbc_ds
    claims: list[PaperClaim] = []
    claims.append(_identity_claim(
        "eq1", "(1) unicycle kinematics: x' = v cos th, y' = v sin th, th' = w", g["eq1"], sbc_ds,
        "nonholonomic (no sideways slip), speed |v|, turn rate w: the model every derivation here uses",
        "the printed model is not a unicycle"))
    claims.append(_identity_claim(
        "eq2-3", "(2)-(3) SBC control law = I/O linearisation of (l, psi) along (1)", g["eq2-3"], sbc_ds,
        "exact where det = d/l != 0 (d != 0, l > 0)", "printed law differs from the derived one"))
    claims.append(_eq4_claim(formation, printed, g))
    claims.append(_identity_claim(
        "eq5", "(5) the linearised SBC closed loop is l' = k1(l^d - l), psi' = k2(psi^d - psi)", g["eq5"],
        sbc_ds, "Jacobian of the true closed loop at l = l^d, psi = psi^d equals that of (5)",
        "the closed loop of (2)-(4) does not linearise to (5)"))
    claims.append(_identity_claim(
        "eq5-exact", "(5) holds exactly (not only linearised) under (2)-(4)", g["eq5-exact"], sbc_ds,
        "identity for every state with l > 0, d != 0: the output loop is exactly linear",
        "the closed loop of (2)-(4) is not (5)"))
    claims.append(_identity_claim(
        "eq6-7", "(6)-(7) SSC control law = I/O linearisation of (l_ik, l_jk)", g["eq6-7"], ssc_ds,
        "exact where sin(gamma_jk - gamma_ik) != 0", "printed law differs from the derived one"))
    claims.append(_identity_claim(
        "eq8", "(8) SSC closed loop l_ik' = k1(l_ik^d - l_ik), l_jk' = k1(l_jk^d - l_jk)", g["eq8"], ssc_ds,
        "exact (not only linearised) where sin(gamma_jk - gamma_ik) != 0", "the closed loop of (6)-(7) is not (8)"))
    claims.append(_identity_claim(
        "eq9", "(9) SDoC output kinematics l' and delta' (gamma_0j = th_0 - th_j)", g["eq9"], sdoc_ds,
        "delta' = n . dP_j/dt at the nearest point, any smooth convex obstacle (n = (sin th0, -cos th0))",
        "the printed kinematics differ from the derived ones"))
    claims.append(_identity_claim(
        "eq10-11", "(10)-(11) SDoC control law = I/O linearisation of (l, delta)", g["eq10-11"], sdoc_ds,
        "exact where d cos(gamma_0j - gamma_ij) != 0", "printed law differs from the derived one"))
    claims.append(_identity_claim(
        "eq12", "(12) SDoC closed loop l' = k1(l^d - l), delta' = k0(delta_0 - delta)", g["eq12"], sdoc_ds,
        "exact where d cos(gamma_0j - gamma_ij) != 0", "the closed loop of (10)-(11) is not (12)"))
    claims.append(_sdoc_singular_claim(printed, g, sdoc_ds))
    claims.append(_ssc_singular_claim(g, ssc_ds))
    claims.append(_identity_claim(
        "eq13", "(13) e_theta' = w_i - w_k", g["eq13"], sbc_ds, "definition e_theta = th_i - th_k along (1)",
        "the derivative of th_i - th_k along (1) is not (13)"))
    claims.append(_eq14_claim(formation, printed))
    claims.extend(_mode_claims(formation, printed))
    claims.append(_eq19_claim(formation, printed))
    claims.append(_thm21_claim(formation, printed))
    claims.append(_thm22_claim(formation, printed))
    return claims


def _eq4_claim(f: Formation, printed: PrintedFormulas, g) -> PaperClaim:
    bad, rates = [], []
    for c in f.controllers:
        for out in kind_of(c).paper_output_rates(c):
            lam = float(g["eq4-rates"][out.rate].subs(out.gain, out.value))
            rates.append(f"{c.name}: {out.error}' = {lam:+g} {out.error}")
            if lam >= 0:
                bad.append(f"{c.name}: {out.derivative} = {lam:g} >= 0 with {out.gain_name} = {out.value:g}")
    statement = "(4) gamma = th_i + psi - th_j, s = k1(l^d - l), b = k2(psi^d - psi), k1, k2 > 0 make outputs converge"
    if bad:
        return PaperClaim("eq4", statement, "refuted", "output error grows: " + "; ".join(bad), "; ".join(rates))
    return PaperClaim("eq4", statement, "confirmed",
                 "each output error decays as exp(-k t) for the config's gains (k0, k1, k2 > 0)",
                 "; ".join(rates) or "no controller with outputs in this config")


def _sdoc_singular_claim(printed: PrintedFormulas, g, ds) -> PaperClaim:
    det = g["sdoc-det"]
    s = edge_symbols("i", "j")
    th0 = real("theta_0")
    statement = ("SDoC undefined iff d = 0 or gamma_0j - gamma_ij = +-k pi/2 (delta and l_ij collinear)")
    offenders, witness = [], ""
    dval = ds[0]
    for k in range(0, 4):
        angle = printed.sdoc_singular.subs(P.k_int, k)
        # gamma_0j - gamma_ij = th0 - th_i - psi ; choose th_i = psi = 0
        value = det.subs({th0: angle, s.theta_i: 0, s.psi: 0, s.theta_j: 0, s.d: dval})
        value = sp.nsimplify(value)
        if value != 0:
            offenders.append(k)
            if not witness:
                witness = (f"k = {k}: gamma_0j - gamma_ij = {sp.sstr(angle)} gives det = {sp.sstr(value)} "
                           f"(d = {dval:g}) != 0, the controller is defined there")
    collinear = g["sdoc-collinear"]
    ev = (f"det = {_txt(det)} (derived); det - d*(u(th_i+psi) x n) {_res_txt(collinear)}; "
          "cos vanishes exactly at odd multiples of pi/2")
    if offenders:
        return PaperClaim("sdoc-singular", statement, "refuted",
                     f"corrected: undefined iff d = 0 or gamma_0j - gamma_ij = (2k+1) pi/2; {witness}", ev)
    return PaperClaim("sdoc-singular", statement, "confirmed", "singular set matches the derived determinant", ev)


def _ssc_singular_claim(g, ds) -> PaperClaim:
    res = g["ssc-det"] + g["ssc-collinear"]
    statement = "SSC undefined when the robots are collinear (det = d sin(gamma_jk - gamma_ik) = 0)"
    verdict = _verdict(res)
    cond = ("det = d sin(gamma_jk - gamma_ik) = d * (u(th_i+psi_ik) x u(th_j+psi_jk)): singular iff d = 0 or "
            "the leaders' centres C_i, C_j and the follower's point P_k are collinear")
    return PaperClaim("ssc-singular", statement, verdict,
                 cond if verdict == "confirmed" else "derived determinant differs", _res_txt(res)
                 + f"; at d = {ds[0]:g}, gamma_jk - gamma_ik = pi: det = d sin(pi) = "
                 + f"{sp.nsimplify(ds[0]) * sp.sin(sp.pi)}")


def _eq14_claim(f: Formation, printed: PrintedFormulas) -> PaperClaim:
    model = _model(printed.eq1)
    law = sbc_linearization(model=model)
    internal = sbc_internal_dynamics(model, law)
    # the printed nominal part against the derived e_theta' : eta = e' - nominal
    nominal = printed.eq14_nominal
    eta = sp.expand(internal.e_theta_dot - nominal.subs(P.e_theta, internal.e_theta))
    lin = sp.diff(nominal, P.e_theta).subs(P.e_theta, 0)
    statement = "(14) e_theta' = -(v_i/d) sin e_theta + eta, eta a non-vanishing perturbation; nominal LES"
    a = f.assumptions
    d = f.robots[1].d if len(f.robots) > 1 else f.robots[0].d
    lam = float(lin.subs({_vi: a.V_min, _d: d}))
    # eta must not contain the nominal part: at zero outputs and w_i = 0 it must vanish identically
    s_sym, b_sym = law.targets
    residual = identity_residual(eta.subs({s_sym: 0, b_sym: 0, _wi: 0}))
    eta_txt = ("eta = w_i (1 - (l/d) cos(e_theta + psi)) - (s sin gamma + l cos gamma b)/d "
               f"[derived: {_txt(sp.simplify(internal.eta))}]")
    if residual != 0 or lam >= 0:
        why = []
        if residual != 0:
            why.append(f"eta(s = b = w_i = 0) = {_txt(residual)} != 0: the printed nominal part is not the "
                       "unperturbed e_theta'")
        if lam >= 0:
            why.append(f"nominal linearisation d/de(-v_i/d sin e) at 0 = {lam:g} >= 0 at v_i = V_min = {a.V_min:g}")
        return PaperClaim("eq14", statement, "refuted", "; ".join(why), eta_txt)
    vanish = "; ".join(", ".join(f"{k} = {v}" for k, v in sol) for sol in internal.vanishing)
    return PaperClaim("eq14", statement, "conditional",
                 f"eta vanishes identically in e_theta only if {vanish} (w_i = 0 and output errors zero), so it is a "
                 f"non-vanishing perturbation; nominal -(v_i/d) sin e is LES only for v_i > 0 (here rate {lam:g} "
                 f"at V_min = {a.V_min:g}, d = {d:g})", eta_txt)


# ------------------------------------------------------------------------------------------------
# per-mode closed loops (15)-(17)
# ------------------------------------------------------------------------------------------------
def _paper_mode_id(f: Formation, mode) -> str | None:
    """``eq15``/``eq16``/``eq17`` when the mode is the paper's q1/q2/q3 structure (3 robots)."""
    if len(f.robots) != 3:
        return None
    r1, r2, r3 = (r.name for r in f.robots)
    if f.reference.robot != r1:
        return None
    c2, c3 = f.controller(mode.controller_of(r2)), f.controller(mode.controller_of(r3))
    structure = ((c2.kind, tuple(c2.leaders)), (c3.kind, tuple(c3.leaders)))
    paper_modes = {  # the controllers of R2 and R3 in the paper's q1, q2, q3
        (("SBC", (r1,)), ("SBC", (r1,))): "eq15",
        (("SBC", (r1,)), ("SBC", (r2,))): "eq16",
        (("SBC", (r1,)), ("SSC", (r1, r2))): "eq17",
    }
    return paper_modes.get(structure)


def _follower_check(f: Formation, ctrl, printed: PrintedFormulas, g) -> tuple[bool, str]:
    """The printed closed loop of one controller instance, with the config's numbers."""
    d = f.robot(ctrl.robot).d
    printed_loop = kind_of(ctrl).paper_closed_loop(ctrl)
    res = [r.subs(dict(printed_loop.values)) for r in g[printed_loop.check]]
    kind = printed_loop.equation
    worst = 0.0
    for r in res:
        val, _ = numeric_residual(r.raw, samples=4, fixed={_d: d})
        worst = max(worst, val)
    ok = all(r.normal == 0 for r in res) and worst < 1e-25
    return ok, f"{ctrl.robot} by {ctrl.name} {kind}: max |residual| {worst:.1e}"


def _mode_claims(f: Formation, printed: PrintedFormulas) -> list[PaperClaim]:
    g = _generic_checks(printed)
    out = []
    deriv = FormationDerivation(f, _model(printed.eq1))
    for mode in f.modes:
        loop = deriv.derive(mode.name)
        cid = _paper_mode_id(f, mode) or f"mode:{mode.name}"
        parts, ok, unsupported, failing = [], True, [], []
        for robot, cname in mode.assignment:
            ctrl = f.controller(cname)
            if kind_of(ctrl).paper_closed_loop(ctrl) is None:
                unsupported.append(f"{robot} under {cname} ({ctrl.kind}: no closed loop in the paper)")
                continue
            good, text = _follower_check(f, ctrl, printed, g)
            ok &= good
            parts.append(text)
            if not good:
                failing.append(text)
        structure = " & ".join(f"{c}" for _, c in mode.assignment)
        statement = (f"mode {mode.name} ({structure}): outputs obey l' = k1(l^d - l), psi' = k2(psi^d - psi) "
                     "[SBC], l' = k1(l^d - l) [SSC], delta' = k0(delta_0 - delta) [SDoC]; th' = w")
        ev = "; ".join(parts) + (f"; derived closed loop has {len(loop.states)} states "
                                 f"{', '.join(map(str, loop.states))}")
        if not ok:
            out.append(PaperClaim(cid, statement, "refuted", "the printed closed loop does not hold for "
                             + ", ".join(failing), ev))
        elif unsupported:
            out.append(PaperClaim(cid, statement, "conditional", "holds for the formation-controlled robots; "
                             + "; ".join(unsupported), ev))
        else:
            out.append(PaperClaim(cid, statement, "confirmed",
                             "exact for every state where each controller is defined (cascade over "
                             f"{' -> '.join(loop.order)})", ev))
    return out


# ------------------------------------------------------------------------------------------------
# (19)
# ------------------------------------------------------------------------------------------------
def _eq19_roles(f: Formation):
    """(ref, a, b, SB_ref_a, SB_ref_b, l_ab^d) as in Section 3 (R1, R2, R3), or None."""
    ref = f.reference.robot
    sbcs = of_kind(f.controllers, "SBC")
    for c_b in of_kind(f.controllers, "SSC"):
        if c_b.leaders[0] != ref:
            continue
        a, b = c_b.leaders[1], c_b.robot
        sb_a = next((c for c in sbcs if c.robot == a and c.leader == ref), None)
        sb_b = next((c for c in sbcs if c.robot == b and c.leader == ref), None)
        if sb_a is not None and sb_b is not None:
            return ref, a, b, sb_a, sb_b, c_b.l_d[1]
    return None


def _eq19_residual(printed: PrintedFormulas, l12, l13, l23, psi12, d2, sign=1):
    """``l23 - l23^d`` at the SB13C goal (all headings equal) with psi13^d from (19) or its mirror."""
    formula = printed.eq19
    if sign < 0:  # the mirror solution psi12^d - acos(...)
        formula = 2 * P.psi12d - formula
    psi13 = formula.subs({P.l12d: l12, P.l13d: l13, P.l23d: l23, P.psi12d: psi12})
    p2 = sp.Matrix([l12 * sp.cos(psi12), l12 * sp.sin(psi12)])
    c2 = p2 - sp.Matrix([d2, 0])  # R2's centre sits d behind its controlled point (heading 0)
    p3 = sp.Matrix([l13 * sp.cos(psi13), l13 * sp.sin(psi13)])
    return sp.sqrt((p3 - c2).dot(p3 - c2)) - l23


def _eq19_claim(f: Formation, printed: PrintedFormulas) -> PaperClaim:
    statement = "(19) psi13^d = acos((l12^2 + l13^2 - l23^2)/(2 l12 l13)) + psi12^d makes l23 -> l23^d under SB13C"
    roles = _eq19_roles(f)
    dsym = sp.Symbol("d", positive=True)
    if roles is None:
        ref, a, b, l12, l13, l23, psi12, d2 = "R1", "R2", "R3", 1, 1, 1, sp.pi / 2, 0.1
        note = "config has no SB(ref->a), SB(ref->b), S(ref,a)S(b) triple: evaluated at the paper's numbers; "
    else:
        ref, a, b, sb_a, sb_b, l23 = roles
        l12, l13, psi12, d2 = sb_a.l_d, sb_b.l_d, exact_angle(sb_a.psi_d), f.robot(a).d
        note = ""
    config_psi = f" (config: {math.degrees(sb_b.psi_d):.4f} deg)" if roles is not None else ""
    ex = sp.nsimplify
    generic = _eq19_residual(printed, ex(l12), ex(l13), ex(l23), psi12, dsym)
    at_zero = sp.simplify(generic.subs(dsym, 0))
    mirror_zero = sp.simplify(_eq19_residual(printed, ex(l12), ex(l13), ex(l23), psi12, dsym, -1).subs(dsym, 0))
    at_d = float(generic.subs(dsym, ex(d2)))
    psi13_formula = float(printed.eq19.subs({P.l12d: l12, P.l13d: l13, P.l23d: l23, P.psi12d: psi12}))
    # the bearing that does give l23 = l23^d with R2's centre d behind its point
    c2 = np.array([l12 * math.cos(float(psi12)) - d2, l12 * math.sin(float(psi12))])
    fn = lambda p: math.hypot(l13 * math.cos(p) - c2[0], l13 * math.sin(p) - c2[1]) - l23  # noqa: E731
    grid = np.linspace(psi13_formula - 0.6, psi13_formula + 0.6, 2401)
    vals = np.array([fn(p) for p in grid])
    roots = [grid[i] for i in range(len(grid) - 1) if vals[i] == 0 or vals[i] * vals[i + 1] < 0]
    correct = f"{math.degrees(roots[0]):.4f} deg" if roots else "none near the formula"
    ev = (f"{note}l23 - l23^d at the SB{ref[-1]}{b[-1]}C goal: {sp.sstr(at_zero)} for d = 0 (law of cosines), "
          f"{at_d:.6g} for d = {d2:g}; mirror psi12^d - acos(...) at d = 0: {sp.sstr(mirror_zero)}; "
          f"formula gives psi13^d = {math.degrees(psi13_formula):.4f} deg{config_psi}, the bearing that closes "
          f"l23 = {l23:g} "
          f"with d = {d2:g} is {correct}")
    if at_zero != 0:
        return PaperClaim("eq19", statement, "refuted", f"residual {sp.sstr(at_zero)} != 0 even for d = 0", ev)
    return PaperClaim("eq19", statement, "conditional",
                 f"holds only if d = 0 (l{a[-1]}{b[-1]} is measured from {a}'s centre, d behind its controlled "
                 "point); the mirror solution psi12^d - acos(...) is equally valid", ev)


# ------------------------------------------------------------------------------------------------
# Theorems 2.1 and 2.2
# ------------------------------------------------------------------------------------------------
def _thm21_claim(f: Formation, printed: PrintedFormulas) -> PaperClaim:
    a = f.assumptions
    statement = ("Thm 2.1: v_i > V_min > 0, |w_i| < W_max, |e_theta(t0)| < c1 pi => SBC outputs -> 0 exponentially, "
                 "(5) stable")
    model = _model(printed.eq1)
    internal = sbc_internal_dynamics(model, sbc_linearization(model=model))
    parts, fails = [], []
    e = internal.e_theta
    for c in of_kind(f.controllers, "SBC"):
        d = f.robot(c.robot).d
        eta_conv = internal.eta_converged.subs({_l: c.l_d, _psi: c.psi_d, _d: d, _wi: a.W_max})
        # a (mutated) model that is not rotation invariant leaves absolute headings: evaluate at 0
        eta_conv = eta_conv.subs({x: 0 for x in eta_conv.free_symbols - {e}})
        fn = sp.lambdify(e, eta_conv, "numpy")
        grid = np.linspace(-math.pi, math.pi, 2001)
        observed = float(np.max(np.abs(fn(grid))))
        bound = a.W_max * (1 + c.l_d / d)
        rho = a.W_max * (d + c.l_d) / a.V_min
        if c.leader != f.reference.robot:
            parts.append(f"{c.name}: leader {c.leader} is not the reference, its (v, w) are assumed to obey "
                         "the reference's bounds")
        if rho < 1:
            ult = math.degrees(math.asin(rho))
            # (V_min/d) sin|e| >= W_max (1 + l/d) holds on asin(rho) <= |e| <= pi - asin(rho); the initial
            # set |e| < c1 pi must end inside it for the ultimate-boundedness argument
            inside = a.c1 * 180 <= 180 - ult
            parts.append(f"{c.name}: max|eta| at converged outputs = {observed:.4g} "
                         f"(bound W_max(1+l/d) = {bound:.4g}); dominated by (V_min/d) sin|e| for "
                         f"{ult:.3f} deg <= |e| <= {180 - ult:.3f} deg (asin(W_max(d+l^d)/V_min) = {ult:.3f} deg)"
                         + ("" if inside else f"; c1*180 = {a.c1 * 180:g} deg lies outside"))
            if not inside:
                fails.append(c.name)
        else:
            parts.append(f"{c.name}: W_max(d+l^d)/V_min = {rho:.3g} >= 1: the perturbation bound is never dominated")
            fails.append(c.name)
    cond = ("outputs converge exponentially exactly (rates k1, k2, no linearisation); e_theta is only ultimately "
            "bounded when w_i != 0 (eta != 0 at converged outputs); needs v_i > 0 for the nominal LES and "
            "W_max (d + l^d) < V_min, ultimate bound |e_theta| <= asin(W_max (d + l^d)/V_min)")
    if fails:
        cond += "; NOT met at the config's V_min/W_max for " + ", ".join(fails)
    if a.V_min <= 0:
        return PaperClaim("thm2.1", statement, "refuted", "V_min <= 0: the nominal part is not exponentially stable",
                     "; ".join(parts))
    return PaperClaim("thm2.1", statement, "conditional", cond,
                 "; ".join(parts) or "no SBC in this config (condition stated generically)")


def _thm22_claim(f: Formation, printed: PrintedFormulas) -> PaperClaim:
    a = f.assumptions
    statement = ("Thm 2.2: with |v_i - v_j| < eps1, |th_i - th_j| < eps2 and the bounds of Thm 2.1, SSC outputs "
                 "-> 0 exponentially, (8) stable")
    model = _model(printed.eq1)
    internal = ssc_internal_dynamics(model, ssc_linearization(model=model))
    vanish = "; ".join(", ".join(f"{k} = {v}" for k, v in sol) for sol in internal.vanishing)
    parts = []
    e = internal.e_theta
    for c in of_kind(f.controllers, "SSC"):
        mode = next((m.name for m in f.modes if c.name in dict(m.assignment).values()), f.desired_mode)
        shape = f.desired_shape(mode)
        if not all(ld in shape for ld in c.leaders):
            continue
        d = f.robot(c.robot).d
        ci, cj = shape[c.leaders[0]], shape[c.leaders[1]]
        pk = ssc_point(ci, cj, c.l_d, c.side)
        psi_ik = math.atan2(pk[1] - ci[1], pk[0] - ci[0])
        psi_jk = math.atan2(pk[1] - cj[1], pk[0] - cj[0])
        worst = 0.0
        for sv in (-1, 1):
            for st in (-1, 1):
                for sw in (-1, 0, 1):
                    val = internal.eta_converged.subs({
                        _ik.psi: psi_ik, _jk.psi: psi_jk, _ik.d: d, _ik.v_i: a.V_min,
                        _jk.v_i: a.V_min + sv * a.eps1, _ik.theta_i: 0, _jk.theta_i: st * a.eps2,
                        _ik.w_i: sw * a.W_max, e: 0})
                    val = val.subs({x: 0 for x in val.free_symbols})
                    worst = max(worst, abs(float(val)))
        rho = worst * d / a.V_min
        ult = f"{math.degrees(math.asin(rho)):.3f} deg" if rho < 1 else "none (not dominated)"
        parts.append(f"{c.name}: max|eta| at converged outputs, e_theta = 0, |dv| = eps1 = {a.eps1:g}, "
                     f"|dth| = eps2 = {math.degrees(a.eps2):g} deg, |w_i| <= W_max: {worst:.4g}; ultimate bound "
                     f"asin(max|eta| d/V_min) = {ult}")
    if vanish:
        cond = (f"outputs converge exponentially exactly; eta = 0 at converged outputs if {vanish} (derived, "
                "residual 0), so eps1, eps2 > 0 or w_i != 0 leave a non-vanishing perturbation: e_theta only "
                "ultimately bounded")
    else:
        cond = ("eta does not vanish at converged outputs even for v_i = v_j, th_i = th_j, w_i = 0: the "
                "derivation gives no nominal system for Theorem 2.2")
    return PaperClaim("thm2.2", statement, "conditional", cond, "; ".join(parts) or "no SSC in this config")



# ------------------------------------------------------------------------------------------------
# conventions: the printed formulas in raw coordinates, for any measurement convention
# ------------------------------------------------------------------------------------------------
def convention_residuals(convention, printed: PrintedFormulas = PAPER, samples: int = 8,
                         seed: int = 0) -> dict[str, float]:
    """Largest residuals of the printed closed loops (5) and (8) under ``convention``, in raw poses.

    Separations and bearings are computed from raw poses ``(x, y, theta)`` as the convention says,
    the printed control law (2)-(3) / (6)-(7) with (4) is applied, and the exact rates of the measured
    ``l, psi`` along (1) are compared with the printed (5) / (8) (double precision). Returns
    ``{"sbc": .., "ssc": ..}``: about ``1e-14`` means the printed formulas hold, order one that they fail.
    """
    import random

    model = _model(printed.eq1)
    rng = random.Random(seed)
    out = {}

    def fn(args, expr):
        return sp.lambdify(args, expr, "math")

    # SBC: leader i, follower j
    raw, _ = EdgeGeometry(edge_symbols("i", "j"), convention, model).raw_outputs()
    coords = [real("x_i"), real("y_i"), _thi, real("x_j"), real("y_j"), _thj]
    defs = _sbc_defs(printed)
    consts = {P.k1: 0.7, P.k2: 1.3, P.l_d: 1.1, P.psi_d: 2.0, _d: 0.15}
    law = [e.subs(defs).subs(consts) for e in (printed.eq2, printed.eq3)]
    targets = [e.subs(consts) for e in printed.eq5[:2]]
    geo_f = fn(coords, [raw["l"].subs(consts), raw["psi"].subs(consts)])
    law_f = fn([*coords, _vi, _wi, _l, _psi], law)
    rate_f = fn([*coords, _vi, _wi, _vj, _wj], [raw["l_dot"].subs(consts), raw["psi_dot"].subs(consts)])
    target_f = fn([_l, _psi], targets)
    worst = 0.0
    for _ in range(samples):
        pose = [rng.uniform(-1.5, 1.5) for _ in coords]
        vi, wi = rng.uniform(0.2, 1.0), rng.uniform(-0.5, 0.5)
        lv, pv = geo_f(*pose)
        vj, wj = law_f(*pose, vi, wi, lv, pv)
        rates = rate_f(*pose, vi, wi, vj, wj)
        goal = target_f(lv, pv)
        worst = max(worst, *(abs(a - b) for a, b in zip(rates, goal, strict=True)))
    out["sbc"] = worst
    # SSC: leaders i, j, follower k
    raw_a, _ = EdgeGeometry(edge_symbols("i", "k"), convention, model).raw_outputs()
    raw_b, _ = EdgeGeometry(edge_symbols("j", "k"), convention, model).raw_outputs()
    coords = [real("x_i"), real("y_i"), _ik.theta_i, real("x_j"), real("y_j"), _jk.theta_i, real("x_k"),
              real("y_k"), _ik.theta_j]
    consts = {P.k1: 0.9, P.l_ik_d: 1.0, P.l_jk_d: 1.2, _d: 0.15}
    s_defs = {P.s_ik: P.k1 * (P.l_ik_d - _ik.l), P.s_jk: P.k1 * (P.l_jk_d - _jk.l)}
    law = [e.subs(_ssc_defs()).subs(s_defs).subs(consts) for e in (printed.eq6, printed.eq7)]
    geo_f = fn(coords, [e.subs(consts) for e in (raw_a["l"], raw_a["psi"], raw_b["l"], raw_b["psi"])])
    inputs = [_ik.v_i, _jk.v_i, _ik.w_i, _jk.w_i]
    law_f = fn([*coords, *inputs, _ik.l, _ik.psi, _jk.l, _jk.psi], law)
    rate_f = fn([*coords, *inputs, _ik.v_j, _ik.w_j], [raw_a["l_dot"].subs(consts), raw_b["l_dot"].subs(consts)])
    target_f = fn([_ik.l, _jk.l], [e.subs(consts) for e in printed.eq8[:2]])
    worst = 0.0
    for _ in range(samples):
        pose = [rng.uniform(-1.5, 1.5) for _ in coords]
        ins = [rng.uniform(0.2, 1.0), rng.uniform(0.2, 1.0), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)]
        la, pa, lb, pb = geo_f(*pose)
        vk, wk = law_f(*pose, *ins, la, pa, lb, pb)
        rates = rate_f(*pose, *ins, vk, wk)
        goal = target_f(la, lb)
        worst = max(worst, *(abs(a - b) for a, b in zip(rates, goal, strict=True)))
    out["ssc"] = worst
    return out
