"""numpy and CasADi forms of the closed loops (hybrid.numeric) against the sympy expressions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from hybrid.config import load_config
from hybrid.derivation import V_REF, W_REF, FormationDerivation
from hybrid.formation import T
from hybrid.numeric import compile_mode, to_casadi

ROOT = Path(__file__).resolve().parents[2]
THREE = load_config(ROOT / "examples" / "three_robots.yaml")
SIX = load_config(ROOT / "examples" / "six_robots.yaml")


def _sympy_values(loop, x, p):
    subs = {**dict(zip(loop.states, x, strict=True)), V_REF: p[0], W_REF: p[1],
            **dict(zip(loop.params, p[2:], strict=True))}
    f = [float(e.evalf(30, subs=subs)) for e in loop.dynamics]
    u = [float(e.evalf(30, subs=subs)) for _, v, w in loop.inputs for e in (v, w)]
    return np.array(f), np.array(u)


@pytest.mark.parametrize(("formation", "mode"), [(THREE, "q1"), (THREE, "q2"), (THREE, "q3"), (THREE, "q5"),
                                                  (SIX, SIX.desired_mode)])
def test_numeric_matches_sympy(formation, mode):
    loop = FormationDerivation(formation).derive(mode)
    num = compile_mode(loop)
    rng = np.random.default_rng(7)
    for _ in range(3):
        x = rng.uniform(-0.3, 0.3, len(num.states))
        p = np.array([0.5, 0.05, *rng.uniform(-0.5, 0.5, len(loop.params))])
        f_ref, u_ref = _sympy_values(loop, x, p)
        tol = 1e-12 * (1 + np.abs(f_ref))
        assert np.all(np.abs(num.f(x, p) - f_ref) <= tol)
        assert np.all(np.abs(np.array(num.casadi(x, p)).ravel() - f_ref) <= tol)
        assert np.all(np.abs(num.inputs(x, p) - u_ref) <= 1e-12 * (1 + np.abs(u_ref)))
        assert np.all(np.abs(np.array(num.casadi_inputs(x, p)).ravel() - u_ref) <= 1e-12 * (1 + np.abs(u_ref)))


def test_numeric_is_vectorised():
    loop = FormationDerivation(THREE).derive("q3")
    num = compile_mode(loop, casadi=False)
    X = np.random.default_rng(0).uniform(-0.2, 0.2, (len(num.states), 11))
    P = np.tile(np.array([0.5, 0.0])[:, None], (1, 11))
    out = num.f(X, P)
    assert out.shape == (len(num.states), 11)
    np.testing.assert_allclose(out[:, 4], num.f(X[:, 4], P[:, 4]), rtol=1e-14, atol=1e-14)


def test_casadi_translation_of_reference_inputs():
    import casadi as ca

    t = ca.SX.sym("t")
    for expr in (THREE.reference.w, SIX.reference.w,
                 sp.Piecewise((sp.Rational(1, 2), T < 3), (sp.sin(T), True))):
        fn = ca.Function("r", [t], [to_casadi(expr, {T: t})])
        for tv in (0.5, 4.0, 10.0):
            assert abs(float(fn(tv)) - float(expr.subs(T, tv))) < 1e-12


def test_autonomous_navigation_inputs_are_parameters():
    loop = FormationDerivation(THREE).derive("q4")
    num = compile_mode(loop)
    assert num.params == ("v_ref", "omega_ref", "v_R3", "omega_R3")
    u = num.inputs(np.zeros(len(num.states)), np.array([0.5, 0.0, 0.8, 0.3]))
    k = num.robots.index("R3")
    assert list(u[2 * k:2 * k + 2]) == [0.8, 0.3]


def test_config_reference_substitution():
    loop = FormationDerivation(THREE).derive("q1")
    dyn = loop.with_reference()
    assert all(V_REF not in e.free_symbols and W_REF not in e.free_symbols for e in dyn)
    assert any(T in e.free_symbols for e in dyn)  # w_ref = 0.1 sin(0.2 t) enters e_theta_R2'


def test_follower_form_matches_cascade():
    from hybrid.numeric import compile_follower

    loop = FormationDerivation(THREE).derive("q3")
    num = compile_mode(loop, casadi=False)
    rng = np.random.default_rng(4)
    x = rng.uniform(-0.2, 0.2, len(num.states))
    x[6:] = [2.6, 3.7]  # psi_R1_R3, psi_R2_R3 near the desired triangle
    p = np.array([0.5, 0.05])
    u = num.inputs(x, p)
    follower = compile_follower(loop.follower("R3"))
    assert follower.leader_inputs == ("v_R1", "omega_R1", "v_R2", "omega_R2")
    assert follower.params == ("e_theta_R2",)  # R2's heading enters gamma_23
    k = [str(s) for s in loop.states]
    xs = x[[k.index(s) for s in follower.states]]
    leaders = np.array([u[0], u[1], u[2], u[3]])
    np.testing.assert_allclose(follower.f(xs, leaders, [x[k.index("e_theta_R2")]]),
                               num.f(x, p)[[k.index(s) for s in follower.states]], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(follower.law(xs, leaders, [x[k.index("e_theta_R2")]]), u[4:6], rtol=1e-12)
