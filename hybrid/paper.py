"""The paper's formulas as printed, transcribed once, and the symbols they are written in.

:data:`PAPER` (a frozen :class:`PrintedFormulas`) holds every numbered formula of the paper that
:mod:`hybrid.paper_claims` checks against the derivation; tests pass a mutated copy
(``dataclasses.replace(PAPER, eq2=...)``). :data:`P` holds the symbols (generic ``i -> j`` and
``i, j -> k``), so that a controller kind (:mod:`hybrid.kinds`) can name the printed symbols its numbers fill.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .kinematics import edge_symbols, real

__all__ = ["PaperSymbols", "P", "PrintedFormulas", "PAPER"]


# ------------------------------------------------------------------------------------------------
# the paper's symbols and printed formulas (transcribed once)
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PaperSymbols:
    """The symbols the printed formulas are written in (generic ``i -> j`` and ``i, j -> k``)."""

    ij = edge_symbols("i", "j")
    ik = edge_symbols("i", "k")
    jk = edge_symbols("j", "k")
    v, w, theta = real("v"), real("omega"), real("theta")
    s_ij, b_ij, gamma_ij = real("s_ij"), real("b_ij"), real("gamma_ij")
    s_ik, s_jk, gamma_ik, gamma_jk = real("s_ik"), real("s_jk"), real("gamma_ik"), real("gamma_jk")
    s_0j, gamma_0j, theta_0 = real("s_0j"), real("gamma_0j"), real("theta_0")
    k0, k1, k2 = real("k_0"), real("k_1"), real("k_2")
    l_d, psi_d, l_ik_d, l_jk_d = real("l_ij^d"), real("psi_ij^d"), real("l_ik^d"), real("l_jk^d")
    delta, delta_0 = sp.Symbol("delta", positive=True), real("delta_0")
    e_theta = real("e_theta")
    k_int = sp.Symbol("k", integer=True)
    l12d, l13d, l23d, psi12d = real("l_12^d"), real("l_13^d"), real("l_23^d"), real("psi_12^d")


P = PaperSymbols()
_ij, _ik, _jk = P.ij, P.ik, P.jk
_l, _psi, _thi, _thj, _vi, _wi, _vj, _wj, _d = (_ij.l, _ij.psi, _ij.theta_i, _ij.theta_j, _ij.v_i, _ij.w_i,
                                               _ij.v_j, _ij.w_j, _ij.d)


@dataclass(frozen=True)
class PrintedFormulas:
    """The paper's formulas as printed (each a sympy expression or tuple in :data:`P`'s symbols)."""

    eq1: tuple[sp.Expr, sp.Expr, sp.Expr] = (P.v * sp.cos(P.theta), P.v * sp.sin(P.theta), P.w)
    eq2: sp.Expr = (P.s_ij * sp.cos(P.gamma_ij) - _l * sp.sin(P.gamma_ij) * (P.b_ij + _wi)
                    + _vi * sp.cos(_thi - _thj))
    eq3: sp.Expr = (P.s_ij * sp.sin(P.gamma_ij) + _l * sp.cos(P.gamma_ij) * (P.b_ij + _wi)
                    + _vi * sp.sin(_thi - _thj)) / _d
    eq4: tuple[sp.Expr, sp.Expr, sp.Expr] = (_thi + _psi - _thj, P.k1 * (P.l_d - _l), P.k2 * (P.psi_d - _psi))
    eq5: tuple[sp.Expr, sp.Expr, sp.Expr] = (P.k1 * (P.l_d - _l), P.k2 * (P.psi_d - _psi), _wj)
    eq6: sp.Expr = ((P.s_ik * sp.sin(P.gamma_jk) - P.s_jk * sp.sin(P.gamma_ik)
                     + _ik.v_i * sp.cos(_ik.psi) * sp.sin(P.gamma_jk)) / sp.sin(P.gamma_jk - P.gamma_ik)
                    - _jk.v_i * sp.cos(_jk.psi) * sp.sin(P.gamma_ik) / sp.sin(P.gamma_jk - P.gamma_ik))
    eq7: sp.Expr = ((-P.s_ik * sp.cos(P.gamma_jk) + P.s_jk * sp.cos(P.gamma_ik)
                     - _ik.v_i * sp.cos(_ik.psi) * sp.cos(P.gamma_jk)) / (_d * sp.sin(P.gamma_jk - P.gamma_ik))
                    + _jk.v_i * sp.cos(_jk.psi) * sp.cos(P.gamma_ik) / (_d * sp.sin(P.gamma_jk - P.gamma_ik)))
    eq8: tuple[sp.Expr, sp.Expr, sp.Expr] = (P.k1 * (P.l_ik_d - _ik.l), P.k1 * (P.l_jk_d - _jk.l), _ik.w_j)
    eq9: tuple[sp.Expr, sp.Expr, sp.Expr, sp.Expr] = (
        P.theta_0 - _thj,
        _vj * sp.cos(P.gamma_ij) - _vi * sp.cos(_psi) + _d * _wj * sp.sin(P.gamma_ij),
        _vj * sp.sin(P.gamma_0j) - _d * _wj * sp.cos(P.gamma_0j),
        _wj,
    )
    eq10: sp.Expr = ((P.s_ij * sp.cos(P.gamma_0j) + P.s_0j * sp.sin(P.gamma_ij)
                      + _vi * sp.cos(_psi) * sp.cos(P.gamma_0j)) / sp.cos(P.gamma_0j - P.gamma_ij))
    eq11: sp.Expr = ((P.s_ij * sp.sin(P.gamma_0j) - P.s_0j * sp.cos(P.gamma_ij)
                      + _vi * sp.cos(_psi) * sp.sin(P.gamma_0j)) / (_d * sp.cos(P.gamma_0j - P.gamma_ij)))
    eq12: tuple[sp.Expr, sp.Expr, sp.Expr] = (P.k1 * (P.l_d - _l), P.k0 * (P.delta_0 - P.delta), _wj)
    #: "the controller is not defined whether d = 0 or gamma_0j - gamma_ij = +-k pi/2"
    sdoc_singular: sp.Expr = P.k_int * sp.pi / 2
    eq13: sp.Expr = _wi - _wj
    eq14_nominal: sp.Expr = -_vi / _d * sp.sin(P.e_theta)
    eq19: sp.Expr = sp.acos((P.l12d**2 + P.l13d**2 - P.l23d**2) / (2 * P.l12d * P.l13d)) + P.psi12d


#: The paper as printed.
PAPER = PrintedFormulas()
