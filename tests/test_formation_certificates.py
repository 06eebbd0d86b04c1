"""Formation certificates: internal-dynamics bands, envelopes, prepares; soundness and mutations."""

from __future__ import annotations

import math
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
import yaml

from hybrid.config import load_config, load_config_text
from proofs.certificate import Certificate, Claim, certificate_from_json, certificate_to_json
from proofs.checker import check_certificate
from proofs.formation_claims import AngleBandData
from proofs.interval import SplitNode
from proofs.verdict import Verdict
from verify.formation.domains import DomainOptions, certify_controllers, certify_sbc, reference_envelope, scan_band
from verify.formation.internal import E, Envelope, OutputBox, _derived_sbc_w, sbc_internal_model
from verify.formation.prepares import decide_prepares

ROOT = Path(__file__).resolve().parents[1]
THREE = ROOT / "examples" / "three_robots.yaml"
FAST = DomainOptions(grid=2000, box_steps=6)


@pytest.fixture(scope="module")
def three():
    return load_config(THREE)


@pytest.fixture(scope="module")
def sb12(three):
    return certify_sbc(three, three.controller("SB12"), reference_envelope(three), FAST)


def _trajectory_max_error(formation, ctrl, env, e0, seconds=60.0, seed=0):
    """Integrate the internal dynamics with random piecewise-constant inputs in the envelope (independent check)."""
    model = sbc_internal_model(ctrl, formation.robot(ctrl.robot).d, env, OutputBox(Fraction(1, 100), Fraction(1, 200)))
    f = model.e_dot_numeric()
    rng = np.random.default_rng(seed)
    lo = np.array([float(a) for a, _ in model.box])
    hi = np.array([float(b) for _, b in model.box])
    e, dt, worst_late = e0, 1e-3, 0.0
    for step in range(int(seconds / dt)):
        if step % 500 == 0:
            p = rng.uniform(lo, hi)
            p[4:] = [math.cos(ctrl.psi_d), math.sin(ctrl.psi_d)]  # a bearing on the arc
        e += dt * f(e, *p)
        if step * dt > seconds / 2:
            worst_late = max(worst_late, abs(e))
    return worst_late


def test_sbc_certificates_are_valid_and_tight(three, sb12):
    assert sb12.verdict is Verdict.CERTIFIED
    for name, cert in sb12.certificates:
        assert check_certificate(cert).valid, name
    # the certified ultimate bound sits just above the worst case the scan finds (tight) ...
    worst = sb12.scans["goal"].inner
    assert worst <= sb12.goal.e_theta_bound <= worst * 1.05 + 1e-3
    # ... and simulated internal dynamics with admissible inputs stay inside it
    late = _trajectory_max_error(three, three.controller("SB12"), reference_envelope(three), e0=1.2)
    assert late <= sb12.goal.e_theta_bound
    assert sb12.domain.e_theta_bound >= three.assumptions.c1 * math.pi * 0.999


def test_goal_bound_grows_with_turn_rate(three):
    ctrl = three.controller("SB13")
    a = three.assumptions
    slow = certify_sbc(three, ctrl, Envelope.from_floats(a.V_min, a.V_max, 0.05), FAST)
    fast = certify_sbc(three, ctrl, Envelope.from_floats(a.V_min, a.V_max, 0.15), FAST)
    assert slow.goal.e_theta_bound < fast.goal.e_theta_bound


def test_sign_flipped_controller_is_never_certified(three):
    w = _derived_sbc_w()
    v_i = sp.Symbol("v_i", real=True)
    flipped = w.subs(v_i, -v_i)  # the feed-forward of the leader's speed with the wrong sign
    res = certify_sbc(three, three.controller("SB12"), reference_envelope(three), FAST, law_w=flipped)
    assert res.verdict is not Verdict.CERTIFIED


def test_tampered_band_levels_are_rejected(sb12):
    name, cert = next((n, c) for n, c in sb12.certificates if n == "goal")
    data = cert.claim.data
    too_small = replace(cert, claim=Claim(cert.claim.kind, cert.claim.system,
                                          AngleBandData(data.level / 4, data.outer_level)))
    assert not check_certificate(too_small).valid
    too_wide = replace(cert, claim=Claim(cert.claim.kind, cert.claim.system,
                                         AngleBandData(data.level, Fraction(19999, 10000))))
    assert not check_certificate(too_wide).valid


def test_tampered_dynamics_are_rejected(sb12):
    cert = dict(sb12.certificates)["domain"]
    raw = certificate_to_json(cert)
    assert check_certificate(certificate_from_json(raw)).valid
    raw["claim"]["system"]["parameter_box"]["w_l"] = ["-1", "1"]  # widen the leader's turn rate tenfold
    assert not check_certificate(certificate_from_json(raw)).valid


def test_scan_matches_exact_vertex_values(three):
    ctrl = three.controller("SB12")
    m = sbc_internal_model(ctrl, 0.1, reference_envelope(three), OutputBox(Fraction(1, 100), Fraction(1, 100)))
    scan = scan_band(m, 2000)
    assert 0 < scan.inner < scan.outer < math.pi
    # just inside the band every vertex decreases V, just outside one vertex does not
    f = m.e_dot_numeric()
    e_in = (scan.inner + scan.outer) / 2
    from proofs.formation_claims import vertices

    assert all(math.sin(e_in) * f(e_in, *[float(x) for x in v]) < 0 for v in vertices(m.box))
    assert E.name == "e"


@pytest.fixture(scope="module")
def results(three):
    return certify_controllers(three, FAST)


def test_cascade_and_prepares(three, results):
    for name in ("SB12", "SB13", "S13S23"):
        assert results[name].verdict is Verdict.CERTIFIED, (name, results[name].reason)
    assert results["SB12"].envelope is not None  # R2 leads R3: its goal envelope is certified
    p = decide_prepares(three, "R3", "SB13", "S13S23", results)
    assert p.verdict is Verdict.CERTIFIED, p.reason
    assert check_certificate(p.certificate).valid
    p23 = decide_prepares(three, "R3", "SB23", "S13S23", results)
    assert p23.verdict is Verdict.CERTIFIED, p23.reason
    # tampering with the cover or a bound breaks the certificate
    data = p.certificate.claim.data
    c0 = data.constraints[0]
    tight = replace(c0, upper=Fraction(0)) if c0.upper is not None else replace(c0, lower=Fraction(0))
    bad = replace(p.certificate, claim=Claim("interval_inclusion", p.certificate.claim.system,
                                             replace(data, constraints=(tight,) + data.constraints[1:])))
    assert not check_certificate(bad).valid
    wider = replace(data, box=tuple((lo - 1, hi + 1) for lo, hi in data.box), tree=SplitNode())
    bad2 = replace(p.certificate, claim=Claim("interval_inclusion", p.certificate.claim.system, wider))
    assert not check_certificate(bad2).valid


def test_reverse_relation_is_refuted_with_a_witness(three, results):
    p = decide_prepares(three, "R3", "S13S23", "SB13", results)
    assert p.verdict is Verdict.REFUTED and p.witness["point"]
    # at S13S23's goal l23 ~ 1 < r1, so the rule selecting SB13 (l23 >= r1) is violated
    assert "guard" in p.witness["violated"]


def test_paper_bearing_150_is_refuted_for_d_positive():
    """With eq. (19) as printed (150 deg), SB13C's goal misses S13S23C's domain: l23 = 0.915 there."""
    data = yaml.safe_load(THREE.read_text())
    data["controllers"]["SB13"]["psi_d"] = 150.0
    f = load_config_text(yaml.safe_dump(data), "paper19.yaml")
    res = certify_controllers(f, FAST)
    p = decide_prepares(f, "R3", "SB13", "S13S23", res)
    assert p.verdict is Verdict.REFUTED and "separation_1" in p.witness["violated"]


def test_desired_separation_beyond_r1_is_refuted(tmp_path):
    data = yaml.safe_load(THREE.read_text())
    data["sensors"]["r1"] = 0.95  # below l13^d = l23^d = 1
    f = load_config_text(yaml.safe_dump(data), "r1.yaml")
    res = certify_controllers(f, FAST)
    p = decide_prepares(f, "R3", "SB13", "S13S23", res)
    assert p.verdict is Verdict.REFUTED
    assert "guard" in p.witness["violated"]


def test_certificate_files_round_trip(sb12, tmp_path):
    from proofs.certificate import read_certificate, write_certificate

    for name, cert in sb12.certificates:
        path = tmp_path / f"{name}.json"
        write_certificate(cert, path)
        again = read_certificate(path)
        assert isinstance(again, Certificate) and check_certificate(again).valid


def test_input_limits_are_enforced_when_asked(three):
    """The certificates are for the unsaturated loop: with limits checked, a 4 rad/s robot is not certified."""
    strict = replace(FAST, check_input_limits=True)
    res = certify_sbc(three, three.controller("SB12"), reference_envelope(three), strict)
    assert res.verdict is Verdict.INCONCLUSIVE and "limit" in res.reason
    loose = certify_sbc(three, three.controller("SB12"), reference_envelope(three), FAST)
    assert loose.verdict is Verdict.CERTIFIED and "not checked" in loose.reason
