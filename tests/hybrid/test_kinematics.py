"""Output kinematics and I/O linearisation derived from geometry (hybrid.kinematics)."""

from __future__ import annotations

import sympy as sp

from hybrid.kinematics import (
    COORDINATOR,
    Convention,
    EdgeGeometry,
    ObstacleDistance,
    edge_symbols,
    identity_residual,
    numeric_residual,
    real,
    sbc_linearization,
    sdoc_linearization,
    ssc_linearization,
    trig_normal_form,
)

IJ = edge_symbols("i", "j")
IK, JK = edge_symbols("i", "k"), edge_symbols("j", "k")
GAMMA = IJ.gamma


def test_normal_form_detects_identities_and_non_identities():
    a, b = real("a"), real("b")
    assert trig_normal_form(sp.sin(a + b) - sp.sin(a) * sp.cos(b) - sp.cos(a) * sp.sin(b)) == 0
    assert trig_normal_form(sp.sin(a) ** 4 - sp.cos(a) ** 4 + sp.cos(2 * a)) == 0
    assert trig_normal_form(sp.sin(2 * a) - sp.sin(a)) != 0
    assert identity_residual((sp.sin(a) ** 2 + sp.cos(a) ** 2 - 1) / sp.cos(b)) == 0


def test_numeric_residual_reports_witness():
    a = real("a")
    worst, where = numeric_residual(sp.sin(a) - a, samples=5)
    assert worst > 1e-3 and "a" in where
    worst, _ = numeric_residual(sp.sin(a) ** 2 + sp.cos(a) ** 2 - 1, samples=5)
    assert worst < 1e-30


def test_edge_rates_match_the_closed_forms():
    k = EdgeGeometry().derive()
    l_dot = IJ.v_j * sp.cos(GAMMA) + IJ.d * IJ.w_j * sp.sin(GAMMA) - IJ.v_i * sp.cos(IJ.psi)
    psi_dot = (IJ.v_i * sp.sin(IJ.psi) - IJ.v_j * sp.sin(GAMMA) + IJ.d * IJ.w_j * sp.cos(GAMMA)) / IJ.l - IJ.w_i
    assert identity_residual(k.l_dot - l_dot) == 0
    assert identity_residual(k.psi_dot - psi_dot) == 0
    # the raw output of the linear solve is the same function
    assert identity_residual(k.l_dot_raw - l_dot) == 0


def test_edge_rates_agree_with_raw_coordinates():
    # l and psi as sqrt/atan2 of raw poses, differentiated by the chain rule, at random points
    geo = EdgeGeometry()
    raw, _ = geo.raw_outputs()
    k = geo.derive()
    subs_l = {IJ.l: raw["l"], IJ.psi: raw["psi"]}
    worst, _ = numeric_residual(raw["l_dot"] - k.l_dot.subs(subs_l), samples=6)
    assert worst < 1e-25
    worst, _ = numeric_residual(raw["psi_dot"] - k.psi_dot.subs(subs_l), samples=6)
    assert worst < 1e-25


def test_sbc_decoupling_determinant_and_singular_set():
    lin = sbc_linearization()
    assert sp.simplify(lin.determinant - IJ.d / IJ.l) == 0
    assert set(lin.singular_set) == {IJ.d, IJ.l}
    # the law makes the output rates equal to the targets exactly
    k = EdgeGeometry().derive()
    s, b = lin.targets
    closed = {IJ.v_j: lin.v, IJ.w_j: lin.w}
    assert identity_residual(k.l_dot.xreplace(closed) - s) == 0
    assert identity_residual(k.psi_dot.xreplace(closed) - b) == 0


def test_ssc_determinant_vanishes_when_collinear():
    lin = ssc_linearization()
    expected = IK.d * sp.sin(JK.gamma - IK.gamma)
    assert identity_residual(lin.determinant - expected) == 0
    collinear = {JK.psi: IK.psi + IK.theta_i - JK.theta_i}  # l_ik and l_jk parallel
    assert sp.simplify(lin.determinant.subs(collinear)) == 0


def test_sdoc_determinant_and_distance_rate():
    lin = sdoc_linearization()
    th0 = real("theta_0")
    assert identity_residual(lin.determinant + IJ.d * sp.cos((th0 - IJ.theta_j) - GAMMA)) == 0
    dist = ObstacleDistance().derive()
    printed = IJ.v_j * sp.sin(th0 - IJ.theta_j) - IJ.d * IJ.w_j * sp.cos(th0 - IJ.theta_j)
    assert identity_residual(dist.delta_dot - printed) == 0
    assert not dist.delta_dot.has(*dist.independent_of)  # the nearest point's own motion drops out


def test_distance_rate_fails_for_other_normal_or_point():
    th0 = real("theta_0")
    printed = IJ.v_j * sp.sin(th0 - IJ.theta_j) - IJ.d * IJ.w_j * sp.cos(th0 - IJ.theta_j)
    for variant in (ObstacleDistance(normal_sign=-1), ObstacleDistance(point_sign=-1)):
        assert identity_residual(variant.derive().delta_dot - printed) != 0


def test_polar_conventions_change_the_law():
    printed_w = (real("s_ij") * sp.sin(GAMMA) + IJ.l * sp.cos(GAMMA) * (real("b_ij") + IJ.w_i)
                 + IJ.v_i * sp.sin(IJ.e_theta)) / IJ.d
    assert identity_residual(sbc_linearization(COORDINATOR).w - printed_w) == 0
    for conv in (Convention(bearing_sense=-1), Convention(point_sign=-1)):
        assert identity_residual(sbc_linearization(conv).w - printed_w) != 0


def test_distance_rate_for_a_circular_obstacle():
    # delta = |P_j - O| - R; theta_0 is the tangent direction with outward normal (sin th0, -cos th0)
    x, y, th, ox, oy, rad = (real(n) for n in ("x", "y", "th", "ox", "oy", "rad"))
    v, w, d = real("v"), real("w"), real("d")
    px, py = x + d * sp.cos(th), y + d * sp.sin(th)
    delta = sp.sqrt((px - ox) ** 2 + (py - oy) ** 2) - rad
    rate = sp.diff(delta, x) * v * sp.cos(th) + sp.diff(delta, y) * v * sp.sin(th) + sp.diff(delta, th) * w
    th0 = sp.atan2(py - oy, px - ox) + sp.pi / 2
    printed = v * sp.sin(th0 - th) - d * w * sp.cos(th0 - th)
    worst, _ = numeric_residual(rate - printed, samples=8, fixed={ox: 3.0, oy: -2.0})
    assert worst < 1e-30


def test_normal_form_agrees_with_numbers():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    a, b = real("a"), real("b")
    coeff = st.integers(-2, 2)

    @settings(max_examples=25, deadline=None)
    @given(coeff, coeff, coeff, coeff, st.floats(-3, 3), st.floats(-3, 3))
    def check(p, q, r, s, av, bv):
        expr = sp.sin(p * a + q * b) * sp.cos(r * a - s * b) - sp.cos(p * a + q * b) * sp.sin(r * a - s * b)
        target = sp.sin((p - r) * a + (q + s) * b)  # sin(x - y) expanded
        nf = trig_normal_form(expr - target)
        assert nf == 0
        value = float(trig_normal_form(expr).subs({a: av, b: bv}))
        assert abs(value - float(target.subs({a: av, b: bv}))) < 1e-9

    check()
