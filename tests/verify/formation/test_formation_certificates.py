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

ROOT = Path(__file__).resolve().parents[3]
THREE = ROOT / "examples" / "three_robots.yaml"
FAST = DomainOptions(grid=2000, box_steps=6)


@pytest.fixture(scope="module")
def three():
    return load_config(THREE)


@pytest.fixture(scope="module")
def sb12(three):
    return certify_sbc(three, three.controller("SB12"), reference_envelope(three), FAST)


def _trajectory_max_error(formation, ctrl, env, e0, seconds=60.0, seed=0, goal=None):
    """Integrate the internal dynamics with random piecewise-constant inputs in the envelope (independent check).

    The output errors range over the goal's box (``goal``: a Region; default 1 cm and 1/200 rad).
    """
    box = (OutputBox(Fraction(1, 100), Fraction(1, 200)) if goal is None else
           OutputBox(Fraction(goal.e_l).limit_denominator(10**6), Fraction(goal.e_psi).limit_denominator(10**9)))
    model = sbc_internal_model(ctrl, formation.robot(ctrl.robot).d, env, box)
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
    late = _trajectory_max_error(three, three.controller("SB12"), reference_envelope(three), e0=1.2, goal=sb12.goal)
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


def test_paper_bearing_150_is_refuted_for_d_positive(results):
    """With eq. (19) as printed (150 deg), SB13C's goal misses S13S23C's domain: l23 = 0.915 there.

    Only SB13 is certified again: its psi_d enters no other controller's certificate (R3 leads nobody),
    so the others are the module's own results for the unchanged config.
    """
    data = yaml.safe_load(THREE.read_text())
    data["controllers"]["SB13"]["psi_d"] = 150.0
    f = load_config_text(yaml.safe_dump(data), "paper19.yaml")
    sb13 = certify_sbc(f, f.controller("SB13"), reference_envelope(f), FAST)
    assert sb13.verdict is Verdict.CERTIFIED and sb13.goal != results["SB13"].goal
    res = {**results, "SB13": sb13}
    p = decide_prepares(f, "R3", "SB13", "S13S23", res)
    assert p.verdict is Verdict.REFUTED and "separation_1" in p.witness["violated"]


def test_desired_separation_beyond_r1_is_refuted(results):
    """r1 enters the switching rules, not the controllers' certificates (their certifiers read r2 only):
    SB13 certified again under r1 = 0.95 is the module's SB13, so the module's results stand for the rest."""
    data = yaml.safe_load(THREE.read_text())
    data["sensors"]["r1"] = 0.95  # below l13^d = l23^d = 1
    f = load_config_text(yaml.safe_dump(data), "r1.yaml")
    sb13 = certify_sbc(f, f.controller("SB13"), reference_envelope(f), FAST)
    assert (sb13.verdict, sb13.domain, sb13.goal) == (results["SB13"].verdict, results["SB13"].domain,
                                                       results["SB13"].goal)
    p = decide_prepares(f, "R3", "SB13", "S13S23", results)
    assert p.verdict is Verdict.REFUTED
    assert "guard" in p.witness["violated"]


def test_certificate_files_round_trip(sb12, tmp_path):
    from proofs.certificate import read_certificate, write_certificate

    for name, cert in sb12.certificates:
        path = tmp_path / f"{name}.json"
        write_certificate(cert, path)
        again = read_certificate(path)
        assert isinstance(again, Certificate) and check_certificate(again).valid


def test_input_limits_shrink_the_domain_and_hold_on_it(three):
    """With the limits checked (default) a 4 rad/s robot gets a smaller domain on which its inputs provably fit.

    Independent check: the simulator's own SBC law, evaluated on random points of the certified domain
    with the leader's inputs anywhere in the envelope, never asks for more than the robot's limits.
    """
    from sim.controllers import sbc_law

    text = THREE.read_text().replace("v_max: 2.0, w_max: 8.0", "v_max: 2.0, w_max: 4.0")
    assert "w_max: 4.0" in text
    slow = load_config_text(text, "three_robots_4rad.yaml")
    ctrl = slow.controller("SB12")
    robot = slow.robot("R2")
    res = certify_sbc(slow, ctrl, reference_envelope(slow), FAST)
    assert res.verdict is Verdict.CERTIFIED
    assert res.domain.e_theta_bound < slow.assumptions.c1 * math.pi and "w_max=4.0" in res.reason
    names = [n for n, _ in res.certificates]
    assert {"limit_v_max", "limit_v_min", "limit_w_max", "limit_w_min"} <= set(names)
    for _, cert in res.certificates:
        assert check_certificate(cert).valid
    rng = np.random.default_rng(3)
    n = 200_000
    dom = res.domain
    l = ctrl.l_d + dom.e_l * rng.uniform(-1, 1, n)
    psi = ctrl.psi_d + dom.e_psi * rng.uniform(-1, 1, n)
    e = dom.e_theta_bound * rng.uniform(-1, 1, n)
    a = three.assumptions
    v_i = rng.choice([a.V_min, a.V_max], n)
    w_i = rng.choice([-a.W_max, a.W_max], n)
    v, w, _ = sbc_law(l, psi, e, v_i, w_i, ctrl.l_d, ctrl.psi_d, ctrl.k1, ctrl.k2, robot.d)
    assert np.abs(w).max() <= robot.w_max and np.abs(v).max() <= robot.v_max
    # the limits bind: just outside the certified orientation the law asks for more
    e_out = np.full(n, min(math.pi, 2.5 * dom.e_theta_bound)) * rng.choice([-1, 1], n)
    _, w_out, _ = sbc_law(l, psi, e_out, v_i, w_i, ctrl.l_d, ctrl.psi_d, ctrl.k1, ctrl.k2, robot.d)
    assert np.abs(w_out).max() > robot.w_max


def test_unchecked_limits_certify_the_unsaturated_loop_and_say_so(three):
    loose = certify_sbc(three, three.controller("SB12"), reference_envelope(three),
                        replace(FAST, check_input_limits=False))
    assert loose.verdict is Verdict.CERTIFIED and "not checked" in loose.reason
    assert not any(n.startswith("limit_") for n, _ in loose.certificates)
    assert loose.domain.e_theta_bound >= three.assumptions.c1 * math.pi * 0.99


def test_a_tampered_input_limit_certificate_is_rejected(sb12):
    data = certificate_to_json(dict(sb12.certificates)["limit_w_max"])
    assert check_certificate(certificate_from_json(data)).valid
    data["claim"]["upper"] = "1/10"  # a turn-rate bound the law exceeds on the domain
    assert not check_certificate(certificate_from_json(data)).valid


def test_coarse_to_fine_scan_equals_the_full_grid(three):
    """scan_band (every 16th point, then only where the Lipschitz bounds leave the sign open) returns the band
    ends and witness vertices of evaluating every grid point, on SBC models of several boxes and grids, on an
    SSC model, and on boxes so large that the scan finds no band (the flipped-law and huge-box cases)."""
    from verify.formation.internal import ssc_internal_model
    from verify.formation.kit import scan_band_full

    ctrl = three.controller("SB12")
    models = [sbc_internal_model(ctrl, 0.1, reference_envelope(three), OutputBox(Fraction(e_l), Fraction(e_psi)))
              for e_l, e_psi in ((Fraction(1, 100), Fraction(1, 100)), (Fraction(1, 10), Fraction(1, 5)),
                                 (Fraction(9, 10), Fraction(3, 2)))]
    env = Envelope.from_floats(0.45, 0.55, 0.1)
    models.append(ssc_internal_model(three.controller("S13S23"), 0.1, env, env, OutputBox(Fraction(1, 50)),
                                     ((2.7, 0.05), (3.7, 0.05)), (0.0, 0.05))[0])
    seen_no_band = seen_band = False
    for model in models:
        for grid in (37, 500, 4000):
            fast, full = scan_band(model, grid), scan_band_full(model, grid)
            assert fast == full, (model.name, grid)
            seen_band |= fast.ok
            seen_no_band |= not fast.ok
    assert seen_band and seen_no_band


def test_ssc_scaled_inputs_are_the_simulators_law(three):
    """The SSC input bounds are claimed on D*v and D*w: they must be the simulator's law times D exactly."""
    from sim.controllers import relative_geometry, ssc_law
    from verify.formation.internal import ssc_internal_model

    ctrl = three.controller("S13S23")
    env = Envelope.from_floats(0.45, 0.55, 0.1)
    model, _, _ = ssc_internal_model(ctrl, 0.1, env, env, OutputBox(Fraction(1, 100)), ((2.7, 0.05), (3.7, 0.05)),
                                     (0.0, 0.05))
    syms = [E] + [sp.Symbol(p, real=True) for p in model.parameters]
    fv, fw, fd = (sp.lambdify(syms, x, "numpy") for x in (*model.follower_inputs, model.input_scale))
    rng = np.random.default_rng(5)
    n = 500
    p1 = np.column_stack([np.zeros(n), np.zeros(n), rng.uniform(-np.pi, np.pi, n)])
    p2 = np.column_stack([rng.uniform(0.5, 1.5, n), rng.uniform(-1, 1, n), rng.uniform(-np.pi, np.pi, n)])
    p3 = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(0.5, 2, n), rng.uniform(-np.pi, np.pi, n)])
    v1, v2, w1 = rng.uniform(0.3, 0.7, n), rng.uniform(0.3, 0.7, n), rng.uniform(-0.2, 0.2, n)
    l13, psi13, g13, _ = relative_geometry(p1, p3, 0.1)
    l23, psi23, g23, _ = relative_geometry(p2, p3, 0.1)
    v, w, det = ssc_law(l13, psi13, g13, v1, l23, psi23, g23, v2, ctrl.l_d[0], ctrl.l_d[1], ctrl.k1, 0.1)
    ok = np.abs(det) > 0.05
    dt = p1[:, 2] - p2[:, 2]
    args = (p1[:, 2] - p3[:, 2], v1, v2, w1, ctrl.l_d[0] - l13, ctrl.l_d[1] - l23, np.cos(psi13), np.sin(psi13),
            np.cos(psi23), np.sin(psi23), np.cos(dt), np.sin(dt))
    scale = fd(*args)
    assert np.allclose((fv(*args) / scale)[ok], v[ok], atol=1e-9)
    assert np.allclose((fw(*args) / scale)[ok], w[ok], atol=1e-9)
