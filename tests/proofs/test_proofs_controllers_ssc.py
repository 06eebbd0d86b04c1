"""SSC controller-bound claims: the checker derives the time-rescaled SSC closed loop and its side itself."""

from __future__ import annotations

import copy
import math
from fractions import Fraction

import pytest
from formcert_arcs import outward_arc

from proofs.certificate import AngleRecast, Certificate, Claim, SystemSpec, certificate_from_json, certificate_to_json
from proofs.checker import check_certificate
from proofs.controllers import SIDES, SscSpec, controller_from_json, derive_ssc
from proofs.exceptions import CertificateFormatError
from proofs.formation_claims import AngleBoundData
from proofs.polynomial import Polynomial

F = Fraction


#: bearings 2.0 and 2.6 rad, leaders aligned: d sin(gamma_ik - gamma_jk) = d sin(-0.6) < 0, the left side
SPEC = SscSpec("S13S23", "R3", ("R1", "R2"), F(1), F(1, 10), (F(6, 5), F(6, 5)), "left", F(1, 500),
               ((F(9, 20), F(11, 20)), (F(9, 20), F(11, 20))), (F(-1, 10), F(1, 10)),
               ((F(2), F(1, 50)), (F(13, 5), F(1, 50)), (F(0), F(1, 100))))


def _system(spec: SscSpec, factor: Fraction = F(1)) -> SystemSpec:
    derived = derive_ssc(spec)
    box = dict(derived.exact_box)
    for c_name, s_name, centre, half in derived.arcs:
        box[c_name], box[s_name] = outward_arc(centre, half)
    return SystemSpec(("s_e", "c_e"), derived.parameters, tuple(p.scale(factor) for p in derived.dynamics),
                      (F(0), F(1)), tuple(box[p] for p in derived.parameters), (AngleRecast("e", "s_e", "c_e"),))


def _bound(spec: SscSpec = SPEC, factor: Fraction = F(1), system: SystemSpec | None = None) -> dict:
    system = system or _system(spec, factor)
    zero = Polynomial.constant(system.variables, 0)
    return certificate_to_json(Certificate(Claim("angle_bound", system, AngleBoundData(zero, F(1), F(1, 2), spec)),
                                           ()))


def _check(data: dict):
    return check_certificate(certificate_from_json(data))


def test_the_derived_loop_is_accepted_also_rescaled_by_a_positive_constant():
    assert _check(_bound()).valid
    assert _check(_bound(factor=F(7, 3))).valid
    assert _bound()["claim"]["controller"]["side"] == "left"


def test_a_negative_rescaling_is_the_reversed_flow_and_is_rejected():
    result = _check(_bound(factor=F(-1)))
    assert not result.valid and "not the closed loop" in result.reason


@pytest.mark.parametrize(("edit", "words"), [
    (lambda c: c.update(side="right"), "not the closed loop"),
    (lambda c: c.update(k1="2"), "not the closed loop"),
    (lambda c: c.update(d="1/5"), "not the closed loop"),
    (lambda c: c["arcs"].update(psi_ik=["5/2", "1/50"]), "does not contain the arc"),
    (lambda c: c["leader_inputs"].update(v_i=["1/2", "11/20"]), "box of v_i"),
    (lambda c: c["leader_inputs"].update(w_i=["-1/5", "1/5"]), "box of w_i"),
    (lambda c: c["outputs"].update(e_l="1/100"), "box of e_li"),
])
def test_editing_the_ssc_controller_is_rejected(edit, words):
    data = _bound()
    edit(data["claim"]["controller"])
    result = _check(data)
    assert not result.valid and words in result.reason, result.reason


def test_the_right_side_certificate_of_the_mirror_configuration_is_accepted():
    """Bearings swapped: the determinant is positive, which is the right side, and only that side checks."""
    mirror = SscSpec(**{**SPEC.__dict__, "side": "right", "arcs": ((F(13, 5), F(1, 50)), (F(2), F(1, 50)),
                                                                   (F(0), F(1, 100)))})
    assert _check(_bound(mirror)).valid
    wrong = _bound(mirror)
    wrong["claim"]["controller"]["side"] = "left"
    assert not _check(wrong).valid


def test_a_box_reaching_the_singular_set_is_rejected_even_when_the_dynamics_match():
    """Bearings overlapping (collinear robots): the time rescaling changes sign on the box."""
    singular = SscSpec(**{**SPEC.__dict__, "arcs": ((F(2), F(1, 5)), (F(21, 10), F(1, 5)), (F(0), F(1, 100)))})
    result = _check(_bound(singular))
    assert not result.valid and "not positive" in result.reason, result.reason


def test_an_ssc_claim_cannot_name_a_follower_input():
    data = _bound()
    data["claim"]["quantity"] = "w"
    result = _check(data)
    assert not result.valid and "do not name the follower's input" in result.reason


@pytest.mark.parametrize(("edit", "words"), [
    (lambda c: c.update(side="up"), "side"),
    (lambda c: c.update(extra=1), "unknown key"),
    (lambda c: c.update(leaders=["R1"]), "leaders"),
    (lambda c: c.update(d="0"), "divides by d"),
    (lambda c: c["arcs"].update(dtheta=["0", "-1/10"]), "negative half-width"),
    (lambda c: c.update(kind="SDC"), "only SBC, SDoC, SSC"),
])
def test_malformed_ssc_specs_are_format_errors(edit, words):
    raw = copy.deepcopy(_bound()["claim"]["controller"])
    edit(raw)
    with pytest.raises(CertificateFormatError, match=words):
        controller_from_json(raw)


def test_side_signs_are_the_triangle_orientation():
    """``left`` (the follower's point left of leaders[0] -> leaders[1]) is where d sin(gamma_ik - gamma_jk) < 0.

    Leaders at (0, 0) and (1, 0) heading +x, follower point at (0.5, 0.5) (left of the directed line):
    gamma_ik = atan2(0.5, 0.5), gamma_jk = atan2(0.5, -0.5), both with theta_k = 0.
    """
    g_ik, g_jk = math.atan2(0.5, 0.5), math.atan2(0.5, -0.5)
    assert math.sin(g_ik - g_jk) < 0 and SIDES["left"] == -1 and SIDES["right"] == 1
