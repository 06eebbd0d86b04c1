"""Known-answer tests: certified levels never exceed the independently computed true level and reach
at least 99.5 % of it; tampering with generated certificates is detected."""

import argparse
import json
from dataclasses import replace
from fractions import Fraction

import pytest
from formcert_systems import khalil, pendulum, true_level_pendulum, true_level_planar, vanderpol

from proofs.certificate import Claim, SosTerm, certificate_from_json, certificate_to_json, write_certificate
from proofs.checker import check_certificate
from proofs.claims import LevelClaimData
from proofs.polynomial import Polynomial
from proofs.verdict import Verdict
from verify.commands import check_certificate as check_cmd
from verify.roa import largest_roa_level

F = Fraction


@pytest.fixture(scope="module")
def vdp_result():
    system, V = vanderpol()
    return system, V, largest_roa_level(system, V)


@pytest.mark.parametrize("make", [vanderpol, khalil], ids=["vanderpol", "khalil"])
def test_planar_known_answers(make):
    system, V = make()
    res = largest_roa_level(system, V)
    assert res.verdict is Verdict.CERTIFIED, res.reason
    truth = true_level_planar(system, V)
    level = float(res.level)
    assert level <= truth
    assert level >= 0.995 * truth, (level, truth)
    assert check_certificate(res.certificate).valid


def test_vanderpol_literature_value(vdp_result):
    _, _, res = vdp_result
    # the true level for P = [[3/2, -1/2], [-1/2, 1]] is 2.30448 (ray search); within 0.1 % of the SDP optimum
    assert 2.3014 < float(res.level) < 2.30448
    assert float(res.level) >= (1 - 1e-3) * res.sdp_level


def test_pendulum_recast_known_answer():
    system, V = pendulum()
    res = largest_roa_level(system, V)
    assert res.verdict is Verdict.CERTIFIED, res.reason
    truth = true_level_pendulum()
    assert abs(truth - 6.0) < 1e-3  # the saddle (pi, 0): V = 3 * 2, where dV/dt = 0
    assert 0.995 * truth <= float(res.level) <= min(truth + 1e-6, 6.0)
    claim = res.certificate.claim
    assert claim.system.original is not None and check_certificate(res.certificate).valid


def _with_claim(cert, **changes):
    return replace(cert, claim=replace(cert.claim, **changes))


def test_tampering_generated_certificate(vdp_result, tmp_path):
    system, V, res = vdp_result
    cert = res.certificate
    # raising the level above the true level
    raised = _with_claim(cert, data=replace(cert.claim.data, level=F(2305, 1000)))
    assert not check_certificate(raised).valid
    raised_a_lot = _with_claim(cert, data=replace(cert.claim.data, level=F(3)))
    assert not check_certificate(raised_a_lot).valid
    # one coefficient of V
    x1 = Polynomial.variable(system.variables, "x1")
    changed_v = _with_claim(cert, data=replace(cert.claim.data, V=cert.claim.data.V + x1 * x1 * F(1, 10)))
    assert not check_certificate(changed_v).valid
    # the dynamics
    dyn = list(system.dynamics)
    dyn[1] = dyn[1] + x1 * F(1, 5)
    changed_f = _with_claim(cert, system=replace(system, dynamics=tuple(dyn)))
    r = check_certificate(changed_f)
    assert not r.valid and r.failing_identity == "decrease"
    # a non-PSD Gram matrix: negate the multiplier of the Vdot hypothesis, and separately sigma_0
    ident = cert.identity("decrease")
    for target in ("Vdot_nonneg", "1"):
        sos = tuple(SosTerm(t.multiplies, t.basis, tuple(tuple(-q for q in row) for row in t.gram))
                    if t.multiplies == target else t for t in ident.sos)
        bad = replace(cert, identities=tuple(replace(i, sos=sos) if i.name == "decrease" else i
                                             for i in cert.identities))
        r = check_certificate(bad)
        assert not r.valid and r.failing_identity == "decrease"
    # through the CLI module: valid -> 0, tampered file -> 1
    good_path, bad_path = tmp_path / "good.json", tmp_path / "bad.json"
    write_certificate(cert, good_path)
    data = certificate_to_json(cert)
    data["claim"]["level"] = "3"
    bad_path.write_text(json.dumps(data))
    assert check_cmd.run(argparse.Namespace(file=str(good_path), json_out=None)) == 0
    assert check_cmd.run(argparse.Namespace(file=str(bad_path), json_out=None)) == 1
    assert check_certificate(certificate_from_json(json.loads(good_path.read_text()))).valid


def test_tampered_recast_is_detected():
    system, V = pendulum()
    res = largest_roa_level(system, V)
    cert = res.certificate
    lying = replace(cert.claim.system, original=replace(cert.claim.system.original,
                                                        dynamics=("w", "-2*sin(theta) - 1*w")))
    r = check_certificate(replace(cert, claim=replace(cert.claim, system=lying)))
    assert not r.valid and r.failing_identity == "preconditions" and "recast" in r.reason


def test_claim_without_certificate_level_is_decided_by_claim_not_identities(vdp_result):
    system, V, res = vdp_result
    # the same identities for a lower level still prove it (the projection absorbs the change) -- sound
    lower = _with_claim(res.certificate, data=LevelClaimData(V, res.level * F(99, 100), res.power))
    assert check_certificate(lower).valid
    assert Claim  # noqa: B018


def test_searched_V_alternation_never_worse_and_certified():
    from verify.roa import RoaOptions, alternate_lyapunov
    from verify.sos.program import SosOptions

    system, V = vanderpol()
    out = alternate_lyapunov(system, V, RoaOptions(sos=SosOptions(multiplier_degree=2)), iterations=3)
    assert out.result.verdict is Verdict.CERTIFIED and check_certificate(out.result.certificate).valid
    sizes = [size for _, size in out.history]
    assert len(sizes) >= 2 and max(sizes) >= sizes[0]
    assert out.result.certificate.claim.data.V == out.V


def test_pendulum_with_parameter_box_from_system_file():
    from pathlib import Path

    from verify.system_file import load_system_file

    loaded = load_system_file(Path(__file__).resolve().parents[2] / "examples" / "systems" / "pendulum.yaml")
    res = largest_roa_level(loaded.system, loaded.V)
    assert res.verdict is Verdict.CERTIFIED, res.reason
    # V = 3(1-c) + s w + w^2 for every b in [0.8, 1.2]: the saddle (pi, 0) caps the level at 6
    truth = min(true_level_pendulum(b) for b in (0.8, 1.0, 1.2))
    assert 0.995 * truth <= float(res.level) <= min(truth + 1e-6, 6.0)
    decrease = res.certificate.identity("decrease")
    assert "box_b" in {t.multiplies for t in decrease.sos}  # the box entered through its S-procedure term


def test_badly_scaled_system_is_balanced_and_certified():
    """Van der Pol with x2 = 64 z: the same region, polynomial data spread over eight orders of magnitude."""
    from verify.roa import RoaOptions, state_balancing

    v = ("x1", "z")
    x, z = (Polynomial.variable(v, n) for n in v)
    system_v, _ = vanderpol()
    from proofs.certificate import SystemSpec

    system = SystemSpec(v, (), (-z * 64, (x + (x * x - 1) * z * 64).scale(F(1, 64))), (F(0), F(0)))
    V = x * x * F(3, 2) - x * z * 64 + z * z * 4096
    assert state_balancing(system, V) == {"z": F(1, 64)}
    res = largest_roa_level(system, V)
    assert res.verdict is Verdict.CERTIFIED, res.reason
    truth = true_level_planar(*vanderpol())  # the level is invariant under the change of coordinates
    assert 0.995 * truth <= float(res.level) <= truth
    assert check_certificate(res.certificate).valid
    unbalanced = largest_roa_level(system, V, RoaOptions(balance_states=False))
    assert unbalanced.verdict is not Verdict.CERTIFIED or float(unbalanced.level) <= truth


def test_level_sdp_failure_falls_back_to_geometric_search_and_bisection(monkeypatch):
    import verify.roa as roa_module
    from verify.roa import RoaOptions
    from verify.solvers import BackendResult, SolveStatus

    class Failed:
        backend = BackendResult("clarabel", "x", SolveStatus.ERROR, "NumericalError", 0.0)
        objective = None
        build_seconds = 0.0

    monkeypatch.setattr(roa_module, "_max_level_sdp", lambda *a, **k: Failed())
    system, V = vanderpol()
    res = largest_roa_level(system, V, RoaOptions(max_attempts=24))
    assert res.verdict is Verdict.CERTIFIED and res.sdp_level is None
    truth = true_level_planar(system, V)
    assert 0.99 * truth <= float(res.level) <= truth
    assert check_certificate(res.certificate).valid


def test_verify_cli_entry_point(tmp_path):
    from verify.cli import main

    system, V = vanderpol()
    res = largest_roa_level(system, V)
    good = tmp_path / "good.json"
    write_certificate(res.certificate, good)
    assert main(["check-certificate", str(good)]) == 0
    data = json.loads(good.read_text())
    data["claim"]["system"]["dynamics"][0] = [[[0, 1], "-2"]]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert main(["check-certificate", str(bad)]) == 1
