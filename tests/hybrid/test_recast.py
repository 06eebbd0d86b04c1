"""The exact polynomial recast the SOS stage uses (``verify.formation.internal``) against the trig dynamics.

The internal dynamics :math:`\\dot e = g(e, p)` of a follower become :math:`\\dot s = c\\,g`,
:math:`\\dot c = -s\\,g` in :math:`(s, c) = (\\sin e, \\cos e)`; at every point of the circle the recast field
must equal the chain rule applied to the original one.
"""

from __future__ import annotations

import dataclasses
import math
import random
from fractions import Fraction
from pathlib import Path

import pytest
import sympy as sp

from hybrid.config import load_config
from hybrid.recast import E, recast_polynomial
from verify.formation.internal import SBC_PARAMETERS, Envelope, OutputBox, sbc_internal_model

ROOT = Path(__file__).resolve().parents[2]
THREE = load_config(ROOT / "examples" / "three_robots.yaml")
ENV = Envelope.from_floats(0.45, 0.55, 0.1)
BOX = OutputBox(Fraction(1, 50), Fraction(1, 100))


def _recast_residual(model, samples: int = 12, seed: int = 1) -> float:
    """Largest mismatch between the recast dynamics and ``(c e', -s e')`` at random points of the box."""
    rng = random.Random(seed)
    original = model.e_dot_numeric()
    worst = 0.0
    for _ in range(samples):
        e = rng.uniform(-math.pi, math.pi)
        params = [rng.uniform(float(lo), float(hi)) for lo, hi in model.box]
        g = float(original(e, *params))
        point = [math.sin(e), math.cos(e), *params]
        recast = [p.evaluate_generic(point) for p in model.system.dynamics]
        worst = max(worst, abs(recast[0] - math.cos(e) * g), abs(recast[1] + math.sin(e) * g))
    return worst


@pytest.mark.parametrize("name", [c.name for c in THREE.controllers if c.kind == "SBC"])
def test_sbc_internal_recast_matches_original(name):
    ctrl = THREE.controller(name)
    model = sbc_internal_model(ctrl, THREE.robot(ctrl.robot).d, ENV, BOX)
    assert model.system.states == ("s_e", "c_e") and model.system.parameters == SBC_PARAMETERS
    assert _recast_residual(model) < 1e-12


def test_recast_with_bearing_without_closed_form():
    """psi^d = 200 deg: sin/cos of the constant stay exact coefficients, the recast is still exact."""
    ctrl = dataclasses.replace(THREE.controller("SB12"), psi_d=math.radians(200.0))
    model = sbc_internal_model(ctrl, THREE.robot(ctrl.robot).d, ENV, BOX)
    assert _recast_residual(model, seed=3) < 1e-12


def test_recast_polynomial_small_example():
    p = sp.Symbol("p", real=True)
    poly = recast_polynomial(-sp.sin(E) * sp.cos(E) + p * sp.sin(2 * E), ("p",))
    # sin(2e) = 2 s c: -s c + 2 p s c
    assert poly == recast_polynomial(sp.Symbol("s_e", real=True) * sp.Symbol("c_e", real=True) * (2 * p - 1), ("p",))


def test_recast_refuses_the_angle_outside_sin_and_cos():
    with pytest.raises(ValueError, match="outside sin/cos"):
        recast_polynomial(E + sp.sin(E), ())
