"""SDoC controller-bound claims: the checker derives the rescaled SDoC closed loop, obstacle and branch itself.

The real certificates are AVOID3's of ``examples/three_robots.yaml`` (certified by the search, then edited);
the hand-built ones isolate one condition each (the singular set, the sliding direction, a polygon).
"""

from __future__ import annotations

import copy
import json
import math
from fractions import Fraction
from pathlib import Path

import pytest
from formcert_arcs import outward_arc

from hybrid.config import load_config
from proofs.certificate import AngleRecast, Certificate, Claim, SystemSpec, certificate_from_json, certificate_to_json
from proofs.checker import check_certificate
from proofs.controller_sdoc import SDOC_PARAMETERS
from proofs.controllers import ObstacleSpec, SdocSpec, controller_from_json, derive_sdoc
from proofs.exceptions import CertificateFormatError
from proofs.formation_claims import AngleBandData, AngleBoundData
from proofs.polynomial import Polynomial
from verify.cli import main as verify_main
from verify.formation.domains import DomainOptions, reference_envelope
from verify.formation.internal import Envelope
from verify.formation.kinds.sdoc import SDOC_PARAMETERS as SEARCH_PARAMETERS
from verify.formation.kinds.sdoc import certify_sdoc, sdoc_internal_model

F = Fraction
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "three_robots.yaml"
ROCK = ObstacleSpec("rock", "circle", (F(67, 20), F(99, 20)), F(1, 5))
#: the example's AVOID3 on the beta ~ 0 branch, psi around 155.5 deg: A < 0, the heading settles backwards
SPEC = SdocSpec("AVOID3", "R3", "R1", ROCK, F(1), F(1), F(1, 10), F(1), F(1, 4), F(1, 500), F(1, 500),
                (F(9, 20), F(11, 20)), (F(2714, 1000), F(1, 2)), (F(0), F(1)), 1, -1)


# ---------------------------------------------------------------------------------------------- the example
@pytest.fixture(scope="module")
def avoid3():
    formation = load_config(EXAMPLE)
    res = certify_sdoc(formation, formation.controller("AVOID3"), {"R1": reference_envelope(formation)}, {},
                       DomainOptions(check_input_limits=False))
    return {n: certificate_to_json(c) for n, c in res.certificates}


def _check(data: dict):
    return check_certificate(certificate_from_json(data))


def test_the_real_sdoc_certificates_name_and_match_their_controller(avoid3):
    assert {"domain_beta0", "goal_beta0", "domain_betapi", "goal_betapi"} <= set(avoid3)
    branches = set()
    for name in ("domain_beta0", "goal_beta0", "domain_betapi", "goal_betapi"):
        spec = avoid3[name]["claim"]["controller"]
        assert spec["kind"] == "SDoC" and spec["obstacle"] == {"name": "rock", "kind": "circle",
                                                                "center": ["67/20", "99/20"], "radius": "1/5"}
        assert (spec["k0"], spec["k1"], spec["d"], spec["l_d"], spec["delta0"]) == ("1", "1", "1/10", "1", "1/4")
        branches.add((spec["geometry"]["sign_cos"], spec["geometry"]["flip"]))
        result = _check(avoid3[name])
        assert result.valid, (name, result.reason)
        assert "AVOID3 (SDoC of R3" in result.meaning and "circle rock of radius 1/5" in result.meaning
    assert branches == {(1, -1), (-1, 1)}  # beta ~ 0 and beta ~ pi; A < 0 on this bearing box


def _radius(c):
    c["obstacle"]["radius"] = "3/10"


def _polygon(c):
    c["obstacle"] = {"name": "rock", "kind": "polygon", "vertices": [["3", "4"], ["4", "4"], ["4", "5"]]}


def _shift(key, by):
    def edit(c):
        centre, half = (Fraction(x) for x in c["geometry"][key])
        c["geometry"][key] = [str(centre + by), str(half)]
    return edit


@pytest.mark.parametrize(("edit", "words"), [
    (lambda c: c.update(k0="2"), "not the closed loop"),
    (lambda c: c.update(k1="3/2"), "not the closed loop"),
    (lambda c: c.update(d="1/5"), "not the closed loop"),
    (lambda c: c.update(delta0="3/10"), "box of kap"),
    (_radius, "box of kap"),
    (_polygon, "box of kap"),
    (lambda c: c["outputs"].update(e_delta="1/1000"), "box of e_d"),
    (lambda c: c["outputs"].update(e_l="1/1000"), "box of e_l"),
    (lambda c: c["geometry"].update(sign_cos=-c["geometry"]["sign_cos"]), "not the closed loop"),
    (lambda c: c["geometry"].update(flip=-c["geometry"]["flip"]), "not the closed loop"),
    (lambda c: c["leader_inputs"].update(v=["2/5", "11/20"]), "box of v_l"),
    (_shift("psi", F(-1, 5)), "box of c_psi does not contain the arc"),
    (_shift("beta", F(1, 5)), "box of (c_b, s_b) does not contain the arc"),
])
@pytest.mark.parametrize("branch", ["goal_beta0", "domain_betapi"])
def test_editing_the_real_sdoc_controller_is_rejected(avoid3, branch, edit, words):
    data = copy.deepcopy(avoid3[branch])
    edit(data["claim"]["controller"])
    result = _check(data)
    assert not result.valid and words in result.reason, result.reason


def test_editing_the_real_dynamics_is_rejected_even_with_original_dropped(avoid3):
    data = copy.deepcopy(avoid3["goal_beta0"])
    system = data["claim"]["system"]
    system.pop("original", None)
    mono, coeff = system["dynamics"][0][0]
    system["dynamics"][0][0] = [mono, str(Fraction(coeff) * 2)]
    result = _check(data)
    assert not result.valid and "dynamics of s_e are not the closed loop" in result.reason, result.reason


def test_dynamics_of_another_gain_under_the_real_spec_is_rejected(avoid3):
    """The attack of issue 11: dynamics (and original) consistent with k0 = 2, the spec saying k0 = 1."""
    data = copy.deepcopy(avoid3["goal_beta0"])
    spec = controller_from_json(data["claim"]["controller"])
    other = derive_sdoc(SdocSpec(**{**spec.__dict__, "k0": F(2)}))
    system = data["claim"]["system"]
    system.pop("original", None)
    variables = ["s_e", "c_e", *SDOC_PARAMETERS]
    system["dynamics"] = [p.to_json() for p in other.dynamics]
    assert system["parameters"] == variables[2:]
    result = _check(data)
    assert not result.valid and "not the closed loop" in result.reason, result.reason


def test_the_search_and_the_checker_use_one_parameter_list():
    assert SEARCH_PARAMETERS == SDOC_PARAMETERS


@pytest.mark.parametrize(("psi", "beta", "want"), [
    ((0.3, 0.2), (0.0, 1.0), (1, 1)),  # A > 0 (the leader's speed along the boundary): heading along
    ((0.3, 0.2), (math.pi, 1.0), (-1, -1)),
    ((2.8, 0.2), (0.0, 1.0), (1, -1)),
    ((2.8, 0.2), (math.pi, 1.0), (-1, 1)),
])
def test_every_branch_and_direction_the_search_emits_is_the_checkers_loop(psi, beta, want):
    """``sdoc_internal_model`` on each (sign cos beta, flip): its system is what the checker derives."""
    formation = load_config(EXAMPLE)
    ctrl = formation.controller("AVOID3")
    obstacle = formation.obstacle("rock")
    kappa = ROCK.curvature_box(F(1, 4) - F(1, 50), F(1, 4) + F(1, 50))
    model = sdoc_internal_model(ctrl, 0.1, Envelope(F(9, 20), F(11, 20), F(1, 10)), F(1, 20), F(1, 50), psi, beta,
                                kappa, obstacle)
    assert (model.spec.sign_cos, model.spec.flip) == want
    zero = Polynomial.constant(model.system.variables, 0)
    data = certificate_to_json(Certificate(Claim("angle_bound", model.system,
                                                 AngleBoundData(zero, F(1), F(1, 2), model.spec)), ()))
    result = _check(data)
    assert result.valid, result.reason


# ---------------------------------------------------------------------------------------------- hand-built
def _system(spec: SdocSpec, factor: Fraction = F(1)) -> SystemSpec:
    derived = derive_sdoc(spec)
    box = dict(derived.exact_box)
    for c_name, s_name, centre, half in derived.arcs:
        c_box, s_box = outward_arc(centre, half)
        box[c_name] = (max(c_box[0], F(-1)), min(c_box[1], F(1)))
        if s_name is not None:
            box[s_name] = (max(s_box[0], F(-1)), min(s_box[1], F(1)))
    return SystemSpec(("s_e", "c_e"), derived.parameters, tuple(p.scale(factor) for p in derived.dynamics),
                      (F(0), F(1)), tuple(box[p] for p in derived.parameters), (AngleRecast("e", "s_e", "c_e"),))


def _bound(spec: SdocSpec = SPEC, factor: Fraction = F(1)) -> dict:
    system = _system(spec, factor)
    zero = Polynomial.constant(system.variables, 0)
    return certificate_to_json(Certificate(Claim("angle_bound", system, AngleBoundData(zero, F(1), F(1, 2), spec)),
                                           ()))


def test_the_derived_loop_is_accepted_also_rescaled_by_a_positive_constant():
    assert _check(_bound()).valid
    assert _check(_bound(factor=F(5, 2))).valid
    result = _check(_bound(factor=F(-1)))  # the reversed flow
    assert not result.valid and "not the closed loop" in result.reason


def test_the_derived_loop_is_the_papers_law_at_a_point():
    """cos(beta) eta' with the law (10)-(11) written out numerically (eta = e + pi: flip = -1)."""
    g = derive_sdoc(SPEC).dynamics[0]  # c_e * (sign_cos cos(beta) e')
    e, v, el, ed, psi, beta, kap = 0.4, 0.5, 0.001, -0.0015, 2.7, 0.3, 2.1
    eta = e + math.pi
    a = 1 * el + v * math.cos(psi)
    s0 = 1 * ed
    gamma = eta - beta
    v_j = (a * math.cos(eta) + s0 * math.sin(gamma)) / math.cos(beta)
    w_j = (a * math.sin(eta) - s0 * math.cos(gamma)) / (0.1 * math.cos(beta))
    eta_dot = kap * (v_j * math.cos(eta) + 0.1 * w_j * math.sin(eta)) - w_j
    point = [math.sin(e), math.cos(e), v, el, ed, math.cos(psi), math.cos(beta), math.sin(beta), kap]
    assert g.evaluate_generic(point) == pytest.approx(math.cos(e) * math.cos(beta) * eta_dot, rel=1e-12)


def test_a_box_reaching_the_singular_set_is_rejected_even_when_the_dynamics_match():
    singular = SdocSpec(**{**SPEC.__dict__, "beta_arc": (F(0), F(8, 5))})  # 1.6 rad > pi / 2: cos(beta) < 0
    result = _check(_bound(singular))
    assert not result.valid and "sign_cos cos(beta) is not positive" in result.reason, result.reason
    assert "singular set" in result.reason


def test_the_other_branch_declared_for_the_box_is_rejected():
    """beta around pi with sign_cos = +1, the dynamics matching: the rescaling is negative on the box."""
    wrong = SdocSpec(**{**SPEC.__dict__, "beta_arc": (F(314159, 100000), F(1)), "flip": 1})
    result = _check(_bound(wrong))
    assert not result.valid and "not positive" in result.reason, result.reason


def test_a_flip_against_the_sliding_direction_is_rejected_even_when_the_dynamics_match():
    against = SdocSpec(**{**SPEC.__dict__, "flip": 1})  # A < 0 on this box: the heading settles backwards
    result = _check(_bound(against))
    assert not result.valid and "sliding speed" in result.reason and "not positive" in result.reason, result.reason


def test_a_sliding_speed_changing_sign_on_the_box_is_rejected():
    across = SdocSpec(**{**SPEC.__dict__, "psi_arc": (F(157, 100), F(1, 5))})  # cos(psi) of both signs
    result = _check(_bound(across))
    assert not result.valid and "sliding speed" in result.reason, result.reason


def test_a_convex_polygon_is_accepted_and_a_non_convex_one_rejected():
    square = ObstacleSpec("wall", "polygon", vertices=((F(0), F(0)), (F(1), F(0)), (F(1), F(1)), (F(0), F(1))))
    spec = SdocSpec(**{**SPEC.__dict__, "obstacle": square})
    assert derive_sdoc(spec).exact_box[-1] == ("kap", (F(0), 1 / (F(1, 4) - F(1, 500))))
    assert square.convexity_failure() is None and _check(_bound(spec)).valid
    # a dart (a reflex vertex): same curvature box, so only the convexity test can reject it
    dart = ObstacleSpec("wall", "polygon", vertices=((F(0), F(0)), (F(2), F(0)), (F(1), F(1, 2)), (F(1), F(2))))
    data = _bound(spec)
    data["claim"]["controller"]["obstacle"] = dart.to_json()
    result = _check(data)
    assert not result.valid and "not convex" in result.reason, result.reason
    # a pentagram turns the same way at every vertex but winds twice
    star = ObstacleSpec("star", "polygon", vertices=tuple((F(round(math.cos(4 * math.pi * k / 5), 3)),
                                                           F(round(math.sin(4 * math.pi * k / 5), 3)))
                                                          for k in range(5)))
    assert "not convex" in star.convexity_failure()


def test_an_sdoc_claim_cannot_name_a_follower_input():
    data = _bound()
    data["claim"]["quantity"] = "w"
    result = _check(data)
    assert not result.valid and "do not name the follower's input" in result.reason


def test_the_glue_methods_speak_of_the_spec():
    assert SPEC.goal_boxes() == {"l": (F(1) - F(1, 500), F(1) + F(1, 500)),
                                 "delta": (F(1, 4) - F(1, 500), F(1, 4) + F(1, 500))}
    wider = SdocSpec(**{**SPEC.__dict__, "e_delta": F(1, 50), "e_l": F(1, 20)})
    assert SPEC.outputs_within(wider) and not wider.outputs_within(SPEC)
    assert SPEC.identity() == wider.identity()  # outputs differ between a goal and its domain, the controller not
    assert SPEC.identity() != SdocSpec(**{**SPEC.__dict__, "delta0": F(3, 10)}).identity()
    assert controller_from_json(SPEC.to_json()) == SPEC


# ---------------------------------------------------------------------------------------------- format
@pytest.mark.parametrize(("edit", "words"), [
    (lambda c: c.update(extra=1), "unknown key 'extra'"),
    (lambda c: c["geometry"].update(branch="beta0"), "geometry: unknown key 'branch'"),
    (lambda c: c["leader_inputs"].update(w=["0", "0"]), "leader_inputs: unknown key 'w'"),
    (lambda c: c["obstacle"].update(vertices=[]), "obstacle: unknown key 'vertices'"),
    (lambda c: c["obstacle"].update(kind="ellipse"), "obstacle.kind: expected one of circle, polygon"),
    (lambda c: c["obstacle"].update(radius="0"), "radius: must be positive"),
    (lambda c: c["obstacle"].update(center=["1"]), "center: expected [x, y]"),
    (lambda c: c["geometry"].update(sign_cos=0), "sign_cos: expected the integer 1 or -1"),
    (lambda c: c["geometry"].update(flip=True), "flip: expected the integer 1 or -1"),
    (lambda c: c["geometry"].update(flip="1"), "flip: expected the integer 1 or -1"),
    (lambda c: c["geometry"].update(beta=["0", "-1"]), "negative half-width"),
    (lambda c: c["geometry"].pop("psi"), "geometry.psi: expected [centre, half-width]"),
    (lambda c: c.update(d="0"), "divides by d"),
    (lambda c: c.update(k0=0.5), "k0"),
    (lambda c: c["outputs"].update(e_delta="1/4"), "the box reaches the obstacle"),
    (lambda c: c["outputs"].update(e_l="-1"), "non-negative"),
    (lambda c: c.update(leader=""), "leader: expected a non-empty string"),
])
def test_malformed_sdoc_specs_are_format_errors(edit, words):
    raw = copy.deepcopy(SPEC.to_json())
    edit(raw)
    with pytest.raises(CertificateFormatError, match=words.replace("[", r"\[").replace("]", r"\]")):
        controller_from_json(raw)


def test_a_malformed_sdoc_spec_is_exit_2_with_one_line(tmp_path, capsys):
    data = _bound()
    data["claim"]["controller"]["geometry"]["sign_cos"] = 2
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    assert verify_main(["check-certificate", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "claim.controller.geometry.sign_cos" in err[0], err


def test_a_band_claim_with_the_spec_is_decided_on_the_derived_loop():
    """A real angle_band about the hand-built spec: the band of the converged loop is accepted, k1 edited not."""
    system = _system(SPEC)
    data = certificate_to_json(Certificate(Claim("angle_band", system, AngleBandData(F(1, 10), F(1), SPEC)), ()))
    assert _check(data).valid, _check(data).reason
    data["claim"]["controller"]["k1"] = "2"
    assert "not the closed loop" in _check(data).reason
