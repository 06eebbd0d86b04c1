"""V without a quadratic part, dV/dt without a quadratic part, and no silent loss to the multiplier degree.

The known answers are computed here without SOS: x' = -x + x^3 with V = 3x^4 has its first non-decrease at
|x| = 1 (level 3); Drake's non-convex example x' = (U - 1) grad U, V = |x|^2 has dV/dt = 8U(U - 1), so the
level is min{|x|^2 : U(x) = 1} (a ray search); reversed Van der Pol with mu = 3 by the planar ray search.
"""

import math
from dataclasses import replace
from fractions import Fraction

import numpy as np
import pytest
from formcert_systems import true_level_planar

from proofs.certificate import certificate_from_json, certificate_to_json
from proofs.checker import check_certificate
from proofs.claims import LevelClaimData, state_distance
from proofs.exceptions import ClaimError
from proofs.verdict import Verdict
from verify.roa import RoaOptions, distance_exponents, escalate_roa_level, largest_roa_level, roa_power
from verify.system_file import load_system_text

QUARTIC = 'state: [x]\ndynamics: ["-x + x^3"]\nlyapunov: "3*x^4"'
_Q1, _Q2 = "((x+2*y)^2+(3*x+4*y)^2)", "((-x+2*y)^2+(-3*x+4*y)^2)"
_U = f"({_Q1}*{_Q2})"
NONCONVEX = (f'state: [x, y]\ndynamics: ["({_U} - 1)*((20*x+28*y)*{_Q2} + {_Q1}*(20*x-28*y))",'
             f' "({_U} - 1)*((28*x+40*y)*{_Q2} + {_Q1}*(-28*x+40*y))"]\nlyapunov: "x^2 + y^2"')


def _nonconvex_truth() -> float:
    # U is homogeneous of degree 4: on the ray r u, U = r^4 U(u) = 1 at r^2 = U(u)^(-1/2)
    t = np.linspace(0, math.pi, 200001)
    x, y = np.cos(t), np.sin(t)
    u = ((x + 2 * y) ** 2 + (3 * x + 4 * y) ** 2) * ((-x + 2 * y) ** 2 + (-3 * x + 4 * y) ** 2)
    return float(np.min(u ** -0.5))


def test_quartic_V_certified_with_quartic_margin():
    loaded = load_system_text(QUARTIC)
    assert distance_exponents(loaded.system, loaded.V) == (2,)
    res = largest_roa_level(loaded.system, loaded.V)
    assert res.verdict is Verdict.CERTIFIED, res.reason
    assert 3 * (1 - 1e-3) <= float(res.level) < 3
    cert = res.certificate
    assert cert.claim.data.exponents == (2,) and check_certificate(cert).valid
    # the exponents travel through the file format, and a tampered level is still caught
    again = certificate_from_json(certificate_to_json(cert))
    assert again.claim.data.exponents == (2,) and check_certificate(again).valid
    raised = replace(cert, claim=replace(cert.claim, data=replace(cert.claim.data, level=Fraction(301, 100))))
    assert not check_certificate(raised).valid
    # V = 3x^4 - x^2 is not positive definite: the same machinery must not certify it
    bad = load_system_text('state: [x]\ndynamics: ["-x + x^3"]\nlyapunov: "3*x^4 - x^2"')
    assert largest_roa_level(bad.system, bad.V).verdict is not Verdict.CERTIFIED


def test_distance_exponents_validated_by_the_claim():
    from proofs.claims import get_claim_kind

    loaded = load_system_text(QUARTIC)
    kind = get_claim_kind("roa")
    data = kind.encode(LevelClaimData(loaded.V, Fraction(1), 1, None, (2,)))
    assert kind.parse(data, loaded.system).exponents == (2,)
    for bad in ([0], [5], [1, 1], ["2"], [True]):
        with pytest.raises(ClaimError):
            kind.parse(dict(data, distance_exponents=bad), loaded.system)
    m = state_distance(loaded.system, None, (2,))
    assert m.degree() == 4 and m.evaluate({"x": Fraction(1, 2)}) == Fraction(1, 16)


def test_nonconvex_roa_without_quadratic_vdot_is_certified_near_the_truth():
    loaded = load_system_text(NONCONVEX)
    truth = _nonconvex_truth()
    assert abs(truth - 0.05) < 1e-6
    system, V = loaded.system, loaded.V
    # dV/dt starts at degree 4: the power k must make gamma*|x|^2k vanish as fast
    assert roa_power(system, V, 2) >= 2
    res = largest_roa_level(system, V, upper_bound=truth)
    assert res.verdict is Verdict.CERTIFIED, res.reason
    assert 0.99 * truth <= float(res.level) <= truth
    assert res.notes["multiplier_degree"] > 2 and res.notes["gap"] <= 0.01
    assert check_certificate(res.certificate).valid


def test_no_silent_loss_vanderpol_mu3_and_the_gap_is_reported():
    loaded = load_system_text('state: [x1, x2]\ndynamics: ["-x2", "x1 + 3*(x1^2 - 1)*x2"]')
    system, V = loaded.system, loaded.V
    truth = true_level_planar(system, V)
    plain = largest_roa_level(system, V)
    assert plain.verdict is Verdict.CERTIFIED and float(plain.level) < 0.9 * truth  # degree 2 loses ~18 %
    res = escalate_roa_level(system, V, RoaOptions(), truth, plain)
    assert res.verdict is Verdict.CERTIFIED
    assert (1 - 1e-3) * truth <= float(res.level) <= truth
    assert res.notes["multiplier_degree"] == 4 and res.notes["gap"] < 1e-3
    assert [d for d, _ in res.notes["degrees_tried"]][:1] == [2] and 4 in [d for d, _ in res.notes["degrees_tried"]]
    # a zero budget keeps the first result and says how much is missing
    stuck = escalate_roa_level(system, V, RoaOptions(escalation_budget=0.0), truth, plain)
    assert stuck.level == plain.level and stuck.notes["gap"] > 0.1
