"""Exact polynomial recast (hybrid.recast) against the original trigonometric dynamics."""

from __future__ import annotations

from pathlib import Path

import pytest
import sympy as sp

from hybrid.config import load_config
from hybrid.derivation import V_REF, W_REF, FormationDerivation
from hybrid.kinematics import real
from hybrid.recast import recast_follower, recast_mode, recast_residual, recast_system

ROOT = Path(__file__).resolve().parents[2]
THREE = load_config(ROOT / "examples" / "three_robots.yaml")
SIX = load_config(ROOT / "examples" / "six_robots.yaml")
DERIV = FormationDerivation(THREE)


@pytest.mark.parametrize("mode", [m.name for m in THREE.modes])
def test_mode_recast_matches_original_at_random_points(mode):
    system = recast_mode(DERIV.derive(mode), THREE)
    assert system.is_polynomial()
    assert recast_residual(system, samples=15, seed=1) < 1e-12


def test_recast_structure_q3():
    system = recast_mode(DERIV.derive("q3"), THREE)
    names = {str(s) for s in system.states}
    # every angle replaced by (s, c) with the unit-circle equality
    for _angle, s, c in system.angle_map:
        assert s**2 + c**2 - 1 in system.equalities
        assert str(s) in names and str(c) in names
    assert "e_theta_R3" not in names  # enters only through sin/cos
    assert "e_psi_R1_R2" in names  # kept raw: it appears polynomially in its own rate
    # denominators: l_ik, l_jk > 0 and the SSC determinant, each with an inverse variable
    dens = [d for _, d in system.auxiliaries]
    assert sp.expand(real("e_l_R1_R3") - 1) in dens or sp.expand(1 - real("e_l_R1_R3")) in dens
    assert len(system.positivity_conditions) == len(dens) and not system.nonzero_conditions
    assert dict((p, (lo, hi)) for p, lo, hi in system.param_bounds) == {V_REF: (0.45, 0.55), W_REF: (-0.1, 0.1)}


def test_positivity_conditions_hold_at_the_desired_formation():
    system = recast_mode(DERIV.derive("q3"), THREE)
    from hybrid.recast import nominal_point, original_to_recast

    pairs = {a: (s, c) for a, s, c in system.angle_map}
    point = original_to_recast(nominal_point(THREE, DERIV.derive("q3")), pairs)
    for cond in system.positivity_conditions:
        assert float(cond.xreplace(point)) > 0


def test_follower_recast_has_leader_inputs_as_bounded_parameters():
    loop = FormationDerivation(SIX).derive(SIX.desired_mode)
    system = recast_follower(loop, "R5", SIX)
    leaders = SIX.controller(SIX.mode(SIX.desired_mode).controller_of("R5")).leaders
    assert {str(p) for p in system.params} >= {f"{q}_{r}" for r in leaders for q in ("v", "omega")}
    bounds = {str(p): (lo, hi) for p, lo, hi in system.param_bounds}
    assert bounds["omega_R2"] == (-4.0, 4.0)
    assert recast_residual(system, samples=15, seed=2) < 1e-12


def test_recast_system_small_example():
    x, a = real("x"), real("e_theta_demo")
    system = recast_system([x, a], [-x + sp.sin(a), -sp.sin(a) / (2 + sp.cos(a))], nominal={x: 0, a: 0})
    s, c = real("s_e_theta_demo"), real("c_e_theta_demo")
    r = system.auxiliaries[0][0]
    assert system.dynamics[0] == -x + s
    assert sp.expand(system.dynamics[1] - (-c * s * r)) == 0
    assert system.positivity_conditions == (c + 2,)
    assert recast_residual(system, samples=10) < 1e-12


def test_recast_with_bearing_without_closed_form():
    # psi^d = 200 deg: sin/cos of the constant stay exact coefficients, the recast is still polynomial
    import dataclasses
    import math

    ctrls = tuple(dataclasses.replace(c, psi_d=math.radians(200.0)) if c.name == "SB12" else c
                  for c in THREE.controllers)
    formation = dataclasses.replace(THREE, controllers=ctrls)
    system = recast_mode(FormationDerivation(formation).derive("q1"), formation)
    assert system.is_polynomial()
    assert recast_residual(system, samples=8, seed=3) < 1e-12
