"""Controller-bound claims: the checker derives the SBC closed loop itself and rejects edited controllers."""

from __future__ import annotations

import copy
from fractions import Fraction

import pytest
from formcert_arcs import outward_arc

from proofs.certificate import AngleRecast, Certificate, Claim, SystemSpec, certificate_from_json, certificate_to_json
from proofs.checker import check_certificate
from proofs.controllers import SbcSpec, derive_sbc, reduce_circle
from proofs.formation_claims import AngleBandData, AngleBoundData
from proofs.polynomial import Polynomial

F = Fraction


SPEC = SbcSpec("SB12", "R2", "R1", F(1), F(1), F(1, 10), F(1), F(157, 100), F(1, 500), F(1, 100),
               (F(9, 20), F(11, 20)), (F(-1, 10), F(1, 10)))


def _system(spec: SbcSpec) -> SystemSpec:
    derived = derive_sbc(spec)
    box = dict(derived.exact_box)
    for c_name, s_name, centre, half in derived.arcs:
        box[c_name], box[s_name] = outward_arc(centre, half)
    return SystemSpec(("s_e", "c_e"), derived.parameters, derived.dynamics, (F(0), F(1)),
                      tuple(box[p] for p in derived.parameters), (AngleRecast("e", "s_e", "c_e"),))


def _bound_json(spec: SbcSpec = SPEC, upper: Fraction = F(40)) -> dict:
    system = _system(spec)
    w = derive_sbc(spec).inputs["w"]
    return certificate_to_json(Certificate(Claim("angle_bound", system,
                                                 AngleBoundData(w, upper, F(1, 2), spec, "w")), ()))


def test_bound_claim_names_and_matches_its_controller():
    data = _bound_json()
    assert data["claim"]["controller"]["k1"] == "1" and data["claim"]["quantity"] == "w"
    result = check_certificate(certificate_from_json(data))
    assert result.valid, result.reason
    assert "SB12 (SBC of R2 following R1" in result.meaning


@pytest.mark.parametrize("edit, words", [
    (lambda c: c["controller"].update(k1="2"), "not the closed loop"),
    (lambda c: c["controller"].update(d="1/5"), "not the closed loop"),
    (lambda c: c["controller"].update(l_d="11/10"), "not the closed loop"),
    (lambda c: c["controller"].update(k2="2"), "box of b"),
    (lambda c: c["controller"].update(psi_d="3/2"), "does not contain the arc"),
    (lambda c: c["controller"]["leader_inputs"].update(v=["1/2", "11/20"]), "box of v_l"),
    (lambda c: c["controller"]["outputs"].update(e_l="1/1000"), "box of e_l"),
    (lambda c: c.update(quantity="v"), "not the follower's v"),
])
def test_editing_the_controller_is_rejected(edit, words):
    data = _bound_json()
    edit(data["claim"])
    result = check_certificate(certificate_from_json(data))
    assert not result.valid and words in result.reason, result.reason


def test_dynamics_and_controller_edited_together_is_still_the_wrong_system():
    """Dynamics made consistent with k1 = 2 while the spec keeps k1 = 1: the derived loop differs."""
    other = _bound_json(SbcSpec(**{**SPEC.__dict__, "k1": F(2)}))
    data = _bound_json()
    data["claim"]["system"]["dynamics"] = other["claim"]["system"]["dynamics"]
    data["claim"]["p"] = other["claim"]["p"]
    result = check_certificate(certificate_from_json(data))
    assert not result.valid and "not the closed loop" in result.reason


def test_a_false_bound_about_the_right_controller_is_refuted():
    data = _bound_json(upper=F(1, 100))  # |w| is far above 0.01 on |e| <= 60 deg
    assert not check_certificate(certificate_from_json(data)).valid


def test_band_claim_with_controller_checks_the_loop():
    system = _system(SPEC)
    good = Certificate(Claim("angle_band", system, AngleBandData(F(1, 100), F(1, 2), SPEC)), ())
    data = certificate_to_json(good)
    bad = copy.deepcopy(data)
    bad["claim"]["controller"]["k1"] = "3"
    assert "not the closed loop" in check_certificate(certificate_from_json(bad)).reason


def test_reduce_circle_is_the_normal_form():
    v = ("s", "c")
    s, c = (Polynomial.variable(v, n) for n in v)
    assert reduce_circle(s**3 * c + s * s, "s", "c") == s * c * (1 - c * c) + (1 - c * c)
